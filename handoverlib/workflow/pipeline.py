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
from handoverlib.errors import HandoverError
from handoverlib.workflow.profiles import REPO_ROOT, clustering_settings
from handoverlib.study.layout import Study, StudyError

log = logging.getLogger(__name__)


def extraction_dir(profile: str) -> Path:
    """Where a profile's extraction is cached (``data/extracted/<profile>/auto``)."""
    return REPO_ROOT / "data" / "extracted" / profile / "auto"


def study_extraction(study: Study, profile: str, convention: str = "corrected", progress: bool = True):
    """The filtered, calibrated extraction of a study (:class:`~handoverlib.study.extraction.StudyExtraction`,
    cached per session under :func:`extraction_dir`)."""
    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings, extract_study

    settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
    return extract_study(study, extraction_dir(profile), settings, progress=progress)


def study_samples(study: Study, profile: str, convention: str = "corrected", progress: bool = True) -> pd.DataFrame:
    """The samples table of a study (the filtered, calibrated extraction; cached per session)."""
    return study_extraction(study, profile, convention, progress).samples


@dataclass
class Clustering:
    """A fitted clustering and the object assignment it gives."""

    model: HandoverClustering
    heat: pd.DataFrame
    assignment: pd.DataFrame
    rule: str


def cluster_samples(samples: pd.DataFrame, params: dict) -> Clustering:
    """The profile's clustering (its ``clustering`` section) of a samples table."""
    settings = clustering_settings(params)
    rule = settings.pop("rule")
    model = HandoverClustering(**settings).fit(samples)
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    return Clustering(model, heat, assign_objects(heat, rule), rule)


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


def classes_from_clustering(study: Study, assignment: pd.DataFrame) -> TrainingClasses:
    """The clustering's classes of two or more objects, named by the labels of the test objects.

    Clusters are named through their objects' true classes (the twin) or, for a recorded study of
    the thesis's objects, through the thesis's published assignment: the labels the test objects
    carry were written in those names.
    """
    from handoverlib.classification.experiments import name_classes, thesis_classes, training_classes
    from handoverlib.thesis import reference_results

    object_cluster = training_classes(assignment)
    reference = true_classes(study)
    if reference is None:
        published = reference_results()
        reference = thesis_classes(published) if published else None
    names = name_classes(object_cluster, reference)
    return TrainingClasses({o: names[c] for o, c in object_cluster.items()}, labels_of_test_objects(study), "clustering")


def classes_from_thesis(study: Study) -> TrainingClasses:
    """The thesis's published class assignment (Table 4.2), classes of two or more objects only."""
    from handoverlib.classification.experiments import thesis_classes
    from handoverlib.thesis import reference_results

    published = reference_results()
    if published is None:
        raise HandoverError("the thesis's reference-results.yaml is not available (../shared/thesis-data)")
    classes = thesis_classes(published)
    counts = pd.Series(classes).value_counts()
    kept = {o: c for o, c in classes.items() if counts[c] >= 2}
    return TrainingClasses(kept, labels_of_test_objects(study), "thesis")


def classes_for_profile(study: Study, params: dict, profile: str, progress: bool = True) -> TrainingClasses:
    """The classes a profile trains on: from its clustering (extraction cached) or the thesis's."""
    from dataclasses import replace

    from handoverlib.workflow.profiles import resolve_path

    section = params.get("classification") or {}
    if section.get("classes", "clustering") == "thesis":
        classes = classes_from_thesis(study)
    else:
        samples = study_samples(study, profile, params.get("convention", "corrected"), progress)
        classes = classes_from_clustering(study, cluster_samples(samples, params).assignment)
    prepared = section.get("prepared_test")
    return replace(classes, prepared_test=resolve_path(prepared) if prepared else None)
