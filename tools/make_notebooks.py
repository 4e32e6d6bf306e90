"""Write the notebooks of notebooks/ from the cell sources below (outputs stay out of git).

Run ``python tools/make_notebooks.py`` after editing a notebook's cells here; editing the
notebook in JupyterLab and saving it without outputs works too (``make strip``).
"""
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent / "notebooks"


def notebook(cells: list[tuple[str, str]], requires: tuple[str, ...] = ()) -> nbformat.NotebookNode:
    """``requires``: parameters that must not be None for the notebook to apply (the runner skips it otherwise)."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    if requires:
        nb.metadata["handover"] = {"requires": list(requires)}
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
twin_dir = "data/synthetic/default"    # the profile's synthetic twin (None: the profile has none)
objects_dir = None                     # None: the study's objects
assets_dir = None                      # the thesis assets the study was assembled from (thesis-assets profile)
convention = "corrected"
seed = 0
description = ""
study = {}
clustering = {}
classification = {}"""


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
from handoverlib.frames.objects import load_objects
from handoverlib.workflow.profiles import resolve_objects_dir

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
from handoverlib.study.layout import Study
from handoverlib.synth.catalogue import TEST
from handoverlib.synth.drawing import render_object
from handoverlib.synth.evaluate import evaluate_frames, summarise, truth_homography, truth_polygon
from handoverlib.frames.tags import Roi
from handoverlib.thesis import thesis_data_dir

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
twin = Study.open(twin_dir)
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
from handoverlib.frames.extract import Observation
from handoverlib.study.extraction import StudyExtractionSettings, dropped_by_filter, extract_study, observe_frame, skin_ranges
from handoverlib.workflow.pipeline import extraction_dir
from handoverlib.frames.extract import ExtractionSettings
from handoverlib.study.layout import Study, StudyError
from handoverlib.synth.evaluate import evaluate_filter, evaluate_samples

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
cache = extraction_dir(profile).parent          # data/extracted/<profile>, shared with the later notebooks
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
    print("no bottle or hammer sample to show")"""),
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

CLUSTERING = [
    ("md", """
# Clustering handovers into classes (thesis section 4.1)

The samples of the extraction (5 clustered features per handover) are scaled, reduced by PCA and
clustered by k-means for every k of the profile's range; k is chosen automatically (elbow range by
the kneedle method, then the highest mean silhouette inside it) and every object goes to the
cluster most of its samples fall in. Each result stands next to the thesis's published number.
On the twin the classes are also compared with the truth (adjusted Rand index)."""),
    parameters("02_clustering"),
    ("code", """
from pathlib import Path
import json
import pandas as pd
from handoverlib import figures
from handoverlib.clustering.estimator import class_agreement, cluster_settings, compare_clusterers
from handoverlib.frames.objects import load_objects
from handoverlib.workflow.profiles import resolve_objects_dir
from handoverlib.workflow.pipeline import cluster_samples, study_samples, true_classes
from handoverlib.study.layout import Study
from handoverlib.thesis import reference_results

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
samples = study_samples(study, profile, convention)
clustered = cluster_samples(samples, {"clustering": clustering})
model, rule = clustered.model, clustered.rule
thesis = (reference_results() or {}).get("clustering_results", {})
true_classes = true_classes(study)
print(f"{len(samples)} samples of {samples['object'].nunique()} objects")
print(json.dumps(model.choice()))
(out / "choice.json").write_text(json.dumps(model.choice(), indent=2))"""),
    ("md", "## Table 4.1: principal axes (rows: components; columns: the clustered features)"),
    ("code", """
axes = model.principal_axes()
axes.to_csv(out / "table4_1_principal_axes.csv")
dominant = axes.drop(columns="variance_ratio").abs().idxmax(axis=1).rename("dominant feature")
display(axes.round(3).join(dominant))
if thesis.get("pca_principal_axes"):
    print("thesis (Table 4.1):")
    display(pd.DataFrame(thesis["pca_principal_axes"], columns=axes.columns[:-1], index=axes.index[:len(thesis["pca_principal_axes"])]).round(3))"""),
    ("md", "## Fig 4.1: variance kept by each principal component"),
    ("code", """
