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
# # Extraction at study scale (thesis section 3.3.2, Fig 3.5-3.7)
#
# Every frame of every session becomes a sample or a rejection with its reason. The thesis flagged
# every frame with a tag in the ROI and removed the wrong ones by hand; here a filter does it
# (object still, one hand, not yet handed over) and each giver's skin range is calibrated from their
# own frames. On the twin, every step is measured against the truth.

# %% tags=["parameters"]
profile = "default"
output_dir = "reports/default/01_extraction"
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
import pandas as pd
from handoverlib import figures
from handoverlib.extract import Observation
from handoverlib.extraction import StudyExtractionSettings, dropped_by_filter, extract_study, observe_frame, skin_ranges
from handoverlib.pipeline import extraction_dir
from handoverlib.extract import ExtractionSettings
from handoverlib.study import Study, StudyError
from handoverlib.synth.evaluate import evaluate_filter, evaluate_samples

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
cache = extraction_dir(profile).parent          # data/extracted/<profile>, shared with the later notebooks
settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
result = extract_study(study, cache / "auto", settings)
baseline = extract_study(study, cache / "thesis", StudyExtractionSettings(frame=settings.frame, filter="thesis", calibration="fixed"))
result.samples.to_csv(out / "samples.csv", index=False)
result.rejections.to_csv(out / "rejections.csv", index=False)
print(f"{len(result.frames)} frames -> {len(result.samples)} samples; thesis-style (every flagged frame): {len(baseline.samples)}")

# %% [markdown]
# ## Rejections by reason

# %%
counts = result.rejections["reason"].value_counts()
counts.to_frame("frames").to_csv(out / "rejections_by_reason.csv")
fig = figures.plot_counts(counts, "Why frames were not taken as handover samples")
figures.save_figure(fig, out, "rejections_by_reason")
fig

# %% [markdown]
# ## Skin range per giver (calibrated from their own frames; the thesis's fixed range is Cr 133-173, Cb 77-127)

# %%
try:
    people = study.truth("participants").set_index("participant")[["skin_y", "skin_cr", "skin_cb", "in_thesis_skin_range"]]
    table = result.skin.set_index("giver").join(people)
except StudyError:
    table = result.skin.set_index("giver")
table.to_csv(out / "skin_ranges.csv")
table

# %% [markdown]
# ## Fig 3.5-3.7: handover frames, the object masked out and the grasp region
#
# A bottle and a hammer at the handover moment, and a false positive the thesis removed by hand:
# the receiver's grasp on the hammer after it changed hands (taken by the thesis-style
# extraction, rejected by the filter).

# %%
ranges = skin_ranges(result.skin)
def example(rows, title):
    if rows.empty:                      # a small study may have no sample of this object
        return None
    row = rows.iloc[len(rows) // 2]
    frame, obs = observe_frame(study, row["session"], row["frame"], ranges.get(row["giver"]), settings.frame)
    if not isinstance(obs, Observation):
        return None
    return (title, frame, obs.tag.centre, figures.draw_grasp(obs.object_image, obs.grasp))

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
    figures.save_figure(fig, out, "fig3_5_3_7_observations")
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
    comparison.to_csv(out / "filter_precision_recall.csv")
    display(comparison.round(3))

# %% [markdown]
# ## Per-stage error against the truth (samples of the filtered extraction)

# %%
if truth is not None:
    errors = evaluate_samples(result.samples, truth)
    summary = errors[["rotation_error_deg", "grasp_centre_error_px", "grasp_area_ratio"]].describe(percentiles=[0.5, 0.9]).T
    summary.to_csv(out / "errors_vs_truth.csv")
    fig = figures.plot_error_distributions(errors, {"rotation_error_deg": "rotation error (degrees)",
                                                    "grasp_centre_error_px": "grasp centre error (reference px)",
                                                    "grasp_area_ratio": "grasp area, found / true"})
    figures.save_figure(fig, out, "errors_vs_truth")
    display(summary.round(3))
