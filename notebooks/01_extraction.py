# ---
# jupyter:
#   handover:
#     reads:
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
# # Extraction at study scale (thesis section 3.3.2, Fig 3.5-3.7)
#
# Every frame of every session becomes a sample or a rejection with its reason. The thesis flagged
# every frame with a tag in the ROI and removed the wrong ones by hand; here a filter does it
# (object still, one hand, not yet handed over) and each giver's skin range is calibrated from their
# own frames. On the twin, every step is measured against the truth.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
import pandas as pd
from handoverlib.frames import figures
from handoverlib.study.extraction import dropped_by_filter, extract_study, skin_ranges
from handoverlib.study.observation import observation_panel
from handoverlib.study.settings import StudyExtractionConfig
from handoverlib.frames.extract import ExtractionConfig
from handoverlib.study import StudyError
from handoverlib.synth.evaluate import compare_extractions, evaluate_filter, evaluate_samples
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import study_extraction
from handoverlib.classification.classes import true_classes

nb = open_section(profile, "extraction", reports_dir=reports_dir, overrides=overrides)
study = nb.study
result = nb.extraction()                  # cached in data/extracted/<profile>/, shared with the later notebooks
frame_settings = ExtractionConfig(convention=nb.settings.convention)
baseline = extract_study(study, nb.profile.extraction_dir("thesis"),
                         StudyExtractionConfig(frame=frame_settings, filter="thesis", calibration="fixed"))
result.samples.to_csv(nb.path("samples.csv"), index=False)
result.rejections.to_csv(nb.path("rejections.csv"), index=False)
print(f"{len(result.frames)} frames -> {len(result.samples)} samples; thesis-style (every flagged frame): {len(baseline.samples)}")

# %% [markdown]
# ## Rejections by reason

# %%
counts = result.rejections["reason"].value_counts()
fig = figures.plot_counts(counts, "Why frames were not taken as handover samples")
nb.figure("rejections_by_reason", fig, data=counts.to_frame("frames"))
fig

# %% [markdown]
# ## Skin range per giver (calibrated from their own frames; the thesis's fixed range is Cr 133-173, Cb 77-127)

# %%
try:
    people = study.truth("participants").set_index("participant")[["skin_y", "skin_cr", "skin_cb", "in_thesis_skin_range"]]
    table = result.skin.set_index("giver").join(people)
except StudyError:
    table = result.skin.set_index("giver")
nb.table("skin_ranges", table)
table

# %% [markdown]
# ## Fig 3.5-3.7: handover frames, the object masked out and the grasp region
#
# A bottle and a hammer at the handover moment, and a false positive the thesis removed by hand:
# the receiver's grasp on the hammer after it changed hands (taken by the thesis-style
# extraction, rejected by the filter).

# %%
from handoverlib.frames.tags import TagDetector

ranges = skin_ranges(result.skin)
detector = TagDetector()                # one for the figures of this notebook
def example(rows, title):               # the middle sample of rows, None for none (a small study may have none)
    row = rows.iloc[len(rows) // 2] if len(rows) else None
    return None if row is None else observation_panel(study, row["session"], row["frame"], detector,
                                                      ranges.get(row["giver"]), frame_settings, title=title)[0]

panels = [example(result.samples[result.samples["object"] == name], f"{name}, handover moment") for name in ("bottle", "hammer")]
# taken by the thesis-style run, rejected by the filter: the last such frame of a hammer handover
# comes after the exchange, when the receiver holds it
dropped = dropped_by_filter(result, baseline)
extra = dropped[dropped["object"] == "hammer"].sort_values("frame").groupby("session").tail(1)
if len(extra):
    panels.append(example(extra.iloc[[0]], f"hammer, false positive ({extra['filter_reason'].iloc[0]})"))
panels = [p for p in panels if p is not None]
if panels:
    fig = figures.plot_observations(panels)
    nb.figure("fig3_5_3_7_observations", fig)
    display(fig)
else:
    print("no bottle or hammer sample to show")

# %% [markdown]
# ## The filter against the truth, next to the thesis-style extraction (every flagged frame kept)

# %%
try:
    truth = study.truth("frames")
except StudyError:
    truth = None
if truth is not None:
    rows = {}
    for label, run in (("filter + calibration", result), ("thesis-style", baseline)):
        per_phase, headline = evaluate_filter(run.frames, truth)
        rows[label] = {**headline, **{f"taken: {p}": round(v, 3) for p, v in per_phase["share_taken"].items()}}
    comparison = pd.DataFrame(rows).T
    nb.table("filter_precision_recall", comparison)
    display(comparison.round(3))

# %% [markdown]
# ## Per-stage error against the truth (samples of the filtered extraction)

# %%
if truth is not None:
    errors = evaluate_samples(result.samples, truth)
    summary = errors[["rotation_error_deg", "grasp_centre_error_px", "grasp_area_ratio"]].describe(percentiles=[0.5, 0.9]).T
    fig = figures.plot_error_distributions(errors, {"rotation_error_deg": "rotation error (degrees)",
                                                    "grasp_centre_error_px": "grasp centre error (reference px)",
                                                    "grasp_area_ratio": "grasp area, found / true"})
    nb.figure("errors_vs_truth", fig, data=summary)
    display(summary.round(3))

# %% [markdown]
# ## The fast path against the whole-ROI search, against the truth
#
# `handover extract --decode partial --tag-search coarse` decodes only the rows and columns the
# chain reads and searches for the tag at half resolution first, then at full resolution around
# what it found (and around the last frame's tag). The corrected convention only: `thesis-code`
# keeps the author's detection.

# %%
if truth is not None and nb.settings.convention == "corrected":
    fast = study_extraction(study, nb.profile.extraction_dir("auto-fast"), "corrected", not nb.quiet,
                            nb.settings.scheduler, decode="partial", tag_search="coarse")
    side_by_side = compare_extractions({"whole frames, whole ROI (default)": result, "partial decode, coarse search": fast},
                                       truth, nb.settings.clustering, true_classes(study))
    nb.table("fast_path_vs_roi_search", side_by_side)
    display(side_by_side.round(4))
