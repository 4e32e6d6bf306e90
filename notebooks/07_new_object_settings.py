# ---
# jupyter:
#   handover:
#     reads:
#     - classification
#     - clustering
#     - convention
#     - new_objects
#     - observation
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
# estimator, and placed on the new object in its frame. The frame is found two ways:
#
# - **tag**: the new object carries a tag (stuck as on the training objects, its up towards the
#   object's up) and has a reference (`handover objects add`); the tag's pose carries the
#   reference's frame into the capture, and the end is known;
# - **shape**: no tag; the axis comes from the silhouette (segmented by depth and colour) and
#   the end from matching it with the class's training objects. The end comes with the
#   probability that it is right, calibrated on the training objects each left out in turn; it
#   is said only from the threshold chosen there, and otherwise both candidate settings are
#   given and the robot must confirm (show the tag, or ask).
#
# On the twin, every test capture is scored against the truth, untagged and shot again with its
# tag on, next to two baselines placed in the same frame: the thesis's (the class mean drawn in
# the frame of the class's most similar training object) and the nearest training object's own
# setting.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from dataclasses import asdict
import pandas as pd
from handoverlib.transfer import figures
from IPython.display import display
from handoverlib.transfer import evaluate_settings, segmentation_errors, summarise_errors, summarise_segmentation
from handoverlib.transfer.evaluate import settings_checks
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import final_model, learn_profile_settings

nb = open_section(profile, "new_object_settings", reports_dir=reports_dir, overrides=overrides)
study = nb.study
final = final_model(study, nb.profile, nb.report_dir / "classification")   # notebook 03's, when it ran on these values
saved, settings = final.saved, final.settings
if settings is None:
    raise RuntimeError(f"{study.root} has no recordings: there are no observed handovers to learn settings from")
end_threshold = nb.settings.new_objects.end_threshold    # None: the threshold calibrated in the settings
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
# ## Which end is up, without a tag: what the end confidence means
#
# Each class's end rule was judged on its own training objects, each left out in turn and seen
# turned and shrunk as a capture shows it: the raw confidence of every such view and whether its
# end was right. An isotonic fit turns the raw confidence into the probability that the end is
# right; the threshold is the lowest raw confidence from which the ends said are right on at
# least `end_precision` of those views (and at every higher threshold). Nothing here looks at the
# new objects.

# %%
calibration = settings.end_calibration
calibration_table = pd.DataFrame([{"threshold": calibration.threshold, "end_precision": calibration.precision,
                                   "views": calibration.views, "said_share": calibration.said_share,
                                   "said_precision": calibration.said_precision,
                                   **{f"rule_{c}": r.rule for c, r in settings.ends.items()}}])
nb.table("end_calibration", calibration_table.round(4), index=False)
calibration_table.T

# %% [markdown]
# ## The twin's test objects: ours against the baselines
#
# Scored on the profile's twin (the study itself, or the twin that renders what a real study
# lacks); without one there is no truth to score against, and the notebook stops here saying so.
# `frame` says how each capture's frame was found; `rotation_error_deg` and `grasp_error_diag`
# are with the end chosen (said or not), `axis_error_deg` and `axis_grasp_error_diag` with the
# end from the truth (the axis alone). `coverage` is the share of captures whose end was said,
# `committed_precision` the share of those whose end was right, and the `committed_` medians are
# over those captures only.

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
per_object = summarise_errors(errors, ["frame", "object", "method"])
nb.table("errors_per_object", per_object.round(4))
nb.record(new_object_settings={f"{frame}/{method}": {c: float(summary.loc[(frame, method), c]) for c in (
              "median_rotation_error_deg", "median_grasp_error_diag", "median_grasp_iou", "coverage",
              "committed_precision", "median_axis_error_deg")} for frame, method in summary.index},
          rejected_test_captures=len(evaluation.rejections))
print(f"{len(evaluation.rejections)} rejected: " + "; ".join(r.reason for r in evaluation.rejections))
summary.round(3)

# %% [markdown]
# Against the targets: with a tag, ours within 5° and 0.07 of the diagonal on the median and
# better than both baselines; without, the axis within 10° on the median (within 15° for most
# objects) and the ends said right on at least 95% of the captures where they are said.

# %%
checks = settings_checks(summary, per_object)
nb.table("checks", checks, index=False)
checks

# %%
fig = figures.plot_setting_errors(errors) if not errors.empty else None
if fig is not None:
    nb.figure("error_distributions", fig, data=errors)
fig

# %%
per_object.round(3)

# %% [markdown]
# The reliability of the end confidence on the untagged test captures (ours): captures binned by
# the probability that their end is right, against the share that was; the training objects'
# left-out views, which the calibration was fitted on, beside them.

