"""The result registry: every figure, table and number of the report, declared once.

:data:`ITEMS` lists the report's figures and tables in thesis order: the key (also the file's stem
in ``reports/<profile>/<section>/``), the section (the notebook's output folder), the caption, the
kind and the thesis's published figures shown beside ours. :data:`COMPARISONS` says which of the
scalar results a notebook records (``<section>/results.json``) stands next to which number of
``reference-results.yaml``. Notebooks save through :class:`~handoverlib.workflow.notebook.Section`,
which looks items up here; the report page, ``comparison.csv`` and the tests read the same
declarations, so a renamed item cannot silently empty a row.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterator, Literal

STATS = ("min", "max", "mean", "std")      # the order of the thesis's [min, max, mean, std] lists


class RegistryError(KeyError):
    """A key the registry does not declare, or one saved in the wrong section."""


@dataclass(frozen=True)
class ReportItem:
    """One figure or table of the report.

    Attributes
    ----------
    section : str
        The notebook's output folder (its stem without the order prefix).
    key : str
        The item's name and file stem: ``<key>.png`` + ``.svg`` for a figure, ``<key>.csv`` for a table.
    caption : str
    kind : {"figure", "table"}
    thesis : tuple of str
        ``published-figures/<name>.jpg`` shown beside ours.
    """

    section: str
    key: str
    caption: str
    kind: Literal["figure", "table"] = "figure"
    thesis: tuple[str, ...] = ()

    @property
    def files(self) -> tuple[str, ...]:
        """The files the item is made of, relative to the report folder."""
        if self.kind == "table":
            return (f"{self.section}/{self.key}.csv",)
        return (f"{self.section}/{self.key}.png", f"{self.section}/{self.key}.svg")

#: The report in thesis order (the thesis's figures and tables of chapters 3 and 4, and ours beside them).
ITEMS: tuple[ReportItem, ...] = (
    ReportItem("reference_objects", "fig3_3_reference_objects", "Fig 3.3: reference objects with the mask outline, "
               "the tag and the centre of mass (cross: computed, circle: objects.db)"),
    ReportItem("reference_objects", "fig3_4_masks", "Fig 3.4: binary masks of the reference objects"),
    ReportItem("reference_objects", "object_properties", "Object areas by both definitions (contour: the thesis's "
               "text; bounding box: its code), diagonal and centre", "table"),
    ReportItem("synthetic_study", "objects_contact_sheet", "The twin's objects: 15 handed over, 12 only photographed"),
    ReportItem("synthetic_study", "phases_hammer", "One handover phase by phase, the truth drawn on it (hammer)"),
    ReportItem("synthetic_study", "phases_cup", "One handover phase by phase, the truth drawn on it (cup)"),
    ReportItem("synthetic_study", "rgbd_captures", "RGB-D captures: the twin next to the thesis's Kinect shots"),
    ReportItem("synthetic_study", "true_handover_styles", "The twin's true handover styles per object"),
    ReportItem("synthetic_study", "extraction_vs_truth", "Per-frame extraction on the handover moments against "
               "the truth", "table"),
    ReportItem("extraction", "fig3_5_3_7_observations", "Fig 3.5-3.7: handover frames, the object masked out, "
               "the grasp region; a false positive (the receiver's grasp) rejected by the filter"),
    ReportItem("extraction", "rejections_by_reason", "Why frames were not taken as handover samples"),
    ReportItem("extraction", "filter_precision_recall", "The handover-frame filter against the truth, next to "
               "the thesis-style extraction", "table"),
    ReportItem("extraction", "errors_vs_truth", "Per-stage error against the truth"),
    ReportItem("extraction", "fast_path_vs_roi_search", "The fast path (partial decode, coarse tag search) "
               "against the whole-ROI search of whole frames, against the truth", "table"),
    ReportItem("extraction", "skin_ranges", "Skin range calibrated per giver (thesis: Cr 133-173, Cb 77-127)", "table"),
    ReportItem("clustering", "table4_1_principal_axes", "Table 4.1: principal axes", "table"),
    ReportItem("clustering", "fig4_1_pca_variance", "Fig 4.1: variance kept by each principal component"),
    ReportItem("clustering", "fig4_2_k_sweep", "Fig 4.2: inertia and mean silhouette against k, the chosen k marked",
               thesis=("sum-sqr-dist", "mean-silhouette")),
    ReportItem("clustering", "fig4_3_silhouettes", "Fig 4.3: per-sample silhouettes for k - 1, k, k + 1",
               thesis=("silhouette_6",)),
    ReportItem("clustering", "fig4_4_clusters", "Fig 4.4: samples and centroids in the principal components"),
    ReportItem("clustering", "fig4_5_heat_map", "Fig 4.5: samples of each object in each cluster",
               thesis=("obj-sample-assignment",)),
    ReportItem("clustering", "fig4_5_heat_map_thesis", "Fig 4.5 as the thesis published it (k = 6), redrawn "
               "from its numbers"),
    ReportItem("clustering", "table4_2_assignment", "Table 4.2: object to class, next to the thesis's", "table"),
    ReportItem("clustering", "clusterers", "Other clusterers on the same features (adjusted Rand index)", "table"),
    ReportItem("clustering", "fig4_6_settings_on_objects", "Fig 4.6: the class settings drawn on the objects",
               thesis=("objects",)),
    ReportItem("clustering", "clustering_vs_thesis", "Every number of section 4.1 next to the thesis's", "table"),
    ReportItem("classification", "fig3_9_rgbd", "Fig 3.9: colour, depth and the RG-D image the network sees"),
    ReportItem("classification", "table4_3_test_objects", "Table 4.3: the objects never handed over", "table"),
    ReportItem("classification", "table4_4_accuracy", "Table 4.4: validation and test accuracy over the folds", "table"),
    ReportItem("classification", "methods", "The learners side by side on the same folds: twin validation and "
               "test accuracy, worst object, glass objects, real test images (balanced accuracy), time", "table"),
    ReportItem("classification", "fig4_7_curves", "Fig 4.7: loss and accuracy per epoch, every fold",
               thesis=("loss", "val", "test")),
    ReportItem("classification", "table4_5_per_object", "Table 4.5: test accuracy per new object", "table"),
    ReportItem("classification", "fig4_8_confusion", "Fig 4.8: confusion matrix of the best fold", thesis=("confmat",)),
    ReportItem("classification", "table4_6_precision_recall", "Table 4.6: precision, recall and F1 per class", "table"),
    ReportItem("classification", "fig4_9_mispredicted", "Fig 4.9 and Appendix A: mispredicted test images"),
    ReportItem("classification", "leave_one_object_out", "Leave one training object out", "table"),
    ReportItem("classification", "real_test_images", "Sim-to-real: the final model on the real thesis test images",
               "table"),
    ReportItem("classification", "real_test_images_pictures", "Sim-to-real: every real test image with its "
               "prediction (green right, red wrong)"),
    ReportItem("classification", "real_test_images_confusion", "Sim-to-real: confusion matrix on the real test "
               "images, with the balanced accuracy"),
    ReportItem("classification", "classification_vs_thesis", "Every number of section 4.2 next to the thesis's",
               "table"),
    ReportItem("object_impact", "table4_7_pairs", "Table 4.7: the object pairs in the order they are added", "table"),
    ReportItem("object_impact", "table4_9_impact", "Tables 4.8-4.9: accuracy against the number of objects", "table"),
    ReportItem("object_impact", "fig4_10_object_impact", "Fig 4.10: validation and test accuracy against the "
               "number of training objects", thesis=("object-impact-acc",)),
    ReportItem("object_impact", "fig4_11_per_object", "Fig 4.11: test accuracy of each new object against the "
               "number of training objects", thesis=("object-impact-confmat",)),
    ReportItem("object_impact", "object_impact_vs_thesis", "Every number of Table 4.9 next to the thesis's", "table"),
    ReportItem("explore_clusters", "explorer", "The cluster explorer (notebook 05) at the profile's k"),
    ReportItem("text_vs_code", "conventions_summary", "Text vs code: the clustering of the same study under each "
               "convention (chosen k, agreement with each other and with the truth)", "table"),
    ReportItem("text_vs_code", "conventions_heat_maps", "Text vs code: the heat map of Fig 4.5 under each convention"),
    ReportItem("text_vs_code", "conventions_classes", "Text vs code: every object's cluster under each convention",
               "table"),
    ReportItem("text_vs_code", "conventions_errors", "Text vs code: rotation and grasp-centre errors against the "
               "truth under each convention", "table"),
    ReportItem("new_object_settings", "class_settings", "New objects: each class's handover setting learned from "
               "the observed handovers, in the objects' own frames", "table"),
    ReportItem("new_object_settings", "class_settings_on_objects", "New objects: each class's setting drawn on its "
               "training objects (red: grasp; white: the object's up, red arrow: where it points when presented)"),
    ReportItem("new_object_settings", "settings_on_test_captures", "New objects: the setting predicted for every "
               "twin test capture (red: ours, green: the truth's grasp, green dashed: the receiver's part)"),
    ReportItem("new_object_settings", "settings_on_real_images", "New objects: the setting predicted for the real "
               "thesis shots and test images (no truth: for a person to judge)"),
    ReportItem("new_object_settings", "errors_summary", "New objects: rotation, grasp-centre and grasp IoU errors "
               "against the twin's truth, ours and the two baselines, tagged and untagged: coverage and committed "
               "precision of the ends said, the errors over them and with the end from the truth", "table"),
    ReportItem("new_object_settings", "errors_per_object", "New objects: the errors per test object", "table"),
    ReportItem("new_object_settings", "error_decomposition", "New objects: the errors again with the true end and "
               "axis given (frame), and the true class too: what each stage costs", "table"),
    ReportItem("new_object_settings", "segmentation", "New objects: how each test object was segmented, against "
               "the twin's true silhouette (segmented area over the true one, centroid error over the diagonal)",
               "table"),
    ReportItem("new_object_settings", "error_distributions", "New objects: the distributions of the errors, ours "
               "against the baselines"),
    ReportItem("new_object_settings", "estimators", "New objects: the robust estimator against the circular mean "
               "(the same frames, the errors on the twin's test captures)", "table"),
    ReportItem("new_object_settings", "errors", "New objects: every test capture's errors by method, how its "
               "frame was found (tag or shape) and whether its end was said and right", "table"),
    ReportItem("new_object_settings", "end_calibration", "New objects: the end threshold and what it says on the "
               "training objects, each left out in turn", "table"),
    ReportItem("new_object_settings", "checks", "New objects: the targets (tagged: rotation and grasp error; "
               "untagged: axis error, ends said right) against what was measured", "table"),
    ReportItem("new_object_settings", "end_reliability", "New objects: the reliability of the end confidence "
               "(the share of ends right against their calibrated probability)"),
    ReportItem("new_object_settings", "settings_on_tagged_test_captures", "New objects: the setting predicted for "
               "every twin test capture shot with its tag on (the frame from the tag)"),
    ReportItem("new_object_settings", "real_images", "New objects: how each real picture's frame was found and "
               "its end decision", "table"),
    ReportItem("tagless", "tag_vs_tagless", "Without tags: the twin observed by its tags and the tag-free twin "
               "without them, side by side against the truth", "table"),
    ReportItem("tagless", "samples_per_object", "Without tags: samples kept per object, each way", "table"),
    ReportItem("tagless", "tagless_rejections_by_reason", "Without tags: why frames were rejected, each way", "table"),
    ReportItem("tagless", "worst_tagless_frames", "Without tags: the tag-free samples furthest from the truth "
               "(found: orange, true: blue)"),
    ReportItem("tagless", "real_shots", "Without tags: the thesis's real Kinect shots, the tag painted over, "
               "against the tag's rotation", "table"),
    ReportItem("tagless", "real_shots_per_object", "Without tags: the real shots per object", "table"),
    ReportItem("tagless", "real_shots_tagless", "Without tags: real shots located with the tag painted over "
               "(tag-free: orange, the tag's pose: blue)"),
    ReportItem("tagless", "real_frames", "Without tags: the thesis's five published handover frames", "table"),
    ReportItem("tagless", "real_frames_tagless", "Without tags: the five published handover frames, the object "
               "found without a tag beside the author's drawn output"),
)


def item(key: str, section: str | None = None) -> ReportItem:
    """The item of ``key`` (checked to belong to ``section`` when given)."""
    for entry in ITEMS:
        if entry.key == key:
            if section is not None and entry.section != section:
                raise RegistryError(f"{key!r} belongs to section {entry.section!r}, not {section!r}")
            return entry
    raise RegistryError(f"{key!r} is not a report item (handoverlib.workflow.registry.ITEMS)")


def section_items(section: str) -> list[ReportItem]:
    return [entry for entry in ITEMS if entry.section == section]


# ----------------------------------------------------------------------------- numbers next to the thesis's
@dataclass(frozen=True)
class Comparison:
    """Numbers of ``reference-results.yaml`` at ``thesis`` (a dotted path) beside ours at ``ours``
    (a dotted path into the ``results.json`` of ``section``).

    A mapping at the thesis's path is walked to its leaves, each compared with ours at the same
    keys; with ``stats``, a leaf that is a [min, max, mean, std] list gives four rows. ``label``
    makes the quantity's text from the keys walked (and the stat). ``derive``, when given, makes
    ours from our whole value at ``ours`` and the thesis's leaf instead of a lookup.
    """

    report_section: str
    section: str
    thesis: str
    ours: str
    label: Callable[..., str]
    stats: bool = False
    derive: Callable[[Any, tuple, Any], Any] | None = None


def _our_clusters(assignment: Any, keys: tuple, thesis_objects: Any) -> str | None:
    """Our cluster of each object of one of the thesis's clusters (Table 4.2)."""
    if not isinstance(assignment, dict):
        return None
    return ", ".join(f"{o}: {assignment.get(o, '-')}" for o in thesis_objects)


