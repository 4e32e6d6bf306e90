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
                     scheduler: str | None = None, *, decode: str = "full", tag_search: str = "roi",
                     observation: str = "tag"):
    """The filtered, calibrated extraction of a study (:class:`~handoverlib.study.extraction.StudyExtraction`),
    cached per session in ``cache_dir`` (a profile's :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`),
    run on the Dask cluster at ``scheduler`` when given (a profile's ``scheduler``); ``decode``,
    ``tag_search`` and ``observation`` are :class:`~handoverlib.study.settings.StudyExtractionConfig`'s."""
    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig

    settings = StudyExtractionConfig(frame=ExtractionConfig(convention=convention), decode=decode,
                                     tag_search=tag_search, observation=observation)
    return extract_study(study, cache_dir, settings, progress=progress, scheduler=scheduler)


def profile_extraction(study: Study, profile, progress: bool = True):
    """:func:`study_extraction` of a study with a profile's settings (its convention, scheduler and
    observation), cached in its :meth:`~handoverlib.workflow.profiles.Profile.extraction_dir`."""
    settings = profile.settings
    return study_extraction(study, profile.extraction_dir(), settings.convention, progress, settings.scheduler,
                            observation=settings.observation)


def tag_and_tagless(profile, progress: bool = True) -> dict:
    """The profile's twin extracted with its tags and its tag-free twin extracted without them:
    ``{"tag": (twin, extraction), "tagless": (tag-free twin, extraction)}`` (the corrected
    convention; cached in ``extraction_dir("twin-tag")`` and ``extraction_dir("twin-tagless")``);
    {} when the profile has no twin."""
    from handoverlib.workflow.profiles import prepare_study, prepare_tagfree_twin

    if profile.twin_dir is None:
        return {}
    prepare_study(profile, progress)
    twins = {"tag": Study.open(profile.twin_dir), "tagless": Study.open(prepare_tagfree_twin(profile, progress))}
    return {way: (twin, study_extraction(twin, profile.extraction_dir(f"twin-{way}"), "corrected", progress,
                                         profile.settings.scheduler, observation=way))
            for way, twin in twins.items()}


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
        samples = profile_extraction(study, profile, progress).samples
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
    samples = profile_extraction(study, profile, progress).samples
    masks = silhouettes(study.objects.values())
    object_class = {o: c for c, objects in class_objects.items() for o in objects}
    return learn_settings(samples, masks, object_class, **{**profile.settings.new_objects.learn_params(), **learn})


#: The file of a profile's final model; the handover settings learned with it lie beside it (``SETTINGS_FILE``).
MODEL_FILE = "model.pt"


@dataclass
class FinalModel:
    """A profile's final classifier and the handover settings of its classes, as files and loaded.

    ``history`` and ``prepared`` are those of the training when this run trained it (None when it
    was read from its files); ``settings`` is None for a study with no recordings."""

    model_path: Path
    saved: object                  # classification.model_files.SavedModel
    settings_path: Path | None
    settings: object | None        # transfer.learn.SettingsModel
    history: object | None = None  # classification.training.History
    prepared: PreparedClassification | None = None


def final_model_dir(profile) -> Path:
    """Where a profile's final model lives by default: its classification section's folder in the
    workspace's reports (a notebook passes its own report folder's)."""
    return profile.report_dir / "classification"


#: The record beside a final model of what it was made from (:func:`model_provenance`).
PROVENANCE_FILE = "model.json"


def model_provenance(study: Study, profile) -> dict[str, str]:
    """Fingerprints of what a final model and its settings are made from: ``model`` the profile's
    values (overrides included) other than ``new_objects``, and the study's description and
    reference objects; ``settings`` those and ``new_objects``. A model whose record differs is
    trained again (or its settings learned again) rather than used."""
    import hashlib
    import json

    from handoverlib.config import to_mapping

    def digest(value) -> str:
        return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:16]

    values = to_mapping(profile.settings)
    values.pop("description", None)
    new_objects = values.pop("new_objects", None)
    files = [study.root / "study.yaml", *sorted((study.root / "objects").glob("*"))]
    contents = [(f.name, hashlib.sha256(f.read_bytes()).hexdigest()) for f in files if f.is_file()]
    model = digest({"values": values, "study": str(study.root.resolve()), "files": contents})
    return {"model": model, "settings": digest({"model": model, "new_objects": new_objects})}


def _write_provenance(folder: Path, provenance: dict[str, str]) -> None:
    import json

    from handoverlib.files import write_text_atomically

    write_text_atomically(folder / PROVENANCE_FILE, json.dumps(provenance, indent=1) + "\n")


def _read_provenance(folder: Path) -> dict:
    import json

    try:
        return json.loads((folder / PROVENANCE_FILE).read_text())
    except (OSError, ValueError):
        return {}