# %%
untagged = evaluation.captures[(evaluation.captures["frame"] == "shape") & evaluation.captures["class"].notna()]
training = ([calibration.probability(c) for r in settings.ends.values() for c in r.confidences],
            [b for r in settings.ends.values() for b in r.right])
fig = figures.plot_end_reliability(untagged["end_probability"], untagged["end_right"], training=training) \
    if len(untagged) else None
if fig is not None:
    nb.figure("end_reliability", fig)
fig

# %% [markdown]
# ## What each stage costs
#
# The same untagged captures scored again with the object's true end and axis given to every method
# (`frame`), and with its true class too (`frame+class`): the distance between the rows is what
# the end choice and the classifier cost; the last row is the settings' own error.

# %%
def untagged_summary(scored):
    return summarise_errors(scored.errors[scored.errors["frame"] == "shape"])


stages = {"predicted": untagged_summary(evaluation)}
for oracle in ("frame", "frame+class"):
    stages[oracle] = untagged_summary(evaluation.rescored(oracle=oracle))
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
# ## Every untagged test capture with its setting (red) and the truth's grasp (green)
#
# Where the end is left to confirm, the other end's grasp is hatched and its direction purple.
# The tagged captures follow: the frame from the tag.

# %%
from handoverlib.rgbd.capture import read_capture
from handoverlib.transfer.evaluate import capture_name, study_captures

truth = evaluation.truth.set_index("name")


def settings_grid(split):
    """The grid of a split's captures with their settings, or None when it has none."""
    colours = {capture_name(o, k, split): read_capture(c, d).colour for o, k, c, d in study_captures(twin, split)}
    items = [(colours[p.capture], p, truth.loc[p.capture, "grasp_box"]) for p in evaluation.predictions
             if p.capture in colours]
    return figures.plot_settings_grid(items, ncols=8) if items else None


fig = settings_grid("test")
if fig is not None:
    nb.figure("settings_on_test_captures", fig)
fig = settings_grid("test-tagged") if "test-tagged" in set(truth["split"]) else None
if fig is not None:
    nb.figure("settings_on_tagged_test_captures", fig)

# %% [markdown]
# ## The robust estimator against the circular mean
#
# The same captures and the same frames found in them (the tagged ones where the twin has them:
# the end known); only the estimate of each class's setting differs.

# %%
best_frame = "tag" if ("tag", "ours") in summary.index else "shape"
rows = {settings.estimator: summary.loc[(best_frame, "ours")]}
for estimator in ("robust", "circular-mean"):
    if estimator not in rows:
        other = learn_profile_settings(study, nb.profile, saved.class_objects, estimator=estimator, ends=settings.ends)
        rows[estimator] = evaluation.rescored(other).summary().loc[(best_frame, "ours")]
estimators = pd.DataFrame(rows).T
nb.table("estimators", estimators.round(4))
estimators.round(3)

# %% [markdown]
# ## Real pictures: the thesis's Kinect shots and its prepared test images
#
# No truth exists for these: the settings are drawn for a person to judge. The shots are
# registered captures of the training objects: where the registered image shows the tag, the
# frame is the author's reference's carried by it (`tag`), otherwise the shape's; the test images
# are the prepared RG-D images of new objects, turned back into approximate captures (depth from
# their blue channel), untagged.

# %%
from handoverlib.rgbd.prepare import read_prepared_folder
from handoverlib.transfer import predict_settings
from handoverlib.transfer.predict import capture_from_prepared
from handoverlib.study.layout import depth_of

real = nb.workspace.thesis_data
if real is not None and (real / "captures" / "registered").is_dir():
    shots = sorted((real / "captures" / "registered").glob("*.jpg"))
    shots = [read_capture(p, depth_of(p), name=f"shot {p.stem}") for p in shots]
    from handoverlib.frames.objects import load_objects

    shot_settings, shot_rejected = predict_settings(saved, settings, shots, end_threshold=end_threshold,
                                                    objects=load_objects(real / "objects"))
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
    real_frames = pd.DataFrame([{"picture": p.capture, "frame": p.frame_source, "class": p.cls,
                                 "end_said": p.end_said, "end_probability": round(p.end_probability, 3),
                                 "rotation_deg": round(p.setting.rotation_deg, 1),
                                 "other_end_rotation_deg": None if p.other_end is None else round(p.other_end.rotation_deg, 1)}
                                for p in shot_settings + test_settings])
    nb.table("real_images", real_frames, index=False)
    display(real_frames.groupby("frame").size().rename("pictures"))
else:
    print("no thesis data: the real pictures are left out")
