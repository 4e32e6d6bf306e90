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

# %% [markdown]
# # Observing handovers without tags (thesis section 5.3, "the largest problem")
#
# The thesis needs an AprilTag on every object to find and track it, and the tag leads to awkward
# grips (Fig 5.1). `observation: tagless` finds a known object from its reference photograph
# alone (`handoverlib.frames.tagless`): in a recording, what stands out of the session's
# background less the hands and arms, matched with each reference's silhouette and colours and
# tracked from frame to frame; in a single shot, without a background, what stands out of the
# room estimated from the shot itself. Here the same study is observed both ways: the twin with its tags,
# and the tag-free twin (the same sessions, poses and truth, no label on the objects, the hands
# free of its pull) without them; then the thesis's real frames, where no tag detector can help.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
import pandas as pd
from handoverlib.classification.classes import true_classes
from handoverlib.frames.objects import load_objects
from handoverlib.synth.evaluate import compare_extractions
from handoverlib.synth.figures import plot_outline_panels
from handoverlib.synth.tagless import figure_frames_without_tags, real_shots_without_tags, worst_frames
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import tag_and_tagless

nb = open_section(profile, "tagless", reports_dir=reports_dir, overrides=overrides)
runs = tag_and_tagless(nb.profile, progress=not nb.quiet)
if not runs:
    print(f"the profile {nb.profile.name} has no twin: nothing to compare against the truth")

# %% [markdown]
# ## Tag and tag-free side by side, against the truth
#
# Rotation error of the samples, grasp-centre error, the handover moments found (precision and
# recall against the true phases), samples kept, and the clustering's chosen k and adjusted Rand
# against the true classes (the profile's clustering settings for both).

# %%
if runs:
    twin, _ = runs["tag"]
    side_by_side = compare_extractions({way: run for way, (_, run) in runs.items()},
                                       {way: study.truth("frames") for way, (study, _) in runs.items()},
                                       nb.settings.clustering, true_classes(twin))
    side_by_side.index.name = "observation"
    nb.table("tag_vs_tagless", side_by_side)
    nb.record(tag_vs_tagless=side_by_side.to_dict(orient="index"))
    display(side_by_side.round(3))

# %% [markdown]
# ## Samples kept per object, and why the tag-free frames were rejected

# %%
if runs:
    per_object = pd.DataFrame({way: run.samples["object"].value_counts() for way, (_, run) in runs.items()})
    per_object = per_object.fillna(0).astype(int).sort_values("tag", ascending=False)
    nb.table("samples_per_object", per_object)
    reasons = pd.DataFrame({way: run.rejections["reason"].value_counts() for way, (_, run) in runs.items()})
    nb.table("tagless_rejections_by_reason", reasons.fillna(0).astype(int))
    display(per_object.T, reasons.fillna(0).astype(int))

# %% [markdown]
# ## The tag-free samples furthest from the truth (found: orange, true: blue)

# %%
if runs:
    tagfree, tagless_run = runs["tagless"]
    panels = worst_frames(tagfree, tagless_run.samples, tagfree.truth("frames"), n=6)
    if panels:
        fig = plot_outline_panels(panels)
        nb.figure("worst_tagless_frames", fig)
        display(fig)

# %% [markdown]
# ## The thesis's real Kinect shots, their tag painted over
#
# Each shot of a training object (`thesis-data/captures`) with its tag's label painted over from
# its surroundings (and counted as hidden); the object found without it, its rotation against the
# one the tag gives.

# %%
data = nb.workspace.thesis_data
if (data / "captures" / "captures.csv").is_file():
    thesis_objects = load_objects(data / "objects")
    shots, shot_panels = real_shots_without_tags(data / "captures", thesis_objects)
    nb.table("real_shots", shots[["capture", "object", "rotation_diff_deg", "found_object", "located", "tag_found",
                                  "in_library", "rotation_tag_deg", "rotation_tagless_deg", "reason"]], index=False)
    compared = shots[shots["tag_found"] & shots["in_library"]].assign(right_object=lambda t: t["found_object"] == t["object"])
    summary = compared.groupby("object").agg(shots=("capture", "size"), located=("located", "sum"),
                                             right_object=("right_object", "sum"),
                                             rotation_diff_median_deg=("rotation_diff_deg", "median"))
    nb.table("real_shots_per_object", summary)
    display(summary)
    if shot_panels:
        fig = plot_outline_panels(shot_panels[:9], half=300)
        nb.figure("real_shots_tagless", fig)
        display(fig)
else:
    print("../shared/thesis-data is absent: no real shots")

# %% [markdown]
# ## The thesis's five published handover frames, no tag readable
#
# Their tags are drawn over (`thesis-data/figure-frames`), so no tag detector reads them; the
# drawing is painted over like a shot's label and the object searched inside the region square
# drawn on them. The author's drawn extraction output (`<n>_obj.jpg`) is beside each.

# %%
if (data / "figure-frames").is_dir():
    found, frame_panels = figure_frames_without_tags(data / "figure-frames", load_objects(data / "objects"))
    nb.table("real_frames", found, index=False)
    display(found)
    fig = plot_outline_panels([p for p, _ in frame_panels], beside=[a for _, a in frame_panels], half=300)
    nb.figure("real_frames_tagless", fig)
    display(fig)
