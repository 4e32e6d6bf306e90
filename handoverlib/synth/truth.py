"""The twin's ground truth: what the extraction and the setting transfer are measured against.

The true geometry of an object (:func:`object_geometry`, what its behaviour draws a handover
from), the true grasp of a handover in reference pose (:func:`_grasp_truth`) and the corners of
the object's tag, the true setting and silhouette of an RGB-D capture
(:func:`capture_setting_truth`, :func:`_silhouette_truth`), and the writer of the truth tables
(``truth/*.csv``) that :func:`~handoverlib.synth.study.generate_study` writes with every twin.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from handoverlib.synth.behaviour import BEHAVIOURS, ObjectGeometry, TrueGrasp, true_setting
from handoverlib.synth.drawing import RenderedObject
from handoverlib.synth.scene import hand_polygon
from handoverlib.transfer.frame import angle_of, reference_frame


# ----------------------------------------------------------------------------- objects and handovers
def object_geometry(obj: RenderedObject) -> ObjectGeometry:
    """Balance point, diagonal over length and area profile of a reference object's mask."""
    x, y, w, h = cv2.boundingRect(obj.mask)
    rows = (obj.mask[y:y + h, x:x + w] > 0).sum(axis=1).astype(np.float64)
    m = cv2.moments(obj.mask, binaryImage=True)
    return ObjectGeometry((m["m10"] / m["m00"] - x) / w - 0.5, (m["m01"] / m["m00"] - y) / h, float(w), float(h),
                          rows / rows.sum())


def hand_on_object(obj: RenderedObject, grasp: TrueGrasp, *, avoid_label: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The hand's outline (reference px) and the object pixels under it (0/1 mask)."""
    polygon = hand_polygon(obj, grasp, avoid_label=avoid_label)
    band = np.zeros_like(obj.mask)
    cv2.fillPoly(band, [np.round(polygon).astype(np.int32)], 255)
    return polygon, ((band > 0) & (obj.mask > 0)).astype(np.uint8)


def grasp_box(on_object: np.ndarray) -> np.ndarray | None:
    """The corners (4, 2) of the rotated rectangle OpenCV fits to the hand pixels on the object
    (what a perfect skin segmentation would report), or None when the hand misses the object."""
    ys, xs = np.nonzero(on_object)
    if not xs.size:
        return None
    return cv2.boxPoints(cv2.minAreaRect(np.column_stack([xs, ys]).astype(np.float32))).astype(np.float64)


def _grasp_truth(obj: RenderedObject, grasp: TrueGrasp, *, tagged: bool = True) -> dict[str, float]:
    """The true grasp in reference pose: the hand clipped to the object.

    ``grasp_polygon``: the hand's outline (x y pairs, reference px); ``grasp_cx/cy``: centroid of
    the hand pixels on the object; ``grasp_area``: their count; ``grasp_rect_*``: the rotated
    rectangle OpenCV fits to them, what a perfect skin segmentation would report. An untagged
    object (``tagged`` false) has no label for the hand to keep off."""
    polygon, on_object = hand_on_object(obj, grasp, avoid_label=tagged)
    ys, xs = np.nonzero(on_object)
    out = {"grasp_polygon": " ".join(f"{v:.1f}" for v in polygon.ravel())}
    if xs.size:
        (rx, ry), (rw, rh), ra = cv2.minAreaRect(np.column_stack([xs, ys]).astype(np.float32))
        out.update(grasp_cx=round(float(xs.mean()), 2), grasp_cy=round(float(ys.mean()), 2), grasp_area=int(xs.size),
                   grasp_rect_cx=round(rx, 2), grasp_rect_cy=round(ry, 2), grasp_rect_area=round(rw * rh, 1))
    else:
        out.update(grasp_cx=float("nan"), grasp_cy=float("nan"), grasp_area=0,
                   grasp_rect_cx=float("nan"), grasp_rect_cy=float("nan"), grasp_rect_area=0.0)
    return out


def _points(points: np.ndarray) -> str:
    return " ".join(f"{v:.2f}" for v in np.asarray(points).ravel())


def capture_setting_truth(obj: RenderedObject, H: np.ndarray, rotation: float, *, tagged: bool) -> dict[str, Any]:
    """The object's true handover setting (:func:`~handoverlib.synth.behaviour.true_setting`)
    in a capture that shows it through ``H`` (reference px -> unmirrored capture px) at
    ``rotation`` degrees from its reference pose, with its tag's label or not (``tagged``).

    The setting is that of the object as photographed (:meth:`RenderedObject.as_photographed`):
    an untagged object's balance point, size and grasp are its own, with no label on it.

    ``true_rotation_deg``: the presented rotation from the reference pose; ``apply_rotation_deg``:
    the rotation that brings the capture's pose to it (degrees, clockwise on screen, in
    (-180, 180]); ``grasp_box``: the giver's true grasp rectangle (:func:`grasp_box`; the hand
    keeps off a label that is there), capture px; ``diagonal_px``: the diagonal of the object's
    bounding box in its reference pose, in capture px; ``up_deg``: the direction of the up of
    the object's :func:`~handoverlib.transfer.frame.reference_frame` in the capture (degrees
    clockwise from up). A real reference photograph (``obj.untagged`` None) always shows its tag."""
    tagged = tagged or obj.untagged is None
    obj = obj.as_photographed(tagged)
    setting = true_setting(BEHAVIOURS[obj.spec.behaviour], object_geometry(obj))
    _, on_object = hand_on_object(obj, setting.giver_grasp, avoid_label=tagged)
    box = grasp_box(on_object)
    box = cv2.perspectiveTransform(box[None], H)[0] if box is not None else np.full((4, 2), np.nan)
    _, _, w, h = cv2.boundingRect(obj.mask)
    scale = float(np.sqrt(abs(np.linalg.det(H[:2, :2]))))
    up = H[:2, :2] @ reference_frame(obj.mask).up
    apply = (setting.rotation - rotation + 180) % 360 - 180
    return {"homography": " ".join(f"{v:.9g}" for v in (H / H[2, 2]).ravel()),
            "true_rotation_deg": round(setting.rotation, 3), "apply_rotation_deg": round(apply if apply != -180 else 180.0, 3),
            "grasp_cx": round(float(box[:, 0].mean()), 2), "grasp_cy": round(float(box[:, 1].mean()), 2),
            "grasp_box": _points(box), "diagonal_px": round(float(np.hypot(w, h)) * scale, 2),
            "up_deg": round(angle_of(up), 3)}


def _tag_corners(obj: RenderedObject) -> np.ndarray:
    cx, cy = obj.tag_centre_px
    r = obj.tag_side_px / 2
    return np.array([[cx - r, cy - r], [cx + r, cy - r], [cx + r, cy + r], [cx - r, cy + r]], np.float64)


# ----------------------------------------------------------------------------- captures
def _silhouette_truth(mask: np.ndarray) -> dict[str, float]:
    """Centroid (unmirrored capture px) and area (px) of a capture's true object silhouette."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    if m["m00"] == 0:
        return {"mask_cx": float("nan"), "mask_cy": float("nan"), "mask_area": 0}
    return {"mask_cx": round(m["m10"] / m["m00"], 2), "mask_cy": round(m["m01"] / m["m00"], 2),
            "mask_area": int(m["m00"])}


# ----------------------------------------------------------------------------- the tables
def _write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else [])
        writer.writeheader()
        writer.writerows(rows)
