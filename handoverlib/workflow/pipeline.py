"""The stages chained for a profile: extraction (cached) -> clustering -> the classes to learn.

The notebooks and the command line call these so that each runs the same steps with the same
settings; every stage is also usable on its own (see the modules it calls).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from handoverlib.clustering.estimator import HandoverClustering, assign_objects, assignment_table
from handoverlib.clustering.settings import ClusteringSettings
from handoverlib.errors import HandoverError
from handoverlib.study.layout import Study, StudyError

log = logging.getLogger(__name__)


def study_extraction(study: Study, cache_dir: Path, convention: str = "corrected", progress: bool = True):
    """The filtered, calibrated extraction of a study (:class:`~handoverlib.study.extraction.StudyExtraction`),
    cached per session in ``cache_dir`` (a profile's :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`)."""
    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings, extract_study

    settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
    return extract_study(study, cache_dir, settings, progress=progress)


@dataclass
class Clustering:
    """A fitted clustering and the object assignment it gives."""

    model: HandoverClustering
    heat: pd.DataFrame
    assignment: pd.DataFrame
    rule: str


def cluster_samples(samples: pd.DataFrame, settings: ClusteringSettings) -> Clustering:
    """The clustering of a samples table with a profile's ``clustering`` settings."""
    model = HandoverClustering(**settings.estimator_params()).fit(samples)
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    return Clustering(model, heat, assign_objects(heat, settings.rule), settings.rule)


def true_classes(study: Study) -> dict[str, str] | None:
    """Training object -> true class of a synthetic study (None for recorded ones)."""
    try:
        truth = study.truth("objects")
    except StudyError:
        return None
    truth = truth[truth["training"].astype(bool)]
    return dict(zip(truth["object"], truth["class"].astype(str)))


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
        raise HandoverError("the thesis's reference-results.yaml is not available (../shared/thesis-data)")
    classes = thesis_classes(reference)
    counts = pd.Series(classes).value_counts()
    kept = {o: c for o, c in classes.items() if counts[c] >= 2}
    return TrainingClasses(kept, labels_of_test_objects(study), "thesis")


def classes_for_profile(study: Study, profile, progress: bool = True) -> TrainingClasses:
    """The classes a :class:`~handoverlib.workflow.profiles.Profile` trains on: from its clustering
    (extraction cached) or the thesis's."""
    from dataclasses import replace

    from handoverlib.thesis import reference_results

    reference = reference_results(profile.workspace.thesis_data)
    settings = profile.settings
    if settings.classification.classes == "thesis":
        classes = classes_from_thesis(study, reference)
    else:
        samples = study_extraction(study, profile.extraction_dir(), settings.convention, progress).samples
        classes = classes_from_clustering(study, cluster_samples(samples, settings.clustering).assignment, reference)
    return replace(classes, prepared_test=profile.prepared_test)
