"""A study on disk (one layout for every source) and its extraction.

``layout`` (:class:`Study`: ``study.yaml``, objects, recordings, captures, truth), ``sources``
(frames of a session from JPEG folders or videos), ``skin`` (per-giver skin calibration),
``settings`` (:class:`StudyExtractionConfig`), ``observation`` (one frame's row of the frames
table, and a study's frame observed again), ``cache`` (each session's cached tables and the first
pass's object images, keyed by settings and file contents), ``extraction`` (every frame of every
session -> samples and rejections, cached per session) and ``assets`` (the thesis's published
assets, downloaded and read as a study).
"""
from handoverlib.study.extraction import StudyExtraction, extract_study
from handoverlib.study.layout import Session, Study, StudyError
from handoverlib.study.settings import StudyExtractionConfig

__all__ = ["Session", "Study", "StudyError", "StudyExtraction", "StudyExtractionConfig", "extract_study"]
