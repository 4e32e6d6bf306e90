"""A new object's frame from its tag: where a tag is seen, no end is guessed.

In the thesis every object carries an AprilTag whose pose defines the object's frame; a new
object that carries one, stuck by the same rule (the tag's up towards the object's up), and
whose reference was made from a photograph of it (``handover objects add``), needs no shape
matching: its reference's frame is carried into the capture by the tag's pose.

Conventions: unmirrored capture px, x right and y down; the capture is top-down, so the tag's
pose is fitted as a similarity (rotation, scale, shift: four corners of a 20 px tag give a
poor perspective), reference px -> capture px.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib.frames.objects import ObjectLibrary
from handoverlib.transfer.frame import ObjectFrame, frame_along, reference_frame

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TagFrame:
    """A capture's object located by its tag.

    Attributes
    ----------
    tag_id : int
        The tag found.
    frame : ObjectFrame
        The reference's frame (:func:`~handoverlib.transfer.frame.reference_frame`) carried into
        the capture.
    similarity : ndarray, shape (2, 3)
        Reference px -> capture px.
    mask : ndarray, uint8
        The reference silhouette in the capture (0/255), the capture's shape.
    """

    tag_id: int
    frame: ObjectFrame
    similarity: np.ndarray = field(repr=False)
    mask: np.ndarray = field(repr=False)


def carried_frame(frame: ObjectFrame, similarity: np.ndarray) -> ObjectFrame:
    """``frame`` (of a reference image) in the image that ``similarity`` (2x3, a rotation, a
    uniform scale and a shift) takes the reference to."""
    linear = similarity[:, :2]
    scale = float(np.sqrt(abs(np.linalg.det(linear))))
    points = frame.points @ linear.T + similarity[:, 2]
    centre = linear @ frame.centre + similarity[:, 2]
    return frame_along(centre, linear @ frame.up, points, frame.area * scale ** 2)


def tag_frame(colour: np.ndarray, objects: ObjectLibrary, detector) -> TagFrame | None:
    """The object of an unmirrored colour capture located by a tag of ``objects``, or None when
    no tag of theirs is seen (a tag of another object is logged and passed over).

    Of several known tags the largest is taken (the nearest object's, or the one in the middle).
    """
    found = detector.detect(colour)
    known = [d for d in found if d.tag_id in objects]
    for d in found:
        if d.tag_id not in objects:
            log.info("tag %d is not among the new objects' references: passed over", d.tag_id)
    if not known:
        return None
    tag = max(known, key=lambda d: abs(cv2.contourArea(np.asarray(d.corners, np.float32))))
    reference = objects[tag.tag_id]
    similarity, _ = cv2.estimateAffinePartial2D(np.asarray(reference.tag_corners, np.float64),
                                                np.asarray(tag.corners, np.float64), method=cv2.LMEDS)
    if similarity is None or not np.isfinite(similarity).all():
        log.info("tag %d: no pose from its corners", tag.tag_id)
        return None
    mask = cv2.warpAffine(np.where(reference.mask > 0, 255, 0).astype(np.uint8), similarity,
                          (colour.shape[1], colour.shape[0]), flags=cv2.INTER_NEAREST)
    return TagFrame(tag.tag_id, carried_frame(reference_frame(reference.mask), similarity), similarity, mask)
