"""The classes a classifier learns: from the clustering's object assignment, or the thesis's.

The training objects' classes come from the clustering (named by the labels the test objects
carry) or from the thesis's published assignment (Table 4.2); the test objects' labels from the
study's ``test_objects``.
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from handoverlib.errors import DatasetError, HandoverError
from handoverlib.study.layout import Study, StudyError

log = logging.getLogger(__name__)


def training_classes(assignment: pd.DataFrame) -> dict[str, int]:
    """Object -> cluster for the clusters holding two or more objects (``cluster_kind == "class"``)."""
    kept = assignment[(assignment["cluster"] >= 0) & (assignment["cluster_kind"] == "class")]
    if kept["cluster"].nunique() < 2:
        raise DatasetError(f"the assignment has {kept['cluster'].nunique()} classes of two or more objects; "
                           "a classifier needs at least two")
    return {str(o): int(c) for o, c in kept["cluster"].items()}


def name_classes(object_cluster: Mapping[str, int], reference: Mapping[str, str] | None) -> dict[int, str]:
    """Name every cluster by the label most of its objects carry in ``reference`` (object -> label).

    ``reference`` is what the test labels are written in: the twin's true classes, or the
    thesis's published assignment. Without it, or for a cluster none of whose objects is in it,
    the name is ``"cluster <c>"``. When two clusters earn one name, the larger keeps it and the
    other becomes ``"<name> (cluster <c>)"`` (logged): no test object carries that label, so
    its predictions count as errors, which is what such a split costs.
    """
    sizes = pd.Series(list(object_cluster.values())).value_counts()
    names: dict[int, str] = {}
    for c in sorted(set(object_cluster.values()), key=lambda c: (-sizes[c], c)):
        labels = [reference[o] for o, k in object_cluster.items() if k == c and reference and o in reference]
        name = pd.Series(labels).mode().iloc[0] if labels else f"cluster {c}"
        if name in names.values():
            log.warning("clusters share the label %r: cluster %d is named %r", name, c, f"{name} (cluster {c})")
            name = f"{name} (cluster {c})"
        names[c] = name
    return dict(sorted(names.items()))


def thesis_classes(reference_results: Mapping) -> dict[str, str]:
    """Object -> class letter from the thesis's published assignment (Table 4.2).

    Its cluster "one" is the test labels' class A (thin tools), "three" class B (containers);
    the single-object clusters keep their number as a name.
    """
    letters = {"one": "A", "three": "B"}
    assignment = reference_results["clustering_results"]["cluster_assignment"]
    return {obj: letters.get(name, name) for name, objs in assignment.items() for obj in objs}


def true_classes(study: Study) -> dict[str, str] | None:
    """Training object -> true class of a synthetic study (None for recorded ones)."""
    try:
        truth = study.truth("objects")
    except StudyError:
        return None
    truth = truth[truth["training"].astype(bool)]
    return dict(zip(truth["object"], truth["class"].astype(str)))


def glass_objects(study: Study) -> list[str]:
    """Objects made of glass in a synthetic study's truth (empty for recorded studies)."""
    try:
        truth = study.truth("objects")
    except StudyError:
        return []
    if "glass" not in truth.columns:
        return []
    return sorted(truth.loc[truth["glass"].astype(str).str.lower() == "true", "object"].astype(str))


def labels_of_test_objects(study: Study) -> dict[str, str]:
    """Test object -> class label, from the study's ``test_objects`` (id: [name, class])."""
    entries = study.description.get("test_objects") or {}
    try:
        return {str(name): str(label) for name, label in entries.values()}
    except (TypeError, ValueError) as exc:
        raise HandoverError(f"{study.root}/study.yaml: test_objects must map id -> [name, class]") from exc


@dataclass
class TrainingClasses:
    """What the classifier learns: training object -> class name, the test labels, and where the
    classes came from (``"clustering"`` or ``"thesis"``)."""

    object_class: dict[str, str]
    test_labels: dict[str, str]
    source: str
    prepared_test: Path | None = None


def classes_from_clustering(study: Study, assignment: pd.DataFrame, reference: dict | None) -> TrainingClasses:
    """The clustering's classes of two or more objects, named by the labels of the test objects.

    Clusters are named through their objects' true classes (the twin) or, for a recorded study of
    the thesis's objects, through the thesis's published assignment: the labels the test objects
    carry were written in those names.
    """
    object_cluster = training_classes(assignment)
    labels = true_classes(study)
    if labels is None:
        labels = thesis_classes(reference) if reference else None
    names = name_classes(object_cluster, labels)
    return TrainingClasses({o: names[c] for o, c in object_cluster.items()}, labels_of_test_objects(study), "clustering")


def classes_from_thesis(study: Study, reference: dict | None) -> TrainingClasses:
    """The thesis's published class assignment (Table 4.2), classes of two or more objects only."""
    if reference is None:
        raise HandoverError("classes from the thesis need its published numbers (reference-results.yaml), "
                            "and none were given")
    classes = thesis_classes(reference)
    counts = pd.Series(classes).value_counts()
    kept = {o: c for o, c in classes.items() if counts[c] >= 2}
    return TrainingClasses(kept, labels_of_test_objects(study), "thesis")


