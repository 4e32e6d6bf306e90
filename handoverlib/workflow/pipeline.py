"""The stages chained for a profile: extraction (cached in the profile's folder) -> clustering ->
the classes to learn. Glue only: each step is a library function taking paths and settings."""
from __future__ import annotations

import logging
from pathlib import Path

from handoverlib.classification.classes import TrainingClasses, classes_from_clustering, classes_from_thesis
from handoverlib.clustering.settings import cluster_samples
from handoverlib.study.layout import Study

log = logging.getLogger(__name__)


def study_extraction(study: Study, cache_dir: Path, convention: str = "corrected", progress: bool = True):
    """The filtered, calibrated extraction of a study (:class:`~handoverlib.study.extraction.StudyExtraction`),
    cached per session in ``cache_dir`` (a profile's :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`)."""
    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings, extract_study

    settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
    return extract_study(study, cache_dir, settings, progress=progress)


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