fig = figures.plot_pca_variance(model.variance_ratio_all_, model.pca_.n_components_, thesis.get("pca_variance_kept"))
figures.save_figure(fig, out, "fig4_1_pca_variance")
fig"""),
    ("md", "## Fig 4.2: inertia and mean silhouette against k, the chosen k marked (thesis: elbow 5-8, k = 6)"),
    ("code", """
sweep = model.sweep_.table().set_index("k")
thesis_sil = {int(k): v for k, v in (thesis.get("mean_silhouette_by_k") or {}).items()}
sweep.join(pd.Series(thesis_sil, name="thesis_mean_silhouette")).to_csv(out / "fig4_2_k_sweep.csv")
fig = figures.plot_k_sweep(sweep, model.choice(), thesis_sil)
figures.save_figure(fig, out, "fig4_2_k_sweep")
choice = pd.DataFrame({"ours": {"k": model.k_, "elbow range": str(model.choice()["elbow_range"]),
                                "k of highest silhouette overall": model.k_silhouette_max_},
                       "thesis": {"k": thesis.get("chosen_k"), "elbow range": str(thesis.get("elbow_range")),
                                  "k of highest silhouette overall": max(thesis_sil, key=thesis_sil.get) if thesis_sil else None}})
choice.to_csv(out / "k_choice.csv")
display(choice)
fig"""),
    ("md", "## Fig 4.3: per-sample silhouettes for k - 1, k and k + 1"),
    ("code", """
fig = figures.plot_silhouettes(model.sweep_.silhouettes, model.sweep_.labels, [model.k_ - 1, model.k_, model.k_ + 1])
figures.save_figure(fig, out, "fig4_3_silhouettes")
fig"""),
    ("md", "## Fig 4.4: samples and centroids in the space of the principal components"),
    ("code", """
fig = figures.plot_clusters(model.transform(samples), model.labels_, model.kmeans_.cluster_centers_)
figures.save_figure(fig, out, "fig4_4_clusters")
fig"""),
    ("md", "## Fig 4.5: samples of each object in each cluster (boxed: the object's cluster; dashed: by plurality)"),
    ("code", """
heat, assignment = clustered.heat, clustered.assignment
heat.to_csv(out / "fig4_5_heat_map.csv")
fig = figures.plot_heat_map(heat, assignment)
figures.save_figure(fig, out, "fig4_5_heat_map")
if thesis.get("samples_per_cluster_k6"):
    published = pd.DataFrame(thesis["samples_per_cluster_k6"]).T
    published.columns = range(1, published.shape[1] + 1)
    fig_thesis = figures.plot_heat_map(published, title="Thesis (Fig 4.5, k = 6, clusters 1-6)")
    figures.save_figure(fig_thesis, out, "fig4_5_heat_map_thesis")
fig"""),
    ("md", "## Table 4.2: object -> class, next to the thesis's assignment"),
    ("code", """
table = assignment.copy()
thesis_cluster = {obj: name for name, objs in (thesis.get("cluster_assignment") or {}).items() for obj in objs}
table["thesis_cluster"] = [thesis_cluster.get(o, "") for o in table.index]
if true_classes:
    table["true_class"] = [true_classes.get(o, "") for o in table.index]
table = table.sort_values(["cluster", "share"], ascending=[True, False])
table.to_csv(out / "table4_2_assignment.csv")
classes = table.groupby("cluster").apply(lambda g: ", ".join(g.index), include_groups=False).rename("objects").to_frame()
classes["kind"] = classes.index.map(assignment.drop_duplicates("cluster").set_index("cluster")["cluster_kind"])
display(table)
display(classes)"""),
    ("md", "## Other clusterers on the same features, and agreement with the truth (adjusted Rand index of objects' classes)"),
    ("code", """