def _best_fold_label(cls, metric=None) -> str:
    if metric is None:
        return f"{cls.replace('_', ' ')} of the best fold (Table 4.6)"
    return f"{metric} of class {cls}, best fold (Table 4.6)"


#: Every number the thesis reports that a notebook produces, in report order.
COMPARISONS: tuple[Comparison, ...] = (
    Comparison("4.1 clustering", "clustering", "clustering_results.chosen_k", "chosen_k", lambda: "chosen k"),
    Comparison("4.1 clustering", "clustering", "clustering_results.elbow_range", "elbow_range",
               lambda: "elbow range"),
    Comparison("4.1 clustering", "clustering", "clustering_results.pca_variance_kept", "pca_variance_kept",
               lambda: "variance kept by the PCA (Table 4.1, Fig 4.1)"),
    Comparison("4.1 clustering", "clustering", "clustering_results.mean_silhouette_by_k", "mean_silhouette_by_k",
               lambda k: f"mean silhouette, k = {k} (Fig 4.2)"),
    Comparison("4.1 clustering", "clustering", "clustering_results.cluster_assignment", "object_cluster",
               lambda name: f"our clusters of the objects of thesis cluster '{name}' (Table 4.2)",
               derive=_our_clusters),
    Comparison("4.1 text vs code", "text_vs_code", "clustering_results.chosen_k", "conventions.corrected.chosen_k",
               lambda: "chosen k, corrected convention (the thesis's text)"),
    Comparison("4.1 text vs code", "text_vs_code", "clustering_results.chosen_k", "conventions.thesis-code.chosen_k",
               lambda: "chosen k, thesis-code convention (its author's code)"),
    Comparison("4.1 text vs code", "text_vs_code", "clustering_results.elbow_range", "conventions.corrected.elbow_range",
               lambda: "elbow range, corrected convention"),
    Comparison("4.1 text vs code", "text_vs_code", "clustering_results.elbow_range", "conventions.thesis-code.elbow_range",
               lambda: "elbow range, thesis-code convention"),
    Comparison("4.2 classification", "classification", "classification.results.table_4_4", "table_4_4",
               lambda split, stat: f"{split} accuracy, {stat} over folds (Table 4.4)"),
    Comparison("4.2 classification", "classification", "classification.results.table_4_5_test_accuracy_per_object",
               "table_4_5", lambda obj, stat: f"test accuracy of {obj}, {stat} over folds (Table 4.5)", stats=True),
    Comparison("4.2 classification", "classification", "classification.results.table_4_6_best_fold",
               "table_4_6", _best_fold_label),
    Comparison("4.2 object impact", "object_impact", "classification.object_impact.table_4_9", "table_4_9",
               lambda n, split, stat: f"{split} accuracy with {n} objects, {stat} (Table 4.9)", stats=True),
)


def lookup(data: Any, path: str | tuple) -> Any:
    """The value at a dotted path (or a tuple of keys) of nested mappings; None where absent.
    Keys are compared as text, so YAML's integer keys match JSON's strings."""
    parts = path.split(".") if isinstance(path, str) else path
    for part in parts:
        if not isinstance(data, dict):
            return None
        match = [k for k in data if str(k) == str(part)]
        if not match:
            return None
        data = data[match[0]]
    return data


def leaves(value: Any, stats: bool, keys: tuple = ()) -> Iterator[tuple[tuple, Any]]:
    """(keys, leaf) of nested mappings; a [min, max, mean, std] list is four leaves with ``stats``."""
    if isinstance(value, dict):
        for key, inner in value.items():
            yield from leaves(inner, stats, (*keys, key))
    elif stats and isinstance(value, list) and len(value) == len(STATS):
        for stat, inner in zip(STATS, value):
            yield (*keys, stat), inner
    else:
        yield keys, value
