"""Where the object lies in an RGB-D capture: by its tag and reference object, else by depth
(:func:`locate_in_capture`).

Coordinates are unmirrored capture px, x to the right, y down.
"""
from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib.errors import CaptureError
from handoverlib.frames.geometry import fit_homography
from handoverlib.frames.objects import ReferenceObject, largest_contour
from handoverlib.frames.tags import TagDetector
from handoverlib.rgbd.capture import RGBDCapture
from handoverlib.rgbd.segmentation import SegmentationConfig, segment_by_depth

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObjectLocation:
    """Where the object lies in a capture (unmirrored px).

    Attributes
    ----------
    centre : ndarray, shape (2,)
        Object centre (x, y): the reference centre of mass through the tag homography
        (``method="tag"``) or the centroid of the segmented region (``method="depth"``).
    method : {"tag", "depth"}
        What found it.
    angle_deg : float
        Orientation of the long side of the object's minimum-area rectangle, degrees in
        [-90, 90), positive turning +x towards +y (clockwise as shown).
    extent : (float, float)
        Long and short side of that rectangle, px.
    mask : ndarray, shape (rows, cols), uint8
        0/255 object mask in the capture.
    tag_id : int or None
        The tag that located it (``method="tag"``).
    homography : ndarray, shape (3, 3), or None
        Reference-image px -> capture px (``method="tag"``).
    """

    centre: np.ndarray
    method: str
    angle_deg: float
    extent: tuple[float, float]
    mask: np.ndarray = field(repr=False)
    tag_id: int | None = None
    homography: np.ndarray | None = field(default=None, repr=False)



def _rect(mask: np.ndarray) -> tuple[float, tuple[float, float]] | None:
    contour = largest_contour(mask)
    if contour is None:
        return None
    (_, _), (w, h), angle = cv2.minAreaRect(contour)
    if h > w:                                   # make the angle that of the long side
        w, h, angle = h, w, angle + 90.0
    angle = (angle + 90.0) % 180.0 - 90.0
    return float(angle), (float(w), float(h))


def _centroid(mask: np.ndarray) -> np.ndarray:
    m = cv2.moments(mask, binaryImage=True)
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])


def detect_tags(detector: TagDetector, colour: np.ndarray, scales: Sequence[float] = (1, 2),
                wanted: set[int] | None = None):
    """Tags in ``colour``, trying each upsampling factor in ``scales`` until one of ``wanted`` is found.

    The tags on the 512x424 captures are only ~20 px wide: on the thesis's real captures 2x
    (bicubic) upsampling decodes 23 of 27 instead of 20. Coordinates are in ``colour``'s px.
    """
    grey = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY) if colour.ndim == 3 else colour
    for s in scales:
        img = grey if s == 1 else cv2.resize(grey, None, fx=s, fy=s, interpolation=cv2.INTER_CUBIC)
        found = [d for d in detector.detect(img) if wanted is None or d.tag_id in wanted]
        if found:
            # a pixel centre at i in the upsampled image is at (i + 0.5) / s - 0.5 in the original
            return [type(d)(d.tag_id, (d.corners + 0.5) / s - 0.5, (d.centre + 0.5) / s - 0.5,
                             d.decision_margin, d.hamming) for d in found]
    return []


def locate_by_tag(capture: RGBDCapture, references: Mapping[int, ReferenceObject],
                  detector: TagDetector, scales: Sequence[float] = (1, 2)) -> ObjectLocation | None:
    """Locate the object through its tag: homography reference tag -> capture tag, warped mask.

    Returns ``None`` when no tag of ``references`` is found. With several, the best decoded
    (largest decision margin) wins.
    """
    found = detect_tags(detector, capture.colour, scales, set(references))
    if not found:
        return None
    det = max(found, key=lambda d: d.decision_margin)
    ref = references[det.tag_id]
    H = fit_homography(ref.tag_corners, det.corners)
    rows, cols = capture.depth.shape
    mask = cv2.warpPerspective(ref.mask, H, (cols, rows), flags=cv2.INTER_LINEAR)
    mask = np.where(mask > 127, 255, 0).astype(np.uint8)
    centre = cv2.perspectiveTransform(ref.centre.reshape(1, 1, 2).astype(np.float64), H).reshape(2)
    rect = _rect(mask) or (0.0, (0.0, 0.0))
    return ObjectLocation(centre, "tag", rect[0], rect[1], mask, det.tag_id, H)


def locate_by_depth(capture: RGBDCapture, config: SegmentationConfig = SegmentationConfig()) -> ObjectLocation | None:
    """Locate the object as the region that stands out of the table around it, in depth or in
    colour (:func:`segment_by_depth`); ``None`` if none."""
    mask = segment_by_depth(capture.depth, config, colour=capture.colour)
    if not mask.any():
        return None
    angle, extent = _rect(mask)
    return ObjectLocation(_centroid(mask), "depth", angle, extent, mask)


def locate_in_capture(capture: RGBDCapture, references: Mapping[int, ReferenceObject] | None = None,
                      detector: TagDetector | None = None, *, scales: Sequence[float] = (1, 2),
                      depth_config: SegmentationConfig = SegmentationConfig()) -> ObjectLocation:
    """Find the object in an RGB-D capture: by its tag when possible, else by depth.

    (Locating the object in a Kinect video frame of a handover is
    :func:`handoverlib.frames.extract.locate_object`.)

    Parameters
    ----------
    capture : RGBDCapture
        Unmirrored capture.
    references : mapping tag id -> ReferenceObject, optional
        The reference objects whose tags may appear (e.g. ``study.objects``, or a one-entry dict
        for the object known to be photographed). Without it, or without ``detector``, only the
        depth fallback runs.
    detector : TagDetector, optional
        One detector per process, passed in.
    scales : sequence of float
        Upsampling factors tried in order for tag detection.
    depth_config : SegmentationConfig
        Settings of the fallback.

    Raises
    ------
    CaptureError
        Neither method found an object.
    """
    if references and detector is not None:
        found = locate_by_tag(capture, references, detector, scales)
        if found is not None:
            return found
        log.debug("%s: no tag found, falling back to depth", capture.name)
    found = locate_by_depth(capture, depth_config)
    if found is None:
        raise CaptureError(f"{capture.name}: no object found (no tag, nothing above the table)")
    return found