comparison = compare_clusterers(model, samples, true_classes, rule)
comparison.summary.to_csv(out / "clusterers.csv")
comparison.assignments.to_csv(out / "clusterers_assignment.csv")
if true_classes:
    print(f"k-means classes vs the twin's true classes: adjusted Rand index {class_agreement(assignment, true_classes):.3f}")
display(comparison.summary.round(3))
display(comparison.assignments)"""),
    ("md", """
## Fig 4.6: the class settings drawn on every object

Each object turned by the mean presented rotation of its class, with the class's mean grasp
region (area relative to the object, mean aspect and angle) and centre."""),
    ("code", """
settings_table = cluster_settings(samples, model.labels_, convention)
settings_table.to_csv(out / "cluster_settings.csv")
library = study.objects if objects_dir is None else load_objects(resolve_objects_dir({"objects_dir": objects_dir}, profile))
objects = {o.name: o for o in library.values()}
fig = figures.plot_settings_on_objects(objects, assignment, settings_table)
figures.save_figure(fig, out, "fig4_6_settings_on_objects")
display(settings_table.round(3))
fig"""),
]

CLASSIFICATION_SETUP = """
from pathlib import Path
import json
import time
import numpy as np
import pandas as pd
from handoverlib import figures
from handoverlib.classification import metrics
from handoverlib.classification.experiments import (ClassificationConfig, cross_validate, feature_bank, leave_one_object_out,
                                  prepare_data, save_trained, train_final)
from handoverlib.workflow.pipeline import classes_for_profile
from handoverlib.study.layout import Study
from handoverlib.frames.tags import TagDetector
from handoverlib.thesis import reference_results, thesis_data_dir

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
params = {"seed": seed, "convention": convention, "clustering": clustering, "classification": classification}
config = ClassificationConfig.from_params(params)
study = Study.open(study_dir)
thesis = (reference_results() or {}).get("classification", {})
timings = {}
started = time.perf_counter()
classes = classes_for_profile(study, params, profile)
with TagDetector() as detector:
    data = prepare_data(study, classes.object_class, classes.test_labels, config, detector=detector,
                        prepared_test=classes.prepared_test)
bank = feature_bank(data, config)
timings["images and conv features"] = time.perf_counter() - started
print(f"classes from {classes.source}: " + "; ".join(f"{c}: {', '.join(o)}" for c, o in data.class_objects.items()))
print(f"{len(data.train.table)} balanced training images, {len(data.test.table)} test images; "
      f"conv features computed once: {bank.cached}")"""

CLASSIFICATION = [
    ("md", """
# Predicting the handover class of new objects (thesis section 4.2)

