"""A learned setting placed on an object in a picture: the rotation to apply, the grasp
rectangle and the part left free for the receiver, in the picture's pixels.

Rotations are degrees clockwise on screen, in (-180, 180]; ``rotation_deg`` turns the object
from how it lies in the picture to how it is presented. Rectangles are 4 corners (x, y px).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handoverlib.transfer.frame import ObjectFrame, direction, wrap_degrees
from handoverlib.transfer.learn import ReferenceGeometry, Setting, ThesisMeans, Unit, size_of

#: The grasp leaves this share of the object's length free between it and the receiver's part.
RECEIVER_GAP = 0.05


@dataclass(frozen=True)
class PlacedSetting:
    """A setting in a picture's pixels.

    Attributes
    ----------
    rotation_deg : float
        Turn the object by this (clockwise on screen) to present it.
    presented_deg : float
        Where the object's frame ``up`` then points, degrees clockwise from up.
    grasp_box : ndarray, shape (4, 2)
        The giver's grasp rectangle, px.
    grasp_frame : dict
        The same rectangle in the object's frame: ``along``, ``across`` (centre offset),
        ``along_extent``, ``across_extent``, in units of the object's size (``unit``).
    receiver_box : ndarray, shape (4, 2), or None
        The object's part beyond the grasp along the axis, left free for the receiver.
    """

    rotation_deg: float
    presented_deg: float
    grasp_box: np.ndarray
    grasp_frame: dict
    receiver_box: np.ndarray | None

    @property
    def grasp_centre(self) -> np.ndarray:
        return self.grasp_box.mean(axis=0)


def _rectangle(frame: ObjectFrame, along: float, across: float, along_extent: float, across_extent: float) -> np.ndarray:
    a, c = along_extent / 2, across_extent / 2
    return frame.to_image([[along + a, across - c], [along + a, across + c], [along - a, across + c], [along - a, across - c]])


def _receiver_box(frame: ObjectFrame, along: float, along_extent: float) -> np.ndarray | None:
    gap = RECEIVER_GAP * frame.length
    lo, hi = frame.along_range
    start, end = (lo, along - along_extent / 2 - gap) if along >= 0 else (along + along_extent / 2 + gap, hi)
    if end - start <= 1:
        return None
    c0, c1 = frame.across_range
    return _rectangle(frame, (start + end) / 2, (c0 + c1) / 2, end - start, c1 - c0)


def on_object(frame: ObjectFrame, along: float, across: float, along_extent: float,
              across_extent: float) -> tuple[float, float, float, float]:
    """The part of a rectangle that lies on the object: a hand's footprint on it, which is what
    the observed grasps (skin on the object) and the twin's truth measure.

    Parameters
    ----------
    frame : ObjectFrame
        The object's frame, with its silhouette's pixels (``frame.points``).
    along, across : float
        The rectangle's centre in the frame, px (towards ``up``, towards ``right``).
    along_extent, across_extent : float
        Its sides along and across the axis, px.

    Returns
    -------
    along, across, along_extent, across_extent : float
        The box, in the frame, of the silhouette's pixels inside the rectangle (px); the
        rectangle as it was when it holds fewer than 3 of them or the frame has no pixels.
    """
    if frame.points is None:
        return along, across, along_extent, across_extent
    coords = frame.to_frame(frame.points)
    inside = ((np.abs(coords[:, 0] - along) <= along_extent / 2)
              & (np.abs(coords[:, 1] - across) <= across_extent / 2))
    if inside.sum() < 3:
        return along, across, along_extent, across_extent
    lo, hi = coords[inside].min(axis=0) - 0.5, coords[inside].max(axis=0) + 0.5
    (along, across), (along_extent, across_extent) = (lo + hi) / 2, hi - lo
    return float(along), float(across), float(along_extent), float(across_extent)


def place_setting(setting: Setting, frame: ObjectFrame, unit: Unit = "diagonal") -> PlacedSetting:
    """``setting`` (in object-frame units) placed on the object whose frame is ``frame``: the
    grasp spans ``across_fill`` of the object's width where it lies, is as long as its
    ``area_share`` of the object's area makes it, and is what of that lies on the object
    (:func:`on_object`: a hand placed past an object's end holds only what is there). The
    thesis's baseline (:func:`place_thesis_mean`) is drawn as the thesis drew it, not clipped."""
    size = size_of(frame, unit)
    along, across = setting.along * size, setting.across * size
    width = frame.width_at(along) or frame.width
    across_extent = float(np.clip(setting.across_fill, 0.05, 2.0)) * width
    along_extent = float(np.clip(setting.area_share * frame.area / max(across_extent, 1.0), 1.0, frame.length))
    along, across, along_extent, across_extent = on_object(frame, along, across, along_extent, across_extent)
    box = _rectangle(frame, along, across, along_extent, across_extent)
    return PlacedSetting(wrap_degrees(setting.rotation_deg - frame.angle_deg), wrap_degrees(setting.rotation_deg), box,
                         {"along": along / size, "across": across / size, "along_extent": along_extent / size,
                          "across_extent": across_extent / size},
                         _receiver_box(frame, along, along_extent))


def place_thesis_mean(means: ThesisMeans, reference: ReferenceGeometry, frame: ObjectFrame,
                      unit: Unit = "diagonal") -> PlacedSetting:
    """The thesis's baseline: the class's mean features drawn on its most similar training
    object (``reference``), that object laid onto the new one (its frame onto ``frame``,
    scaled by the ratio of their lengths). The grasp sits where the class mean puts it on the
    training object: ``direction x distance_ratio x`` that object's diagonal from its centre,
    with the mean grasp rectangle; the rotation is the mean presented rotation of the
    reference pose."""
    centre = np.asarray(reference.centre)
    up = direction(reference.angle_deg)
    right = np.array([-up[1], up[0]])
    grasp = centre + np.array([means.direction_x, means.direction_y]) * means.distance_ratio * reference.diagonal
    box = cv2.boxPoints(((float(grasp[0]), float(grasp[1])), (means.grasp_width, means.grasp_height), means.grasp_angle))
    scale = frame.length / max(reference.along_range[1] - reference.along_range[0], 1e-9)
    in_frame = np.column_stack([(box - centre) @ up, (box - centre) @ right]) * scale
    placed = frame.to_image(in_frame)
    size = size_of(frame, unit)
    along, across = in_frame.mean(axis=0)
    presented = wrap_degrees(means.rotation_deg + reference.angle_deg)
    return PlacedSetting(wrap_degrees(presented - frame.angle_deg), presented, placed,
                         {"along": along / size, "across": across / size,
                          "along_extent": float(np.ptp(in_frame[:, 0])) / size,
                          "across_extent": float(np.ptp(in_frame[:, 1])) / size}, None)


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two convex quadrilaterals (4, 2), px."""
    a, b = np.asarray(a, np.float32), np.asarray(b, np.float32)
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        return float("nan")
    inter, _ = cv2.intersectConvexConvex(cv2.convexHull(a), cv2.convexHull(b))
    union = cv2.contourArea(cv2.convexHull(a)) + cv2.contourArea(cv2.convexHull(b)) - inter
    return float(inter / union) if union > 0 else 0.0
