"""Handover features of one observation (thesis section 3.3.2).

Thirteen raw features, in the thesis code's order (:data:`RAW_FEATURES`), of which five are
clustered (:data:`CLUSTERED_FEATURES`). All lengths are reference-pose pixels, areas px².

The thesis's text and its author's code (and data) differ in four places; ``convention`` picks one:

============  ==========================================  =========================================
feature       ``"corrected"`` (default: the text)         ``"thesis-code"``
============  ==========================================  =========================================
rotation_z    fraction of a full turn, signed,             ``atan2(R10, R00) / pi``, ``(-1, 1]``
              ``atan2(R10, R00) / 2pi`` in ``(-0.5, 0.5]``
object_area   contour area of the mask                    bounding box ``w x h`` of that contour
direction     ``atan2(dx, dy)`` in degrees, (-180, 180]   ``atan(dx / dy)`` in degrees, (-90, 90);
_angle                                                    ``+-90`` when ``dy == 0``
============  ==========================================  =========================================

object        centre of mass of the mask in the flipped    as stored in ``objects.db`` (the
centre        image                                       thesis's db has x mirrored)
============  ==========================================  =========================================

With the grasp centre on the object centre the direction is ``(0, 0)`` and its angle 0, never NaN.

The text gives the rotation "between 0.0-1.0 where 1.0 is a full circle"; taken literally that
puts the jump from 1 back to 0 at the upright pose, the commonest one (every container), and
k-means would split upright objects into two clusters. The corrected feature keeps the text's
unit (turns) but is signed, so the jump sits at upside down, as in the author's code.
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
    """Angle of the object-centre -> grasp-centre vector, degrees (see the module table)."""
    if dx == 0 and dy == 0:
        return 0.0
    if check_convention(convention) == "thesis-code":
        return math.copysign(90.0, dx) if dy == 0 else math.degrees(math.atan(dx / dy))
    return math.degrees(math.atan2(dx, dy))


def handover_features(obj: ReferenceObject, grasp: Grasp, theta: float,
                      convention: Convention = "corrected") -> HandoverFeatures:
    """Features of a grasp on ``obj`` presented with in-plane rotation ``theta`` (radians).

    The object centre is the centre of mass of the mask (``"corrected"``) or the one stored in
    ``objects.db`` (``"thesis-code"``: the thesis's db has it mirrored in x, see
    :attr:`ReferenceObject.centre`); area and diagonal come from the mask's largest contour.
    """
    check_convention(convention)
    vector = grasp.centre - (obj.db_centre if convention == "thesis-code" else obj.centre)
    distance = float(np.hypot(*vector))
    unit = vector / distance if distance > 0 else np.zeros(2)
    area = obj.shape.area("bounding-box" if convention == "thesis-code" else "contour")
    return HandoverFeatures(
        tag_id=obj.tag_id, rotation_z=rotation_feature(theta, convention),
        direction_angle=direction_angle(float(vector[0]), float(vector[1]), convention),
        distance=distance, distance_ratio=distance / obj.shape.diagonal, object_area=area,
        grasp_area=grasp.area, area_ratio=grasp.area / area, grasp_angle=grasp.angle,
        grasp_width=grasp.width, grasp_height=grasp.height,
        direction_x=float(unit[0]), direction_y=float(unit[1]))
