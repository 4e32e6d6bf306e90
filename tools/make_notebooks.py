"""Write the notebooks of notebooks/ from the cell sources below (outputs stay out of git).

Run ``python tools/make_notebooks.py`` after editing a notebook's cells here; editing the
notebook in JupyterLab and saving it without outputs works too (``make strip``).
"""
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent / "notebooks"


def notebook(cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    for kind, source in cells:
        if kind == "md":
            nb.cells.append(nbformat.v4.new_markdown_cell(source.strip()))
        else:
            cell = nbformat.v4.new_code_cell(source.strip())
            if kind == "parameters":
                cell.metadata["tags"] = ["parameters"]
            nb.cells.append(cell)
    return nb


PARAMETERS = """
profile = "default"
output_dir = "reports/default/NOTEBOOK"
study_dir = "data/synthetic/default"   # the runner injects the profile's resolved study folder
objects_dir = None                     # None: the study's objects
convention = "corrected"
seed = 0
description = ""
study = {}"""


def parameters(notebook: str) -> tuple[str, str]:
    return ("parameters", PARAMETERS.replace("NOTEBOOK", notebook))


REFERENCE_OBJECTS = [
    ("md", """
# Reference objects (thesis Fig 3.3 and 3.4)

The ground-truth pose of every object: its reference image, its binary mask, the AprilTag and the
centre of mass the features are measured from. Parameters come from the profile (`params/`)."""),
    parameters("00_reference_objects"),
    ("code", """
from pathlib import Path
import pandas as pd
from handoverlib import figures
from handoverlib.objects import load_objects
from handoverlib.params import resolve_objects_dir

out = Path(output_dir)
folder = resolve_objects_dir({"objects_dir": objects_dir, "study_dir": study_dir}, profile)
objects = load_objects(folder)
print(f"{len(objects)} objects from {folder}")"""),
    ("md", "## Fig 3.3: reference images with mask outline, tag and centre of mass"),
    ("code", """
fig = figures.plot_reference_objects(objects.values(), show_db_centre=True)
figures.save_figure(fig, out, "fig3_3_reference_objects")
fig"""),
    ("md", "## Fig 3.4: binary masks"),
    ("code", """
fig = figures.plot_masks(objects.values())
figures.save_figure(fig, out, "fig3_4_masks")
fig"""),
    ("md", """
## Object properties

Areas by both definitions (contour: the thesis's text; bounding box: its code), the diagonal, and
the centre of mass next to the centre stored in `objects.db` (the thesis's own db measured it on
the mirrored, unthresholded mask, so there its x is mirrored)."""),
    ("code", """
table = pd.DataFrame([{
    "tag": o.tag_id, "object": o.name,
    "contour_area_px2": o.shape.contour_area, "bbox_area_px2": o.shape.bbox_area,
    "diagonal_px": round(o.shape.diagonal, 1),
    "centre_x": round(o.centre[0], 1), "centre_y": round(o.centre[1], 1),
    "db_centre_x": o.db_centre[0], "db_centre_y": o.db_centre[1],
} for o in objects.values()]).sort_values("tag")
out.mkdir(parents=True, exist_ok=True)
table.to_csv(out / "object_properties.csv", index=False)
table"""),
]

SYNTHETIC_STUDY = [
    ("md", """
# The synthetic study: a digital twin of the thesis experiment

The thesis's recordings were never published; this notebook shows the twin the package generates
in their place (`handover synth`), with the ground truth every later stage is measured against."""),
    parameters("00_synthetic_study"),
    ("code", """
from pathlib import Path
import cv2, numpy as np, pandas as pd
from handoverlib import figures
from handoverlib.imageio import read_image
from handoverlib.study import Study
from handoverlib.synth.catalogue import TEST
from handoverlib.synth.drawing import render_object
from handoverlib.synth.evaluate import evaluate_frames, summarise, truth_homography, truth_polygon
from handoverlib.tags import Roi
from handoverlib.thesis import thesis_data_dir

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
twin = Study.open(study_dir)
frames = twin.truth("frames")
size_mb = sum(p.stat().st_size for p in twin.root.rglob("*") if p.is_file()) / 1e6
moments = int((frames["phase"] == "moment").sum())
print(f"{twin.name}: {len(twin.sessions)} sessions, {len(frames)} frames, "
      f"{moments} handover-moment frames, {size_mb:.0f} MB on disk")"""),
    ("md", "## The objects: 15 handed over, 12 only photographed (class in brackets is the twin's truth)"),
    ("code", """
truth_objects = twin.truth("objects")
classes = dict(zip(truth_objects["tag_id"], truth_objects["class"]))
train = list(twin.objects.values())
test = [render_object(spec, seed=seed) for spec in TEST]
fig = figures.plot_contact_sheet([o.image for o in train] + [o.image for o in test],
                                 [f"{o.name} ({classes[o.tag_id]})" for o in train] + [f"new: {o.spec.name} ({o.spec.handover_class})" for o in test],
                                 masks=[o.mask for o in train] + [o.mask for o in test])
figures.save_figure(fig, out, "objects_contact_sheet")
fig"""),
    ("md", """
## One handover, phase by phase, with the truth drawn on it

Yellow: the ROI; orange: the true tag; cyan: the true hand outline. Only the *moment* frames are
handover moments; the thesis's ROI test also flags approach, exchange and after frames whose tag
is in the ROI (the false positives of Fig 3.7)."""),
    ("code", """
def show_handover(object_name):
    rows = frames[(frames["session"] == twin.sessions[0].name) & (frames["object"] == object_name)]
    rows = rows.groupby("phase", sort=False).head(1)
    images = [read_image(twin.root / "recordings" / r.session / "rgb" / r.frame, mirrored=True) for r in rows.itertuples()]
    obj = twin.objects[int(rows["tag_id"].iloc[0])]
    return figures.plot_frames_with_truth(
        images, [truth_homography(r) for _, r in rows.iterrows()], [truth_polygon(r) for _, r in rows.iterrows()],
        obj.tag_corners, [f"{r.phase} ({r.hands}), {r.rotation_deg:.0f} deg" for r in rows.itertuples()],
        Roi().bounds(images[0].shape))

for name in ("hammer", "cup"):
    fig = show_handover(name)
    figures.save_figure(fig, out, f"phases_{name}")
fig"""),
    ("md", "## RGB-D captures: the twin next to the thesis's real Kinect shots (when ../shared/thesis-data is present)"),
    ("code", """
def twin_capture(name, k=0):
    colour, depth = twin.captures("train")[name][k]
    return (f"twin {name}", read_image(colour, mirrored=True), np.fromfile(depth, "<f4").reshape(424, 512)[:, ::-1])

rows = [twin_capture("knife"), twin_capture("glass")]
real = thesis_data_dir() / "captures"
if (real / "captures.csv").is_file():
    for shot, name in (("0", "knife"), ("glass", "glass")):
        rows.append((f"real {name}", read_image(real / "registered" / f"{shot}.jpg", mirrored=True),
                     np.fromfile(real / "depth" / shot, "<f4").reshape(424, 512)[:, ::-1]))
else:
    print("thesis assets not found: showing the twin's captures only")
fig = figures.plot_captures(rows)
figures.save_figure(fig, out, "rgbd_captures")
fig"""),
    ("md", "## The truth's class structure"),
    ("code", """
handovers = twin.truth("handovers")
train_classes = dict(zip(truth_objects[truth_objects["training"]]["object"], truth_objects[truth_objects["training"]]["class"]))
fig = figures.plot_true_handovers(handovers, train_classes)
figures.save_figure(fig, out, "true_handover_styles")
table = truth_objects[["tag_id", "object", "class", "behaviour", "training", "glass"]]
table.to_csv(out / "true_classes.csv", index=False)
fig"""),
    ("code", "table.groupby(['training', 'class'])['object'].apply(', '.join).to_frame()"),
    ("md", """
## The per-frame extraction on the handover moments, against the truth

Tags decoded, rotation error and grasp-centre error (reference pose, against the rectangle a
perfect skin segmentation would fit), by participant: the givers whose skin lies outside the
thesis's fixed YCrCb range are where the grasp goes missing."""),
    ("code", """
evaluation = evaluate_frames(twin, frames[frames["phase"] == "moment"], progress=True)
summary = pd.Series(summarise(evaluation)).round(3)
evaluation.to_csv(out / "moment_frames_vs_truth.csv", index=False)
summary.to_frame("value").to_csv(out / "extraction_vs_truth.csv")
print(summary.to_string())"""),
    ("code", """
people = twin.truth("participants").set_index("participant")
by_giver = evaluation.groupby("giver").agg(frames=("frame", "size"), grasp_found=("grasp_centre_error_px", lambda s: s.notna().mean()),
                                           centre_error_px=("grasp_centre_error_px", "median"))
by_giver.join(people[["skin_y", "skin_cr", "skin_cb", "in_thesis_skin_range"]]).round(2)"""),
]

if __name__ == "__main__":
    ROOT.mkdir(exist_ok=True)
    nbformat.write(notebook(REFERENCE_OBJECTS), ROOT / "00_reference_objects.ipynb")
    nbformat.write(notebook(SYNTHETIC_STUDY), ROOT / "00_synthetic_study.ipynb")
