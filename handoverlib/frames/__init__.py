"""One Kinect frame -> one handover observation (thesis section 3.3.2).

``objects`` (the reference objects and ``objects.db``), ``tags`` (AprilTag detection in the
handover region), ``geometry`` (homography, the object's z-rotation), ``grasp`` (skin inside the
object -> the grasp rectangle), ``features`` (the 13 handover features) and ``extract`` (the
stages chained once, in :func:`analyse_frame`: :func:`extract_frame` returns its :class:`Observation`
or :class:`Rejection`, the study extraction builds the samples table on its :class:`FrameAnalysis`);
``figures`` (the stage's plots: reference objects, masks, observations with their grasp).
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {
    "extract": ("ExtractionConfig", "FrameAnalysis", "Observation", "Rejection", "RejectionReason", "analyse_frame",
                "extract_frame", "extract_frame_file"),
    "features": ("HandoverFeatures", "handover_features"),
    "grasp": ("Grasp", "SkinRange", "find_grasp"),
    "objects": ("ObjectLibrary", "ReferenceObject", "load_objects", "write_object_library"),
    "tags": ("Roi", "TagDetection", "TagDetector"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