Every RG-D photograph of a training object becomes augmented 227x227 images (colour with its blue
channel replaced by depth) labelled with the class the clustering gave the object; AlexNet is
trained on them (only the layers the profile names learn) and tested on the objects that were
never handed over. Folds are split by source photograph, so no copy of a validation photograph is
trained on; the thesis's split (copies shared across folds) is run too, to show what it did to the
validation accuracy. Every number stands next to the thesis's."""),
    parameters("03_classification"),
    ("code", CLASSIFICATION_SETUP),
    ("md", "## Fig 3.9: colour, depth and the RG-D image the network sees"),
    ("code", """
from handoverlib.classification.rgbd import locate_object, read_capture, rgbd_panels
rows = []
with TagDetector() as detector:
    for split in ("train", "test"):
        captures = study.captures(split)
        for name in list(captures)[:2]:
            capture = read_capture(*captures[name][0])
            # a training object is found by its tag (its reference's mask), a new one by depth
            references = {t: o for t, o in study.objects.items() if o.name == name} if split == "train" else {}
            rows.append((name, *rgbd_panels(capture, locate_object(capture, references, detector).centre)))
fig = figures.plot_rgbd_panels(rows)
figures.save_figure(fig, out, "fig3_9_rgbd")
fig"""),
    ("md", "## Table 4.3: the objects never handed over and their labels"),
    ("code", """
table = (data.test.table.groupby(["object", "class"]).size().rename("images").reset_index()
         .merge(data.test.table.groupby("object")["photo"].nunique().rename("photographs"), on="object"))
table.to_csv(out / "table4_3_test_objects.csv", index=False)
table"""),
    ("md", "## Training images per class and object (balanced)"),
    ("code", """
balance = data.train.table.groupby(["class", "object"]).size().rename("images").reset_index()
balance.to_csv(out / "training_images.csv", index=False)
balance.pivot_table(index="object", columns="class", values="images", fill_value=0)"""),
    ("md", "## Table 4.4: validation and test accuracy over the folds (leakage-free folds, and the thesis's split)"),
    ("code", """
started = time.perf_counter()
cv = cross_validate(data, config, leakage_free=True, bank=bank)
timings["cross-validation, leakage-free"] = time.perf_counter() - started
started = time.perf_counter()
cv_thesis = cross_validate(data, config, leakage_free=False, bank=bank)
timings["cross-validation, thesis split"] = time.perf_counter() - started
t44 = cv.table_4_4()
rows = {("ours, leakage-free", s): t44.loc[s] for s in t44.index}
rows.update({("ours, thesis split", s): cv_thesis.table_4_4().loc[s] for s in t44.index})
for s, v in (thesis.get("results", {}).get("table_4_4") or {}).items():
    rows[("thesis", s)] = pd.Series(v)
table44 = pd.DataFrame(rows).T.rename_axis(["run", "set"])
table44.to_csv(out / "table4_4_accuracy.csv")
print(f"test accuracy on the never-seen objects, mean over folds: {t44.loc['test', 'mean']:.3f} "
      f"(thesis: {thesis.get('results', {}).get('table_4_4', {}).get('test', {}).get('mean', 'n/a')})")
print(f"validation accuracy: leakage-free {t44.loc['validation', 'mean']:.3f}, "
      f"thesis split {cv_thesis.table_4_4().loc['validation', 'mean']:.3f}")
table44.round(3)"""),
    ("md", "## Fig 4.7: loss and accuracy per epoch, every fold"),
    ("code", """
curves = cv.curves()
curves.to_csv(out / "fig4_7_curves.csv", index=False)
fig = figures.plot_training_curves(curves)
figures.save_figure(fig, out, "fig4_7_curves")
fig"""),
    ("md", "## Table 4.5: test accuracy per object over the folds"),
    ("code", """
t45 = cv.table_4_5()
published = thesis.get("results", {}).get("table_4_5_test_accuracy_per_object") or {}
t45["thesis_mean"] = [published.get(o, [None] * 4)[2] for o in t45.index]
t45.to_csv(out / "table4_5_per_object.csv")
t45.round(3)"""),
    ("md", "## Fig 4.8 and Table 4.6: confusion matrix, precision, recall and F1 of the best fold (best on the test objects, as the thesis chose it: optimistic)"),
    ("code", """
best = cv.best_fold()
confusion = cv.confusion(best)
confusion.to_csv(out / "fig4_8_confusion.csv")
t46 = cv.table_4_6(best)
published = thesis.get("results", {}).get("table_4_6_best_fold") or {}
for m in ("precision", "recall", "f1"):
    t46[f"thesis_{m}"] = [published.get(c, {}).get(m) for c in t46.index]
t46.to_csv(out / "table4_6_precision_recall.csv")
(out / "best_fold.json").write_text(json.dumps({"fold": int(best.fold), "validation_accuracy": float(best.val_accuracy),
                                                "test_accuracy": float(metrics.accuracy(data.labels(data.test.table), best.test_pred))}))
fig = figures.plot_confusion(confusion, f"Test images, best fold ({best.fold})")
figures.save_figure(fig, out, "fig4_8_confusion")
display(t46.round(3))
fig"""),
    ("md", "## Fig 4.9 and Appendix A: mispredicted test images of the best fold"),
    ("code", """
wrong = cv.mispredicted(best)
wrong.to_csv(out / "appendix_a_mispredicted.csv", index=False)
shown = wrong.head(36)
fig = figures.plot_image_grid([data.test.images[r] for r in shown["row"]],
                              [f"{o}: {t} -> {p} ({pr:.2f})" for o, t, p, pr in
                               shown[["object", "true", "predicted", "probability"]].itertuples(index=False)])
figures.save_figure(fig, out, "fig4_9_mispredicted")
print(f"{len(wrong)} of {len(data.test.table)} test images mispredicted by fold {best.fold}")
fig"""),
    ("md", "## Leave one training object out: accuracy on each training object when it was never trained on"),
    ("code", """
if config.leave_one_object_out:
    started = time.perf_counter()
    loo = leave_one_object_out(data, config, bank=bank)
    timings["leave one object out"] = time.perf_counter() - started
    loo.to_csv(out / "leave_one_object_out.csv")
    print(f"mean over objects: {loo['accuracy'].mean():.3f}")
    display(loo.round(3))"""),
    ("md", "## The final model (every training image) and the real thesis test images (sim-to-real)"),
    ("code", """
from handoverlib.classification.experiments import evaluate_prepared
started = time.perf_counter()
model, history = train_final(data, config, bank=bank)
path = save_trained(out / "model.pt", model, data, config)
timings["final model"] = time.perf_counter() - started
print(f"model written to {path}")
real = thesis_data_dir() / "test-images-sample"
if (real / "labels.csv").is_file():
    sim_to_real = evaluate_prepared(model, data.classes, real)
    sim_to_real.to_csv(out / "real_test_images.csv", index=False)
    print(f"accuracy on the {len(sim_to_real)} real thesis test images: {sim_to_real['correct'].mean():.3f}")
    display(sim_to_real)"""),
    ("md", "## Run time of each stage"),
    ("code", """
times = pd.Series(timings, name="seconds").round(1)
times["total"] = times.sum()
times.to_frame().to_csv(out / "timings.csv")
times.to_frame()"""),
]

