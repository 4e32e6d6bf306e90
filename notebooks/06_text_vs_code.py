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
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %%

# %% [markdown]
# # Text vs code: which results depend on the thesis code's quirks?
#
# The thesis's text and its author's code define several steps differently (the object's area and
# centre, the direction angle's unit, the grasp segmentation, the tag's second detection: the whole
# list is `docs/conventions.md`). `convention: thesis-code` reproduces the author's code, checked
# frame by frame against the author's own extractor (`tests/test_thesis_code_oracle.py`);
# `corrected` (the default) follows the text. Here the same study is extracted and clustered once
# under each, with the same clustering settings: the chosen k, the heat map, the agreement of the
# two classings with each other and, on the twin, with the truth, and the per-frame errors.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
from handoverlib.clustering import figures
from handoverlib.classification.classes import true_classes as study_true_classes
from handoverlib.clustering.conventions import compare_conventions
from handoverlib.study.layout import StudyError
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import extractions_by_convention

nb = open_section(profile, "text_vs_code", reports_dir=reports_dir, overrides=overrides)
study = nb.study
extractions = extractions_by_convention(study, nb.profile)
samples = {convention: run.samples for convention, run in extractions.items()}
comparison = compare_conventions(samples, nb.settings.clustering, study_true_classes(study))
nb.record(conventions=comparison.results())

# %% [markdown]
# ## The clustering under each convention (the thesis: elbow 5-8, k = 6)

# %%
nb.table("conventions_summary", comparison.summary)
display(comparison.summary)

# %% [markdown]
# ## The heat map under each convention (boxed: the object's cluster; clusters numbered to line up)

# %%
aligned = comparison.aligned()      # clusters renumbered to match where they hold the same objects
fig = figures.plot_heat_maps({f"{c} (k = {comparison.clusterings[c].model.k_})": aligned[c] for c in aligned})
nb.figure("conventions_heat_maps", fig)
fig

# %% [markdown]
# ## Every object's class under each convention (and its true class on the twin)

# %%
nb.table("conventions_classes", comparison.classes)
display(comparison.classes)

# %% [markdown]
# ## Rotation and grasp errors against the truth (the twin only)

# %%
from handoverlib.synth.evaluate import errors_by_convention

try:
    truth = study.truth("frames")
except StudyError:
    truth = None
if truth is not None:
    errors = errors_by_convention(samples, truth)
    nb.table("conventions_errors", errors)
    nb.record(errors={c: errors[c].to_dict() for c in errors})
    display(errors.round(3))
else:
    print("a recorded study has no truth to measure against")
