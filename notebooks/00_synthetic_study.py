# ---
# jupyter:
#   handover:
#     requires:
#     - twin_dir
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
# # The synthetic study: a digital twin of the thesis experiment
#
# The thesis's recordings were never published; this notebook shows the twin the package generates
# in their place (`handover synth`), with the ground truth every later stage is measured against.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
import pandas as pd
from handoverlib.synth import figures
from handoverlib.rgbd.capture import read_capture
from handoverlib.study.layout import depth_of
from handoverlib.study.observation import read_study_frame
from handoverlib.synth.catalogue import TEST
from handoverlib.synth.drawing import render_object
from handoverlib.synth.evaluate import evaluate_frames, summarise, truth_homography, truth_polygon
from handoverlib.frames.tags import Roi
from handoverlib.workflow.notebook import open_section

nb = open_section(profile, "synthetic_study", reports_dir=reports_dir, overrides=overrides)
twin = nb.twin                            # the notebook needs a twin (its metadata: handover.requires)
frames = twin.truth("frames")
size_mb = sum(p.stat().st_size for p in twin.root.rglob("*") if p.is_file()) / 1e6
moments = int((frames["phase"] == "moment").sum())
print(f"{twin.name}: {len(twin.sessions)} sessions, {len(frames)} frames, "
      f"{moments} handover-moment frames, {size_mb:.0f} MB on disk")

# %% [markdown]
# ## The objects: 15 handed over, 12 only photographed (class in brackets is the twin's truth)

# %%
truth_objects = twin.truth("objects")
classes = dict(zip(truth_objects["tag_id"], truth_objects["class"]))
train = list(twin.objects.values())
test = [render_object(spec, seed=nb.settings.study.seed) for spec in TEST]
fig = figures.plot_contact_sheet([o.image for o in train] + [o.image for o in test],
                                 [f"{o.name} ({classes[o.tag_id]})" for o in train] + [f"new: {o.spec.name} ({o.spec.handover_class})" for o in test],
                                 masks=[o.mask for o in train] + [o.mask for o in test])
nb.figure("objects_contact_sheet", fig)
fig


# %% [markdown]
# ## One handover, phase by phase, with the truth drawn on it
#
# Yellow: the ROI; orange: the true tag; cyan: the true hand outline. Only the *moment* frames are
# handover moments; the thesis's ROI test also flags approach, exchange and after frames whose tag
# is in the ROI (the false positives of Fig 3.7).

# %%
def show_handover(object_name):
    rows = frames[(frames["session"] == twin.sessions[0].name) & (frames["object"] == object_name)]
    rows = rows.groupby("phase", sort=False).head(1)
    images = [read_study_frame(twin, r.session, r.frame) for r in rows.itertuples()]
    obj = twin.objects[int(rows["tag_id"].iloc[0])]
    return figures.plot_frames_with_truth(
        images, [truth_homography(r) for _, r in rows.iterrows()], [truth_polygon(r) for _, r in rows.iterrows()],
        obj.tag_corners, [f"{r.phase} ({r.hands}), {r.rotation_deg:.0f} deg" for r in rows.itertuples()],
        Roi().bounds(images[0].shape))

for name in ("hammer", "cup"):
    fig = show_handover(name)
    nb.figure(f"phases_{name}", fig)
fig


# %% [markdown]
# ## RGB-D captures: the twin next to the thesis's real Kinect shots (when ../shared/thesis-data is present)

# %%
def panel(title, colour, depth):
    capture = read_capture(colour, depth)
    return (title, capture.colour, capture.depth)

def twin_capture(name, k=0):
    return panel(f"twin {name}", *twin.captures("train")[name][k])

rows = [twin_capture("knife"), twin_capture("glass")]
real = nb.workspace.thesis_data / "captures"
if (real / "captures.csv").is_file():
    for shot, name in (("0", "knife"), ("glass", "glass")):
        colour = real / "registered" / f"{shot}.jpg"
        rows.append(panel(f"real {name}", colour, depth_of(colour)))
else:
    print("thesis assets not found: showing the twin's captures only")
fig = figures.plot_captures(rows)
nb.figure("rgbd_captures", fig)
fig

# %% [markdown]
# ## The truth's class structure

# %%
handovers = twin.truth("handovers")
train_classes = dict(zip(truth_objects[truth_objects["training"]]["object"], truth_objects[truth_objects["training"]]["class"]))
fig = figures.plot_true_handovers(handovers, train_classes)
nb.figure("true_handover_styles", fig)
table = truth_objects[["tag_id", "object", "class", "behaviour", "training", "glass"]]
table.to_csv(nb.path("true_classes.csv"), index=False)
fig

# %%
table.groupby(['training', 'class'])['object'].apply(', '.join).to_frame()

# %% [markdown]
# ## The per-frame extraction on the handover moments, against the truth
#
# Tags decoded, rotation error and grasp-centre error (reference pose, against the rectangle a
# perfect skin segmentation would fit), by participant: the givers whose skin lies outside the
# thesis's fixed YCrCb range are where the grasp goes missing.

# %%
evaluation = evaluate_frames(twin, frames[frames["phase"] == "moment"], progress=True)
summary = pd.Series(summarise(evaluation)).round(3)
evaluation.to_csv(nb.path("moment_frames_vs_truth.csv"), index=False)
nb.table("extraction_vs_truth", summary.to_frame("value"))
print(summary.to_string())

# %%
people = twin.truth("participants").set_index("participant")
by_giver = evaluation.groupby("giver").agg(frames=("frame", "size"), grasp_found=("grasp_centre_error_px", lambda s: s.notna().mean()),
                                           centre_error_px=("grasp_centre_error_px", "median"))
by_giver.join(people[["skin_y", "skin_cr", "skin_cb", "in_thesis_skin_range"]]).round(2)