def train_final_model(study: Study, profile, model_path: Path | None = None, *,
                      prepared: PreparedClassification | None = None, progress: bool = True) -> FinalModel:
    """Train a profile's final model on every training image, save it at ``model_path`` (default
    :data:`MODEL_FILE` in :func:`final_model_dir`), learn its classes' handover settings and save
    them beside it (:data:`~handoverlib.transfer.learn.SETTINGS_FILE`), with the record of what
    both were made from (:data:`PROVENANCE_FILE`): the one path of notebook 03, notebook 07 and
    ``handover train``.

    ``prepared``: the classification already prepared (:func:`prepare_classification`; its network
    inputs, when computed, are reused); otherwise it is prepared here, without the test images.

    The model's folder is checked writable before the training. The new model and its settings
    are written beside the old ones under temporary names and renamed over them only when both
    are written, the settings recording the model's fingerprint
    (:meth:`~handoverlib.transfer.learn.SettingsModel.check_model`): an interrupted or failed run
    (a full disk, Ctrl-C) leaves the previous pair as it was, and never a model with another
    training's settings that `handover settings` would use unwarned.
    """
    import os

    from handoverlib.classification.final import save_trained, train_final
    from handoverlib.classification.model_files import load_model
    from handoverlib.files import check_writable
    from handoverlib.transfer.learn import SETTINGS_FILE

    model_path = Path(model_path) if model_path is not None else final_model_dir(profile) / MODEL_FILE
    check_writable(model_path.parent)
    if prepared is None:
        prepared = prepare_classification(study, profile, require_test=False, inputs=False, progress=progress)
    model, history = train_final(prepared.data, prepared.config, inputs=prepared.inputs, progress=progress)
    settings_path = model_path.with_name(SETTINGS_FILE)
    staged_model, staged_settings = (p.with_name(f".{p.name}.{os.getpid()}.new") for p in (model_path, settings_path))
    try:
        save_trained(staged_model, model, prepared.data, prepared.config)
        saved = load_model(staged_model)
        settings = _learned_settings(study, profile, staged_model, saved.class_objects, progress)
        if settings is not None:
            settings.save(staged_settings)
        os.replace(staged_model, model_path)
        if settings is not None:
            os.replace(staged_settings, settings_path)
        else:
            settings_path.unlink(missing_ok=True)   # none of an earlier training stays beside the new model
    finally:
        staged_model.unlink(missing_ok=True)
        staged_settings.unlink(missing_ok=True)
    _write_provenance(model_path.parent, model_provenance(study, profile))
    return FinalModel(model_path, saved, settings_path if settings is not None else None, settings, history, prepared)


def _learned_settings(study: Study, profile, model_path: Path, class_objects, progress: bool):
    """The profile's handover settings for the model at ``model_path``, its fingerprint recorded (None: no recordings)."""
    from dataclasses import replace

    from handoverlib.files import file_fingerprint

    settings = learn_profile_settings(study, profile, class_objects, progress)
    return None if settings is None else replace(settings, model=file_fingerprint(model_path))


def _learn_and_save_settings(study: Study, profile, model_path: Path, class_objects, progress: bool):
    from handoverlib.transfer.learn import SETTINGS_FILE

    settings_path = model_path.with_name(SETTINGS_FILE)
    settings = _learned_settings(study, profile, model_path, class_objects, progress)
    if settings is None:
        settings_path.unlink(missing_ok=True)       # none of an earlier training stays beside the new model
        return None, None
    settings.save(settings_path)
    return settings, settings_path


def _settings_of(settings_path: Path, model_path: Path) -> bool:
    """Whether the settings file (when there is one) was learned with this model file (or records no model)."""
    from handoverlib.files import file_fingerprint
    from handoverlib.transfer.learn import SettingsFileError, load_settings

    if not settings_path.is_file():
        return True
    try:
        recorded = getattr(load_settings(settings_path), "model", None)
    except SettingsFileError:
        return False
    return recorded is None or recorded == file_fingerprint(model_path)


def final_model(study: Study, profile, folder: Path | None = None, *, progress: bool = True) -> FinalModel:
    """A profile's final model and settings, read from ``folder`` (default :func:`final_model_dir`)
    when notebook 03 (or ``handover train``) wrote them there from the same profile values and
    study (:func:`model_provenance`), so that ``make figures`` trains it once; trained and written
    there (:func:`train_final_model`) when they are missing or were made from anything else, and
    the settings alone learned again when only ``new_objects`` changed."""
    from handoverlib.classification.model_files import load_model
    from handoverlib.transfer.learn import SETTINGS_FILE, load_settings

    folder = Path(folder) if folder is not None else final_model_dir(profile)
    model_path, settings_path = folder / MODEL_FILE, folder / SETTINGS_FILE
    wanted, recorded = model_provenance(study, profile), _read_provenance(folder)
    if not model_path.is_file() or recorded.get("model") != wanted["model"]:
        log.info("training the final model of %s (%s)", profile.name,
                 "none in " + str(folder) if not model_path.is_file() else "the one there was made from other values")
        return train_final_model(study, profile, model_path, progress=progress)
    saved = load_model(model_path)
    if recorded.get("settings") != wanted["settings"] or (study.sessions and not settings_path.is_file()) \
            or not _settings_of(settings_path, model_path):
        log.info("learning the handover settings of %s again (new_objects changed)", profile.name)
        settings, path = _learn_and_save_settings(study, profile, model_path, saved.class_objects, progress)
        _write_provenance(folder, wanted)
        return FinalModel(model_path, saved, path, settings)
    log.info("the final model of %s read from %s", profile.name, folder)
    settings = load_settings(settings_path) if settings_path.is_file() else None
    return FinalModel(model_path, saved, settings_path if settings is not None else None, settings)
