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

EXTRACTION = [
    ("md", """
# Extraction at study scale (thesis section 3.3.2, Fig 3.5-3.7)

Every frame of every session becomes a sample or a rejection with its reason. The thesis flagged
every frame with a tag in the ROI and removed the wrong ones by hand; here a filter does it
(object still, one hand, not yet handed over) and each giver's skin range is calibrated from their
own frames. On the twin, every step is measured against the truth."""),
    parameters("01_extraction"),
    ("code", """
from pathlib import Path
import pandas as pd
from handoverlib import figures
from handoverlib.extract import Observation
from handoverlib.extraction import StudyExtractionSettings, dropped_by_filter, extract_study, observe_frame, skin_ranges
from handoverlib.extract import ExtractionSettings
from handoverlib.study import Study, StudyError
from handoverlib.synth.evaluate import evaluate_filter, evaluate_samples

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
cache = Path("data") / "extracted" / profile
settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
result = extract_study(study, cache / "auto", settings)
baseline = extract_study(study, cache / "thesis", StudyExtractionSettings(frame=settings.frame, filter="thesis", calibration="fixed"))
result.samples.to_csv(out / "samples.csv", index=False)
result.rejections.to_csv(out / "rejections.csv", index=False)
print(f"{len(result.frames)} frames -> {len(result.samples)} samples; thesis-style (every flagged frame): {len(baseline.samples)}")"""),
    ("md", "## Rejections by reason"),
    ("code", """
counts = result.rejections["reason"].value_counts()
counts.to_frame("frames").to_csv(out / "rejections_by_reason.csv")
fig = figures.plot_counts(counts, "Why frames were not taken as handover samples")
figures.save_figure(fig, out, "rejections_by_reason")
fig"""),
    ("md", "## Skin range per giver (calibrated from their own frames; the thesis's fixed range is Cr 133-173, Cb 77-127)"),
    ("code", """
try:
    people = study.truth("participants").set_index("participant")[["skin_y", "skin_cr", "skin_cb", "in_thesis_skin_range"]]
    table = result.skin.set_index("giver").join(people)
except StudyError:
    table = result.skin.set_index("giver")
table.to_csv(out / "skin_ranges.csv")
table"""),
    ("md", """
## Fig 3.5-3.7: handover frames, the object masked out and the grasp region

A bottle and a hammer at the handover moment, and a false positive the thesis removed by hand:
the receiver's grasp on the hammer after it changed hands (taken by the thesis-style
extraction, rejected by the filter)."""),
    ("code", """
ranges = skin_ranges(result.skin)
def example(rows, title):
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
fig = figures.plot_observations([p for p in panels if p is not None])
figures.save_figure(fig, out, "fig3_5_3_7_observations")
fig"""),
    ("md", "## The filter against the truth, next to the thesis-style extraction (every flagged frame kept)"),
    ("code", """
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
    display(comparison.round(3))"""),
    ("md", "## Per-stage error against the truth (samples of the filtered extraction)"),
    ("code", """
if truth is not None:
    errors = evaluate_samples(result.samples, truth)
    summary = errors[["rotation_error_deg", "grasp_centre_error_px", "grasp_area_ratio"]].describe(percentiles=[0.5, 0.9]).T
    summary.to_csv(out / "errors_vs_truth.csv")
    fig = figures.plot_error_distributions(errors, {"rotation_error_deg": "rotation error (degrees)",
                                                    "grasp_centre_error_px": "grasp centre error (reference px)",
                                                    "grasp_area_ratio": "grasp area, found / true"})
    figures.save_figure(fig, out, "errors_vs_truth")
    display(summary.round(3))"""),
]

if __name__ == "__main__":
    ROOT.mkdir(exist_ok=True)
    nbformat.write(notebook(REFERENCE_OBJECTS), ROOT / "00_reference_objects.ipynb")
    nbformat.write(notebook(SYNTHETIC_STUDY), ROOT / "00_synthetic_study.ipynb")
    nbformat.write(notebook(EXTRACTION), ROOT / "01_extraction.ipynb")
