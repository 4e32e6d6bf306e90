"""RGB-D photographs of one object on a table: read, segmented, located and prepared, without PyTorch.

The image layer below the learners: segmenting a new object (``handover settings``) or making a
reference object loads none of the classification stack. Submodules, in the order the data flows:

================  ===================================================================================
``capture``       captures read from disk (:class:`RGBDCapture`, :func:`read_capture`), unmirrored
``segmentation``  the table plane and the region standing out of it (:func:`segment_by_depth`)
``locate``        the object by its tag, else by depth (:func:`locate_in_capture`)
``prepare``       the R,G,Depth input (:func:`rgd_image`), crops, prepared images, the JPEG round trip
                  and a raw capture made as a model's inputs (:func:`capture_input`)
``mask``          the object of a prepared image (:func:`object_mask`) and its fragment cloud
``shape``         its shape descriptors (:func:`shape_descriptors`, :data:`DESCRIPTORS`)
``reference``     a reference object made from a shot of it with its tag (:func:`make_reference`,
                  ``handover objects add``)
================  ===================================================================================

The package exports the names below, each imported on first use.
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {
    "capture": ("DEPTH_SHAPE", "RGBDCapture", "read_capture", "read_depth"),
    "segmentation": ("SegmentationConfig", "other_objects", "segment_by_depth", "table_plane"),
    "locate": ("ObjectLocation", "locate_by_depth", "locate_by_tag", "locate_in_capture"),
    "prepare": ("PREPARED_SIZE", "capture_input", "jpeg_round_trip", "read_prepared", "read_prepared_folder",
                "rgd_full", "rgd_image"),
    "mask": ("MaskConfig", "fragment_cloud", "object_mask"),
    "shape": ("DESCRIPTORS", "DESCRIPTOR_VERSION", "descriptor_table", "shape_descriptors"),
    "reference": ("MadeReference", "ReferenceConfig", "ReferenceRejected", "Shot", "add_to_objects", "check_can_add",
                  "compare_to_reference", "draw_reference", "make_reference", "read_shot", "reference_from_files",
                  "registered_to_colour"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
