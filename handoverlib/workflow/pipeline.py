"""The stages chained for a profile: extraction (cached in the profile's folder) -> clustering ->
the classes to learn. Glue only: each step is a library function taking paths and settings."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from handoverlib.classification.classes import TrainingClasses, classes_from_clustering, classes_from_thesis
from handoverlib.clustering.settings import cluster_samples
from handoverlib.study.layout import Study

if TYPE_CHECKING:
    from handoverlib.classification.experiments import ClassificationConfig, ClassificationData, ExperimentInputs

log = logging.getLogger(__name__)


def study_extraction(study: Study, cache_dir: Path, convention: str = "corrected", progress: bool = True,
                     scheduler: str | None = None):
    """The filtered, calibrated extraction of a study (:class:`~handoverlib.study.extraction.StudyExtraction`),
    cached per session in ``cache_dir`` (a profile's :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`),
    run on the Dask cluster at ``scheduler`` when given (a profile's ``scheduler``)."""
    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings, extract_study

    settings = StudyExtractionSettings(frame=ExtractionSettings(convention=convention))
    return extract_study(study, cache_dir, settings, progress=progress, scheduler=scheduler)


def extractions_by_convention(study: Study, profile, progress: bool = True) -> dict:
    """The study extracted under every convention (corrected first): the profile's own convention
    in its :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`, each other one in
    ``extraction_dir("auto-<convention>")`` (shared by the notebooks and the command line)."""
    from handoverlib.frames.geometry import CONVENTIONS

    own = profile.settings.convention
    return {c: study_extraction(study, profile.extraction_dir() if c == own else profile.extraction_dir(f"auto-{c}"),
                                c, progress, profile.settings.scheduler) for c in CONVENTIONS}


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
        samples = study_extraction(study, profile.extraction_dir(), settings.convention, progress,
                                   settings.scheduler).samples
        classes = classes_from_clustering(study, cluster_samples(samples, settings.clustering).assignment, reference)
    return replace(classes, prepared_test=profile.prepared_test)


@dataclass
class PreparedClassification:
    """A profile's classification stage ready to train: its settings, classes, images and the
    network inputs computed once (conv features when the conv layers are frozen)."""

    config: "ClassificationConfig"
    classes: TrainingClasses
    data: "ClassificationData"
    inputs: "ExperimentInputs | None"
    seconds: float

    def summary(self) -> str:
        """Where the classes come from, their objects, the images."""
        data = self.data
        computed = f"; conv features computed once: {self.inputs.train.is_features}" if self.inputs else ""
        return (f"classes from {self.classes.source}: "
                + "; ".join(f"{c}: {', '.join(o)}" for c, o in data.class_objects.items())
                + f"\n{len(data.train.table)} balanced training images, {len(data.test.table)} test images{computed}")


def prepare_classification(study: Study, profile, *, require_test: bool = True, inputs: bool = True,
                           progress: bool = True) -> PreparedClassification:
    """The classes a profile learns (:func:`classes_for_profile`), every image of its training and
    test objects (:func:`~handoverlib.classification.experiments.prepare_data`) and, with
    ``inputs``, the experiments' network inputs; what the classification notebooks and
    ``handover train`` start from."""
    from handoverlib.classification.experiments import experiment_inputs, prepare_data
    from handoverlib.frames.tags import TagDetector

    started = time.perf_counter()
    config = profile.classification_config()
    classes = classes_for_profile(study, profile, progress)
    with TagDetector() as detector:
        data = prepare_data(study, classes.object_class, classes.test_labels, config, detector=detector,
                            prepared_test=classes.prepared_test, require_test=require_test)
    network_inputs = experiment_inputs(data, config) if inputs else None
    return PreparedClassification(config, classes, data, network_inputs, time.perf_counter() - started)


def learn_profile_settings(study: Study, profile, class_objects, progress: bool = True, **learn):
    """The handover settings of a profile's classes (:func:`~handoverlib.transfer.learn.learn_settings`)
    from its study's samples (the extraction, cached) and reference objects; ``class_objects``:
    class -> its training objects (a trained model's). ``None`` for a study with no recordings
    (only the thesis's published assets): there is nothing to learn settings from. ``learn``: keywords
    of :func:`~handoverlib.transfer.learn.learn_settings` over the profile's ``new_objects``."""
    from handoverlib.transfer.learn import learn_settings, silhouettes

    if not study.sessions:
        log.warning("%s has no recordings: no handover settings learned", study.root)
        return None
    samples = study_extraction(study, profile.extraction_dir(), profile.settings.convention, progress,
                               profile.settings.scheduler).samples
    masks = silhouettes(study.objects.values())
    object_class = {o: c for c, objects in class_objects.items() for o in objects}
    return learn_settings(samples, masks, object_class, **{**profile.settings.new_objects.learn_params(), **learn})
