# ---
# jupyter:
#   handover:
#     reads:
#     - classification
#     - clustering
#     - convention
#     - new_objects
#     - scheduler
#     uses:
#     - classification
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
# # Handover settings for new objects: how to turn it and where to hold it
#
# The thesis stops at a class: the network names the class of a new object and the class's mean
# setting is drawn on the training objects (Fig 4.6). A robot needs the setting fitted to the
# object in front of it. Here each class's setting is learned from the observed handovers in the
# objects' own frames (the presented direction of the object's up, the grasp's offset along and
# across its principal axis in units of its size, the grasp's share of its area), with a robust
# estimator; a new object's frame is found from its photograph (segmented by depth and colour, its
# end told by matching its silhouette with its class's training objects); the class's setting is
# placed on it. On the twin, every test capture is scored against the truth, next to two
# baselines: the thesis's (the class mean drawn in the frame of the class's most similar training
# object) and the nearest training object's own setting.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from dataclasses import asdict
import pandas as pd
from handoverlib.transfer import figures
from handoverlib.transfer import (evaluate_settings, read_setting_truth, segmentation_errors, summarise_errors,
                                  summarise_segmentation)
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import final_model, learn_profile_settings

nb = open_section(profile, "new_object_settings", reports_dir=reports_dir, overrides=overrides)
study = nb.study
final = final_model(study, nb.profile, nb.report_dir / "classification")   # notebook 03's, when it ran on these values
saved, settings = final.saved, final.settings
if settings is None:
    raise RuntimeError(f"{study.root} has no recordings: there are no observed handovers to learn settings from")
end_threshold = nb.settings.new_objects.end_threshold
print(f"the final model {final.model_path}: "
      + "; ".join(f"{c}: {', '.join(o)}" for c, o in saved.class_objects.items()))

# %% [markdown]
# ## The settings each class's handovers show, in the objects' own frames
#
# `rotation_deg`: where the object's up points when presented (degrees clockwise on screen, 0 =
# upright, -90 = up towards the giver on the left); `along`/`across`: the grasp centre's offset
# from the object's centre along its up and to its right, in units of its diagonal; `area_share`:
# the grasp's share of the object's area; `across_fill`: the share of its width the hand covers;
# the spreads and the share of samples the robust estimate rests on.

# %%
class_settings = pd.DataFrame({c: asdict(s) for c, s in settings.classes.items()}).T
nb.table("class_settings", class_settings.round(4))
references = {o.name: o for o in study.objects.values()}
fig = figures.plot_class_settings(settings, references)
nb.figure("class_settings_on_objects", fig)
class_settings.round(3)

# %% [markdown]
# ## The twin's test objects: ours against the baselines
#
# Scored on the profile's twin (the study itself, or the twin that renders what a real study
# lacks); without one there is no truth to score against, and the notebook stops here saying so.

# %%
twin = study if (study.root / "truth" / "captures.csv").is_file() else nb.twin
if twin is None:
    raise RuntimeError("the profile has no synthetic twin: there is no truth to score the settings against")
evaluation = evaluate_settings(saved, settings, twin, end_threshold=end_threshold)
errors = evaluation.errors
if errors.empty:
    print(f"{twin.root} has no test captures: nothing to score (the tables below stay empty)")
nb.table("errors", errors, index=False)
summary = evaluation.summary()
nb.table("errors_summary", summary.round(4))
per_object = summarise_errors(errors, ["object", "method"])
nb.table("errors_per_object", per_object.round(4))
nb.record(new_object_settings={m: {"median_rotation_error_deg": float(summary.loc[m, "median_rotation_error_deg"]),
                                   "median_grasp_error_diag": float(summary.loc[m, "median_grasp_error_diag"]),
                                   "median_grasp_iou": float(summary.loc[m, "median_grasp_iou"])} for m in summary.index},
          rejected_test_captures=len(evaluation.rejections))
print(f"{len(evaluation.rejections)} rejected: " + "; ".join(r.reason for r in evaluation.rejections))
summary.round(3)

# %%
fig = figures.plot_setting_errors(errors) if not errors.empty else None
if fig is not None:
    nb.figure("error_distributions", fig, data=errors)
fig

# %%
per_object.round(3)