OBJECT_IMPACT = [
    ("md", """
# The impact of the training objects (thesis Tables 4.7-4.9, Fig 4.10-4.11)

Train on growing sets of object pairs (one per class, in the thesis's order of Table 4.7) and see
how the accuracy on the new objects grows."""),
    parameters("04_object_impact"),
    ("code", CLASSIFICATION_SETUP),
    ("md", "## Table 4.7: the pairs, in the order they are added"),
    ("code", """
from handoverlib.classification.experiments import THESIS_IMPACT_PAIRS, object_impact
pairs = pd.DataFrame(THESIS_IMPACT_PAIRS, columns=["first", "second"], index=range(1, len(THESIS_IMPACT_PAIRS) + 1))
pairs["classes"] = [", ".join(classes.object_class.get(o, "left out") for o in p) for p in THESIS_IMPACT_PAIRS]
pairs.to_csv(out / "table4_7_pairs.csv")
pairs"""),
    ("md", "## Tables 4.8-4.9 and Fig 4.10: validation and test accuracy against the number of objects"),
    ("code", """
started = time.perf_counter()
summary, per_object = object_impact(data, config, bank=bank)
timings["object impact"] = time.perf_counter() - started
published = (thesis.get("object_impact") or {}).get("table_4_9") or {}
summary["thesis_test_mean"] = [published.get(n, {}).get("test", [None] * 4)[2] for n in summary.index]
summary["thesis_validation_mean"] = [published.get(n, {}).get("validation", [None] * 4)[2] for n in summary.index]
summary.to_csv(out / "table4_9_impact.csv")
fig = figures.plot_object_impact(summary, {int(k): v for k, v in published.items()})
figures.save_figure(fig, out, "fig4_10_object_impact")
display(summary.round(3))
fig"""),
    ("md", "## Fig 4.11: test accuracy of every new object against the number of training objects"),
    ("code", """
per_object.to_csv(out / "fig4_11_per_object.csv")
fig = figures.plot_object_impact_per_object(per_object)
figures.save_figure(fig, out, "fig4_11_per_object")
fig"""),
    ("code", """
times = pd.Series(timings, name="seconds").round(1)
times.to_frame().to_csv(out / "timings.csv")
times.to_frame()"""),
]

