"""Handover features of one observation (thesis section 3.3.2).

Thirteen raw features, in the thesis code's order (:data:`RAW_FEATURES`), of which five are
clustered (:data:`CLUSTERED_FEATURES`). All lengths are reference-pose pixels, areas px².

The thesis's text and its author's code (``handoverdata/object.py``, ``clustering/samples.py``)
differ; ``convention`` picks one (the whole list, with the measured effects: ``docs/conventions.md``):

================  =========================================  =========================================
feature           ``"corrected"`` (default: the text)        ``"thesis-code"`` (the author's code)
================  =========================================  =========================================
rotation_z        fraction of a full turn, signed,            ``atan2(R10, R00) / pi``, ``(-1, 1]``
                  ``atan2(R10, R00) / 2pi`` in ``(-0.5, 0.5]``
object area,      contour area of the mask thresholded at     bounding box ``w x h`` and its diagonal,
diagonal          155; diagonal of its bounding box           of the **unthresholded** mask (grey > 0)
direction_angle   ``atan2(dx, dy)`` in degrees, (-180, 180]   ``atan(dx / dy) / 2pi`` in **turns**,
                                                              (-0.25, 0.25); ``+-0.25`` when ``dy == 0``
object centre     centre of mass of the thresholded mask      the first observation of each object:
                                                              ``objects.db``'s value; every later one:
                                                              the unthresholded mask's centroid,
                                                              truncated (:func:`object_centre`)
================  =========================================  =========================================

With the grasp centre on the object centre the direction is ``(0, 0)`` and its angle 0, never NaN.

The text gives the rotation "between 0.0-1.0 where 1.0 is a full circle"; taken literally that
puts the jump from 1 back to 0 at the upright pose, the commonest one (every container), and
k-means would split upright objects into two clusters. The corrected feature keeps the text's
unit (turns) but is signed, so the jump sits at upside down, as in the author's code.

The author's centre rule is state: ``load_objects_database`` fills each object's centre from
``objects.db``, and the first read of its diagonal overwrites it with the centroid of the
unthresholded mask; the objects live for the whole run, so only the first sample of each object
(in the order the data file lists them) sees the db value. :func:`object_centre` names the two
cases; the study extraction applies the first one to the first observation of each object in
(session, frame) order, which is the order of the author's data file.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from handoverlib.frames.geometry import Convention, check_convention
from handoverlib.frames.grasp import Grasp
from handoverlib.frames.objects import ReferenceObject

RAW_FEATURES: tuple[str, ...] = (
    "tag_id", "rotation_z", "direction_angle", "distance", "distance_ratio", "object_area",
    "grasp_area", "area_ratio", "grasp_angle", "grasp_width", "grasp_height", "direction_x",
    "direction_y")
CLUSTERED_FEATURES: tuple[str, ...] = (
    "rotation_z", "distance_ratio", "area_ratio", "direction_x", "direction_y")


@dataclass(frozen=True)
class HandoverFeatures:
    """The 13 raw features of one observation, in the thesis code's order."""

    tag_id: int
    rotation_z: float
    direction_angle: float
    distance: float
    distance_ratio: float
    object_area: float
    grasp_area: float
    area_ratio: float
    grasp_angle: float
    grasp_width: float
    grasp_height: float
    direction_x: float
    direction_y: float

    def raw(self) -> np.ndarray:
        """The 13 raw features as a float vector (:data:`RAW_FEATURES` order)."""
        return np.array([getattr(self, n) for n in RAW_FEATURES], np.float64)

    def clustered(self) -> np.ndarray:
        """The 5 clustered features (:data:`CLUSTERED_FEATURES` order)."""
        return np.array([getattr(self, n) for n in CLUSTERED_FEATURES], np.float64)

    def to_dict(self) -> dict:
        return asdict(self)


def rotation_feature(theta: float, convention: Convention = "corrected") -> float:
    """The rotation feature from an angle ``theta`` in radians (see the module table)."""
    if check_convention(convention) == "thesis-code":
        return theta / math.pi
    turns = theta / (2 * math.pi)
    return turns - math.ceil(turns - 0.5)      # wrapped into (-0.5, 0.5]


def direction_angle(dx: float, dy: float, convention: Convention = "corrected") -> float:
    """Angle of the object-centre -> grasp-centre vector: degrees (``"corrected"``) or turns
    (``"thesis-code"``), see the module table."""
    if dx == 0 and dy == 0:
        return 0.0
    if check_convention(convention) == "thesis-code":
        return (math.copysign(0.25, dx) if dy == 0 else math.atan(dx / dy) / (2 * math.pi))
    return math.degrees(math.atan2(dx, dy))


def object_centre(obj: ReferenceObject, convention: Convention = "corrected", *,
                  first_of_object: bool = False) -> np.ndarray:
    """The object centre the features measure from, px (x, y) in the flipped reference image.

    ``"corrected"``: the centre of mass of the thresholded mask. ``"thesis-code"``: the
    ``objects.db`` value for the first observation of an object in a run (``first_of_object``),
    the truncated centroid of the unthresholded mask for every later one (see the module notes).
    """
    if check_convention(convention) == "corrected":
        return obj.centre
    return obj.db_centre if first_of_object else obj.author_shape.centre


def handover_features(obj: ReferenceObject, grasp: Grasp, theta: float,
                      convention: Convention = "corrected", *, first_of_object: bool = False) -> HandoverFeatures:
    """Features of a grasp on ``obj`` presented with in-plane rotation ``theta`` (radians).

    ``first_of_object`` is the author's first-sample case of the ``"thesis-code"`` centre
    (:func:`object_centre`); it changes nothing in ``"corrected"``.
    """
    vector = grasp.centre - object_centre(obj, convention, first_of_object=first_of_object)
    distance = float(np.hypot(*vector))
    unit = vector / distance if distance > 0 else np.zeros(2)
    if convention == "thesis-code":
        shape, area = obj.author_shape, obj.author_shape.bbox_area
    else:
        shape, area = obj.shape, obj.shape.contour_area
    return HandoverFeatures(
        tag_id=obj.tag_id, rotation_z=rotation_feature(theta, convention),
        direction_angle=direction_angle(float(vector[0]), float(vector[1]), convention),
        distance=distance, distance_ratio=distance / shape.diagonal, object_area=area,
        grasp_area=grasp.area, area_ratio=grasp.area / area, grasp_angle=grasp.angle,
        grasp_width=grasp.width, grasp_height=grasp.height,
        direction_x=float(unit[0]), direction_y=float(unit[1]))
