# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: handover,kernelspec,jupytext,-all
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The impact of the training objects (thesis Tables 4.7-4.9, Fig 4.10-4.11)
#
# Train on growing sets of object pairs (one per class, in the thesis's order of Table 4.7) and see
# how the accuracy on the new objects grows.

# %% tags=["parameters"]
profile = "default"
output_dir = "reports/default/04_object_impact"
study_dir = "data/synthetic/default"   # the runner injects the profile's resolved study folder
twin_dir = "data/synthetic/default"    # the profile's synthetic twin (None: the profile has none)
objects_dir = None                     # None: the study's objects
assets_dir = None                      # the thesis assets the study was assembled from (thesis-assets profile)
convention = "corrected"
seed = 0
description = ""
study = {}
clustering = {}
classification = {}

# %%
from pathlib import Path
import json
import time
import numpy as np
import pandas as pd
from handoverlib import figures, metrics
from handoverlib.classify import (ClassificationConfig, cross_validate, feature_bank, leave_one_object_out,
                                  prepare_data, save_trained, train_final)
from handoverlib.pipeline import classes_for_profile
from handoverlib.study import Study
from handoverlib.tags import TagDetector
from handoverlib.thesis import reference_results, thesis_data_dir

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
params = {"seed": seed, "convention": convention, "clustering": clustering, "classification": classification}
config = ClassificationConfig.from_params(params)
study = Study.open(study_dir)
thesis = (reference_results() or {}).get("classification", {})
timings = {}
started = time.perf_counter()
classes = classes_for_profile(study, params, profile)
with TagDetector() as detector:
    data = prepare_data(study, classes.object_class, classes.test_labels, config, detector=detector,
                        prepared_test=classes.prepared_test)
bank = feature_bank(data, config)
timings["images and conv features"] = time.perf_counter() - started
print(f"classes from {classes.source}: " + "; ".join(f"{c}: {', '.join(o)}" for c, o in data.class_objects.items()))
print(f"{len(data.train.table)} balanced training images, {len(data.test.table)} test images; "
      f"conv features computed once: {bank.cached}")

# %% [markdown]
# ## Table 4.7: the pairs, in the order they are added

# %%
from handoverlib.classify import THESIS_IMPACT_PAIRS, object_impact
pairs = pd.DataFrame(THESIS_IMPACT_PAIRS, columns=["first", "second"], index=range(1, len(THESIS_IMPACT_PAIRS) + 1))
pairs["classes"] = [", ".join(classes.object_class.get(o, "left out") for o in p) for p in THESIS_IMPACT_PAIRS]
pairs.to_csv(out / "table4_7_pairs.csv")
pairs

# %% [markdown]
# ## Tables 4.8-4.9 and Fig 4.10: validation and test accuracy against the number of objects

# %%
started = time.perf_counter()
summary, per_object = object_impact(data, config, bank=bank)
timings["object impact"] = time.perf_counter() - started
published = (thesis.get("object_impact") or {}).get("table_4_9") or {}
summary["thesis_test_mean"] = [published.get(n, {}).get("test", [None] * 4)[2] for n in summary.index]
summary["thesis_validation_mean"] = [published.get(n, {}).get("validation", [None] * 4)[2] for n in summary.index]
summary.to_csv(out / "table4_9_impact.csv")
fig = figures.plot_object_impact(summary, {int(k): v for k, v in published.items()})
figures.save_figure(fig, out, "fig4_10_object_impact")
display(summary.round(3))
fig

# %% [markdown]
# ## Fig 4.11: test accuracy of every new object against the number of training objects

# %%
per_object.to_csv(out / "fig4_11_per_object.csv")
fig = figures.plot_object_impact_per_object(per_object)
figures.save_figure(fig, out, "fig4_11_per_object")
fig

# %%
times = pd.Series(timings, name="seconds").round(1)
times.to_frame().to_csv(out / "timings.csv")
times.to_frame()
