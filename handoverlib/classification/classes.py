"""The classes a classifier learns: from the clustering's object assignment, or the thesis's.

The training objects' classes come from the clustering (named by the labels the test objects
carry) or from the thesis's published assignment (Table 4.2); the test objects' labels from the
study's ``test_objects``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from handoverlib.errors import HandoverError
from handoverlib.study.layout import Study, StudyError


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
    from handoverlib.classification.experiments import name_classes, thesis_classes, training_classes

    object_cluster = training_classes(assignment)
    labels = true_classes(study)
    if labels is None:
        labels = thesis_classes(reference) if reference else None
    names = name_classes(object_cluster, labels)
    return TrainingClasses({o: names[c] for o, c in object_cluster.items()}, labels_of_test_objects(study), "clustering")


def classes_from_thesis(study: Study, reference: dict | None) -> TrainingClasses:
    """The thesis's published class assignment (Table 4.2), classes of two or more objects only."""
    from handoverlib.classification.experiments import thesis_classes

    if reference is None:
        raise HandoverError("classes from the thesis need its published numbers (reference-results.yaml), "
                            "and none were given")
    classes = thesis_classes(reference)
    counts = pd.Series(classes).value_counts()
    kept = {o: c for o, c in classes.items() if counts[c] >= 2}
    return TrainingClasses(kept, labels_of_test_objects(study), "thesis")


