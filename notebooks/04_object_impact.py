# ---
# jupyter:
#   handover:
#     reads:
#     - classification
#     - clustering
#     - convention
#     - observation
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: handover,kernelspec,jupytext,-all
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The impact of the training objects (thesis Tables 4.7-4.9, Fig 4.10-4.11)
#
# Train on growing sets of object pairs (one per class, in the thesis's order of Table 4.7) and see
# how the accuracy on the new objects grows.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
import time
import pandas as pd
from handoverlib.classification import figures
from handoverlib.classification.experiments import THESIS_IMPACT_PAIRS, object_impact
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import prepare_classification

nb = open_section(profile, "object_impact", reports_dir=reports_dir, overrides=overrides)
study = nb.study
prepared = prepare_classification(study, nb.profile)
config, classes, data, inputs = prepared.config, prepared.classes, prepared.data, prepared.inputs
timings = {"images and conv features": prepared.seconds}
print(prepared.summary())

# %% [markdown]
# ## Table 4.7: the pairs, in the order they are added

# %%
pairs = pd.DataFrame(THESIS_IMPACT_PAIRS, columns=["first", "second"], index=range(1, len(THESIS_IMPACT_PAIRS) + 1))
pairs["classes"] = [", ".join(classes.object_class.get(o, "left out") for o in p) for p in THESIS_IMPACT_PAIRS]
nb.table("table4_7_pairs", pairs)
pairs

# %% [markdown]
# ## Tables 4.8-4.9 and Fig 4.10: validation and test accuracy against the number of objects

# %%
started = time.perf_counter()
summary, per_object = object_impact(data, config, inputs=inputs)
timings["object impact"] = time.perf_counter() - started
nb.table("table4_9_impact", summary)
nb.record(table_4_9={int(n): {split: {stat: summary.loc[n, f"{split}_{stat}"] for stat in ("min", "max", "mean", "std")}
                              for split in ("validation", "test")} for n in summary.index})
published = nb.thesis("classification.object_impact.table_4_9", {})     # drawn beside ours
fig = figures.plot_object_impact(summary, {int(k): v for k, v in published.items()})
nb.figure("fig4_10_object_impact", fig)
display(summary.round(3))
fig

# %% [markdown]
# ## Fig 4.11: test accuracy of every new object against the number of training objects

# %%
fig = figures.plot_object_impact_per_object(per_object)
nb.figure("fig4_11_per_object", fig, data=per_object)
fig

# %%
times = pd.Series(timings, name="seconds").round(1)
times.to_frame().to_csv(nb.path("timings.csv"))
times.to_frame()

# %% [markdown]
# ## Every number of Table 4.9 next to the thesis's

# %%
nb.table("object_impact_vs_thesis", nb.comparison(), index=False)
