"""One Kinect frame -> one handover observation (thesis section 3.3.2).

``objects`` (the reference objects and ``objects.db``), ``tags`` (AprilTag detection in the
handover region), ``geometry`` (homography, the object's z-rotation), ``grasp`` (skin inside the
object -> the grasp rectangle), ``features`` (the 13 handover features) and ``extract`` (the
stages chained once, in :func:`analyse_frame`: :func:`extract_frame` returns its :class:`Observation`
or :class:`Rejection`, the study extraction builds the samples table on its :class:`FrameAnalysis`).
"""
from handoverlib.frames.extract import (ExtractionSettings, FrameAnalysis, Observation, Rejection, RejectionReason,
                                        analyse_frame, extract_frame, extract_frame_file)
from handoverlib.frames.features import HandoverFeatures, handover_features
from handoverlib.frames.grasp import Grasp, SkinRange, find_grasp
from handoverlib.frames.objects import ObjectLibrary, ReferenceObject, load_objects, write_object_library
from handoverlib.frames.tags import Roi, TagDetection, TagDetector

__all__ = ["ExtractionSettings", "FrameAnalysis", "Grasp", "HandoverFeatures", "ObjectLibrary", "Observation",
           "ReferenceObject", "Rejection", "RejectionReason", "Roi", "SkinRange", "TagDetection", "TagDetector",
           "analyse_frame", "extract_frame", "extract_frame_file", "find_grasp", "handover_features", "load_objects",
           "write_object_library"]
