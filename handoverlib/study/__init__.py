"""A study on disk (one layout for every source) and its extraction.

``layout`` (:class:`Study`: ``study.yaml``, objects, recordings, captures, truth), ``sources``
(frames of a session from JPEG folders or videos), ``skin`` (per-giver skin calibration),
``extraction`` (every frame of every session -> samples and rejections, cached per session) and
``assets`` (the thesis's published assets, downloaded and read as a study).
"""
from handoverlib.study.extraction import StudyExtraction, StudyExtractionSettings, extract_study
from handoverlib.study.layout import Session, Study, StudyError

__all__ = ["Session", "Study", "StudyError", "StudyExtraction", "StudyExtractionSettings", "extract_study"]