# %% [markdown]
# ## What each stage costs
#
# The same captures scored again with the object's true end and axis given to every method
# (`frame`), and with its true class too (`frame+class`): the distance between the rows is what
# the end choice and the classifier cost; the last row is the settings' own error.

# %%
stages = {"predicted": summary}
for oracle in ("frame", "frame+class"):
    stages[oracle] = evaluation.rescored(oracle=oracle).summary()
decomposition = pd.concat(stages, names=["given", "method"])[
    ["median_rotation_error_deg", "within_15_deg", "median_grasp_error_diag", "within_0_10_diag", "median_grasp_iou"]]
nb.table("error_decomposition", decomposition.round(4))
decomposition.round(3)

# %% [markdown]
# The segmentation, the stage before the frame: the segmented area over the true silhouette's
# (above 1: the mask takes in more than the object) and how far its centroid lies from the true
# one, in the grasp error's unit (the object's diagonal). Medians per test object; `rejected`
# counts the captures that gave no object.

# %%
segmentation = summarise_segmentation(segmentation_errors(evaluation))
nb.table("segmentation", segmentation.round(4))
segmentation.round(3)

# %% [markdown]
# ## Every test capture with its setting (red) and the truth's grasp (green)

# %%
truth = read_setting_truth(twin).set_index(["object", "capture"])
captures = {f"{o}/{k}": (o, k) for o, k in truth.index}
from handoverlib.rgbd.capture import read_capture
from handoverlib.transfer.evaluate import study_captures

colours = {f"{o}/{k}": read_capture(c, d).colour for o, k, c, d in study_captures(twin)}
items = [(colours[p.capture], p, truth.loc[captures[p.capture], "grasp_box"]) for p in evaluation.predictions]
fig = figures.plot_settings_grid(items, ncols=8) if items else None
if fig is not None:
    nb.figure("settings_on_test_captures", fig)
fig

# %% [markdown]
# ## The robust estimator against the circular mean
#
# The same captures and the same frames found in them; only the estimate of each class's setting
# differs.

# %%
rows = {settings.estimator: summary.loc["ours"]}
for estimator in ("robust", "circular-mean"):
    if estimator not in rows:
        other = learn_profile_settings(study, nb.profile, saved.class_objects, estimator=estimator, ends=settings.ends)
        rows[estimator] = evaluation.rescored(other).summary().loc["ours"]
estimators = pd.DataFrame(rows).T
nb.table("estimators", estimators.round(4))
estimators.round(3)

# %% [markdown]
# ## Real pictures: the thesis's Kinect shots and its prepared test images
#
# No truth exists for these: the settings are drawn for a person to judge. The shots are
# registered captures of the training objects; the test images are the prepared RG-D images of
# new objects, turned back into approximate captures (depth from their blue channel).

# %%
from handoverlib.rgbd.prepare import read_prepared_folder
from handoverlib.transfer import predict_settings
from handoverlib.transfer.predict import capture_from_prepared
from handoverlib.study.layout import depth_of

real = nb.workspace.thesis_data
if real is not None and (real / "captures" / "registered").is_dir():
    shots = sorted((real / "captures" / "registered").glob("*.jpg"))
    shots = [read_capture(p, depth_of(p), name=f"shot {p.stem}") for p in shots]
    shot_settings, shot_rejected = predict_settings(saved, settings, shots, end_threshold=end_threshold)
    labels, images = read_prepared_folder(real / "test-images-sample")
    pseudo = [capture_from_prepared(im, name=f"{row.object} ({row.image})") for im, row in zip(images, labels.itertuples())]
    test_settings, test_rejected = predict_settings(saved, settings, pseudo, images=list(images),
                                                    end_threshold=end_threshold)
    by_name = {c.name: c for c in shots + pseudo}
    drawn = [(by_name[p.capture].colour, p, None) for p in shot_settings + test_settings]
    fig = figures.plot_settings_grid(drawn, ncols=8) if drawn else None
    if fig is not None:
        nb.figure("settings_on_real_images", fig)
    print(f"rejected: {len(shot_rejected) + len(test_rejected)} of {len(shots) + len(pseudo)}: "
          + "; ".join(r.reason for r in shot_rejected + test_rejected))
else:
    print("no thesis data: the real pictures are left out")
