"""A study on disk (one layout for every source), its checks and its extraction.

``layout`` (:class:`Study`: ``study.yaml``, objects, recordings, captures, truth), ``sources``
(frames of a session from JPEG folders, videos or ROS bags: ``rosbag``), ``check`` (every
problem of a study at once, :func:`check_study`), ``skeleton`` (a new study's folder,
:func:`init_study`), ``skin`` (per-giver skin calibration),
``settings`` (:class:`StudyExtractionConfig`), ``observation`` (one frame's row of the frames
table, and a study's frame observed again), ``cache`` (each session's cached tables and the first
pass's object images, keyed by settings and file contents), ``extraction`` (every frame of every
session -> samples and rejections, cached per session) and ``assets`` (the thesis's published
assets, downloaded and read as a study).
"""
from handoverlib.study.check import StudyProblem, check_study
from handoverlib.study.extraction import StudyExtraction, extract_study
from handoverlib.study.layout import Session, Study, StudyError, depth_of
from handoverlib.study.rosbag import BagError, read_bag_frames
from handoverlib.study.settings import StudyExtractionConfig
from handoverlib.study.skeleton import init_study

__all__ = ["BagError", "Session", "Study", "StudyError", "StudyExtraction", "StudyExtractionConfig", "StudyProblem",
           "check_study", "depth_of", "extract_study", "init_study", "read_bag_frames"]