EXPLORER = [
    ("md", """
# Cluster explorer

Pick the features, scaling, PCA components, clusterer, k and objects on the left; the curves, the
heat map, the scatter and the class settings drawn on the objects update together. Click a point
of the scatter to see its frame and the grasp the extraction found. The k-means sweep of each
choice of features, scaling, components and objects is computed once, so moving k answers from
memory. Run it in JupyterLab (`make lab`); under papermill it saves the view at the profile's k."""),
    parameters("05_explore_clusters"),
    ("code", """
from pathlib import Path
import time
from handoverlib import figures
from handoverlib.clustering.explorer import ClusterExplorer, ExplorerApp, ExplorerSettings, cached_sources
from handoverlib.study.extraction import skin_ranges
from handoverlib.workflow.profiles import clustering_settings
from handoverlib.workflow.pipeline import study_extraction
from handoverlib.study.layout import Study

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
extraction = study_extraction(study, profile, convention)
chosen = clustering_settings({"clustering": clustering})
explorer = ClusterExplorer(extraction.samples, k_range=chosen["k_range"], n_init=chosen["n_init"],
                           rule=chosen["rule"], convention=convention)
n_components = chosen["n_components"] if isinstance(chosen["n_components"], int) else 3
app = ExplorerApp(explorer, objects={o.name: o for o in study.objects.values()}, study=study,
                  skin=skin_ranges(extraction.skin), settings=ExplorerSettings(n_components=n_components),
                  sources=cached_sources(), source=profile)   # "study": the other profiles already extracted
app.widget"""),
    ("md", "## The view at the profile's k, saved for the report; and how fast a new k answers"),
    ("code", """
view = app.view
fig = figures.plot_heat_map(view.heat, view.assignment, title=f"Explorer: k = {view.settings.k}, {view.settings.clusterer}")
figures.save_figure(fig, out, "explorer")
started = time.perf_counter()
swept = [int(k) for k in view.sweep["k"] if k != view.settings.k]
explorer.view(ExplorerSettings(n_components=n_components, k=min(swept, key=lambda k: abs(k - view.settings.k))))
print(f"{len(explorer.samples)} samples: a new k answered in {time.perf_counter() - started:.3f} s (sweep cached)")
fig"""),
]

if __name__ == "__main__":
    ROOT.mkdir(exist_ok=True)
    nbformat.write(notebook(REFERENCE_OBJECTS), ROOT / "00_reference_objects.ipynb")
    nbformat.write(notebook(SYNTHETIC_STUDY, requires=("twin_dir",)), ROOT / "00_synthetic_study.ipynb")
    nbformat.write(notebook(EXTRACTION), ROOT / "01_extraction.ipynb")
    nbformat.write(notebook(CLUSTERING), ROOT / "02_clustering.ipynb")
    nbformat.write(notebook(CLASSIFICATION), ROOT / "03_classification.ipynb")
    nbformat.write(notebook(OBJECT_IMPACT), ROOT / "04_object_impact.ipynb")
    nbformat.write(notebook(EXPLORER), ROOT / "05_explore_clusters.ipynb")
