"""An object's own frame from its silhouette: centre, principal axis, which end is up.

Conventions: image pixels, x to the right and y down (unmirrored images). An angle is in
degrees, **clockwise on screen** from the image's up direction ``(0, -1)``, the package's sign
convention for rotations. A frame's ``up`` is a unit vector along (or, for a squat object,
across) the principal axis; its ``right`` is ``up`` turned a quarter clockwise. Offsets in a
frame are ``along`` (towards ``up``) and ``across`` (towards ``right``), px.

The principal axis is the major eigenvector of the silhouette's pixel covariance; it leaves
four candidate frames (the axis or the one across it, either way up). A reference object's
frame is the candidate nearest its reference pose's up (:func:`reference_frame`); a new
object's is the candidate whose silhouette best matches one of its class's training objects
in theirs (:func:`align_frame`): "which end is up" is decided by the shape, and said with a
confidence.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib.errors import HandoverError
from handoverlib.frames.objects import TAG_QUIET_ZONE, untagged_silhouette  # noqa: F401 (re-exported)

TEMPLATE_SIZE = 32          # side of a frame template, px


class FrameError(HandoverError):
    """A silhouette too small to give a frame."""


def wrap_degrees(angle):
    """Angles in degrees wrapped into (-180, 180]."""
    wrapped = -((180.0 - np.asarray(angle, np.float64)) % 360.0) + 180.0
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def angle_of(vector) -> float:
    """The direction of ``vector`` (x, y px), degrees clockwise from the image's up."""
    return wrap_degrees(np.degrees(np.arctan2(vector[0], -vector[1])))


def direction(angle_deg: float) -> np.ndarray:
    """The unit vector at ``angle_deg`` clockwise from the image's up (inverse of :func:`angle_of`)."""
    a = np.radians(angle_deg)
    return np.array([np.sin(a), -np.cos(a)])


@dataclass(frozen=True)
class ObjectFrame:
    """An object's frame in an image.

    Attributes
    ----------
    centre : ndarray, shape (2,)
        Centroid of the silhouette, px (the object's balance point seen from above).
    up : ndarray, shape (2,)
        Unit vector of the frame's up.
    along_range, across_range : (float, float)
        Extent of the silhouette along ``up`` and ``right`` from ``centre``, px (min, max).
    area : float
        Silhouette area, px².
    """

    centre: np.ndarray
    up: np.ndarray
    along_range: tuple[float, float]
    across_range: tuple[float, float]
    area: float
    points: np.ndarray = field(repr=False, compare=False, default=None)

    @property
    def right(self) -> np.ndarray:
        return np.array([-self.up[1], self.up[0]])

    @property
    def angle_deg(self) -> float:
        """The direction of ``up``, degrees clockwise from the image's up."""
        return angle_of(self.up)

    @property
    def length(self) -> float:
        return self.along_range[1] - self.along_range[0]

    @property
    def width(self) -> float:
        return self.across_range[1] - self.across_range[0]

    @property
    def diagonal(self) -> float:
        """Diagonal of the frame-aligned bounding box, px."""
        return float(np.hypot(self.length, self.width))

    def to_frame(self, points) -> np.ndarray:
        """(along, across) of image points (n, 2) relative to the centre, px."""
        d = np.atleast_2d(np.asarray(points, np.float64)) - self.centre
        return np.column_stack([d @ self.up, d @ self.right])

    def to_image(self, along_across) -> np.ndarray:
        """Image points (n, 2) of frame offsets (n, 2) (along, across), px."""
        a = np.atleast_2d(np.asarray(along_across, np.float64))
        return self.centre + a[:, :1] * self.up + a[:, 1:2] * self.right

    def turned(self, quarter_turns: int) -> ObjectFrame:
        """The same silhouette's frame with ``up`` turned ``quarter_turns`` x 90 degrees clockwise."""
        up = self.up
        for _ in range(quarter_turns % 4):
            up = np.array([-up[1], up[0]])
        return frame_along(self.centre, up, self.points, self.area)

    def width_at(self, along: float, band: float | None = None) -> float:
        """The silhouette's extent across the axis at ``along`` px from the centre (the object's
        width there, px), measured over a band ``band`` px thick (default 4% of the length)."""
        band = max(1.5, 0.02 * self.length) if band is None else band
        coords = self.to_frame(self.points)
        near = np.abs(coords[:, 0] - along) <= band
        if not near.any():
            return 0.0
        return float(coords[near, 1].max() - coords[near, 1].min() + 1)


def frame_along(centre: np.ndarray, up: np.ndarray, points: np.ndarray, area: float) -> ObjectFrame:
    """The frame of silhouette ``points`` (n, 2 px) centred at ``centre`` with its ``up`` (any
    non-zero vector: normalised), its extents measured along and across it."""
    up = np.asarray(up, np.float64) / np.hypot(*up)
    right = np.array([-up[1], up[0]])
    d = points - centre
    along, across = d @ up, d @ right
    return ObjectFrame(np.asarray(centre, np.float64), up, (float(along.min()) - 0.5, float(along.max()) + 0.5),
                       (float(across.min()) - 0.5, float(across.max()) + 0.5), float(area), points)


def principal_frame(mask: np.ndarray, min_area: int = 20) -> ObjectFrame:
    """The frame of a 0/255 (or boolean) silhouette along its principal axis, ``up`` the axis
    direction pointing up the image (an arbitrary choice :func:`align_frame` revisits).

    Raises
    ------
    FrameError
        Fewer than ``min_area`` object pixels.
    """
    ys, xs = np.nonzero(np.asarray(mask) > 0)
    if xs.size < min_area:
        raise FrameError(f"a silhouette of {xs.size} px: too small for an object frame (at least {min_area})")
    points = np.column_stack([xs, ys]).astype(np.float64)
    centre = points.mean(axis=0)
    values, vectors = np.linalg.eigh(np.cov((points - centre).T))
    up = vectors[:, int(np.argmax(values))]
    if up[1] > 0 or (up[1] == 0 and up[0] < 0):
        up = -up
    return frame_along(centre, up, points, float(xs.size))


#: A silhouette at least this wide for its length is squat: its principal axis may not be its own.
SQUAT_ASPECT = 0.6
#: The opening that leaves a squat object's body, as a share of its width (a cup's handle is ~0.1 of it thick).
BODY_OPENING = 0.25
#: The smallest handle, as a share of the silhouette's area.
MIN_HANDLE_SHARE = 0.03


def handle_axis(mask: np.ndarray) -> np.ndarray | None:
    """The axis of a squat object with a handle (a cup, a pitcher), or None for any other.

    A squat silhouette's principal axis is not the object's own: a cup lying on its side is
    about as long as it is wide, and its handle makes it longest from the body to the handle.
    A handle is told from the rest by what makes it one: a part that an opening of
    :data:`BODY_OPENING` of the width takes off a compact body (at least half the silhouette),
    of at least :data:`MIN_HANDLE_SHARE` of the area, enclosing a hole (the finger loop) nearer
    to it than to the body's centre. The handle sits on the body's side, so the object's axis
    (its up, either way) is across the direction from the body's centroid to the loop's.

    Returns
    -------
    ndarray, shape (2,), or None
        A unit vector (x, y px) along the object's axis, pointing up the image.
    """
    mask = np.where(np.asarray(mask) > 0, 255, 0).astype(np.uint8)
    frame = principal_frame(mask)
    if frame.width < SQUAT_ASPECT * frame.length:
        return None
    r = max(1, int(round(BODY_OPENING * frame.width)))
    body = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    area = float((mask > 0).sum())
    if (body > 0).sum() < 0.5 * area:
        return None
    rest = ((mask > 0) & (cv2.dilate(body, np.ones((3, 3), np.uint8)) == 0)).astype(np.uint8)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(rest)
    if n < 2:
        return None
    part = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[part, cv2.CC_STAT_AREA] < MIN_HANDLE_SHARE * area:
        return None
    ys, xs = np.nonzero(body)
    body_centre, handle_centre = np.array([xs.mean(), ys.mean()]), centroids[part]
    loops = [h for h in _holes(mask) if np.hypot(*(h - handle_centre)) < np.hypot(*(h - body_centre))]
    if not loops:
        return None
    # the loop's middle, not the handle part's centroid: the opening leaves bits of the body's corners with it
    out = min(loops, key=lambda h: np.hypot(*(h - handle_centre))) - body_centre
    axis = np.array([-out[1], out[0]]) / max(float(np.hypot(*out)), 1e-9)
    return -axis if axis[1] > 0 or (axis[1] == 0 and axis[0] < 0) else axis


def _holes(mask: np.ndarray, min_area: float = 4.0) -> list[np.ndarray]:
    """The centroids (x, y px) of the holes a 0/255 silhouette encloses."""
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for contour, (_, _, _, parent) in zip(contours, hierarchy[0] if hierarchy is not None else []):
        m = cv2.moments(contour)
        if parent >= 0 and m["m00"] >= min_area:
            out.append(np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]]))
    return out


def candidate_frames(mask: np.ndarray, axis: np.ndarray | None = None) -> list[ObjectFrame]:
    """The four frames a silhouette allows: its principal axis and the one across it, either way
    up; for a squat object with a handle (:func:`handle_axis`, or ``axis`` when the caller has
    it already) the axis across the handle and the handle's own."""
    base = principal_frame(mask)
    axis = handle_axis(mask) if axis is None else axis
    if axis is not None:
        base = frame_along(base.centre, axis, base.points, base.area)
    return [base.turned(k) for k in range(4)]


def reference_frame(mask: np.ndarray, up=(0.0, -1.0)) -> ObjectFrame:
    """A reference object's frame: of :func:`candidate_frames`, the one nearest its pose's ``up``."""
    return max(candidate_frames(mask), key=lambda f: float(f.up @ np.asarray(up)))


def frame_template(frame: ObjectFrame, size: int = TEMPLATE_SIZE) -> np.ndarray:
    """The silhouette seen in its frame: ``up`` up, the longer side of its box filling a
    ``size`` x ``size`` grid (aspect kept), values in [0, 1]. Scale- and pose-free: what
    :func:`align_frame` compares."""
    pts = frame.to_frame(frame.points)
    side = max(frame.length, frame.width) * 1.05
    mid_along, mid_across = np.mean(frame.along_range), np.mean(frame.across_range)
    col = (pts[:, 1] - mid_across) / side * size + size / 2
    row = (mid_along - pts[:, 0]) / side * size + size / 2
    grid, _, _ = np.histogram2d(row, col, bins=size, range=[[0, size], [0, size]])
    px_per_cell = (side / size) ** 2
    return np.clip(cv2.GaussianBlur(grid / px_per_cell, (0, 0), 0.7), 0, 1).astype(np.float32)


def similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Soft intersection over union of two templates, 0 (disjoint) to 1 (the same)."""
    return float(np.minimum(a, b).sum() / max(np.maximum(a, b).sum(), 1e-9))


@dataclass(frozen=True)
class Alignment:
    """A new object's frame and how it was chosen (:func:`align_frame`).

    Attributes
    ----------
    frame : ObjectFrame
        The chosen candidate.
    match : str
        The template (training object) it matched best.
    score : float
        That match's similarity (0-1).
    confidence : float
        1 - (best score of any other candidate) / ``score``: 0 when another way up fits as well
        (a symmetric object: the end cannot be told), towards 1 when only this one fits.
    scores : dict
        Candidate (quarter turns from the principal frame) -> its best similarity.
    """

    frame: ObjectFrame
    match: str
    score: float
    confidence: float
    scores: dict[int, float]


def align_frame(mask: np.ndarray, templates: Mapping[str, np.ndarray], *, rule: str = "evidence",
                power: float = 1.0, end_model=None) -> Alignment:
    """The frame of a new object's silhouette among its :func:`candidate_frames`, from how it
    compares with ``templates`` (name -> template of a training object in its
    :func:`reference_frame`).

    ``rule="best"``: the candidate most similar to any one template. ``rule="evidence"``
    (default): the axis (the principal one or the one across it) of the best match, and the end
    by the weighted evidence of every template: a template votes for "this way up" by how much
    better it matches that way than turned half round, weighted by its similarity to the power
    ``power``; a symmetric template (a can, a pen) matches both ways alike and so abstains.
    The confidence is the evidence's share of the total weight (0 to 1).

    ``end_model`` (an :class:`~handoverlib.transfer.ends.EndModel`) decides the end instead, on
    the axis the rule chose; the confidence is then ``|2 p - 1|`` of its probability ``p``.
    """
    if not templates:
        raise FrameError("no templates to align the object's frame with")
    handle = handle_axis(mask)
    candidates = candidate_frames(mask, handle)
    seen = [frame_template(f) for f in candidates]
    table = np.array([[similarity(v, t) for t in templates.values()] for v in seen])   # candidate x template
    names = list(templates)
    scores = {k: float(table[k].max()) for k in range(4)}
    # a handled object's axis is across its handle (candidates 0 and 2): only its end is left to choose
    best = {k: v for k, v in scores.items() if handle is None or k % 2 == 0}
    if rule == "best":
        chosen = max(best, key=best.get)
        others = max(v for k, v in best.items() if k != chosen)
        confidence = float(max(0.0, 1 - others / best[chosen])) if best[chosen] > 0 else 0.0
    elif rule == "evidence":
        axis = max(range(2) if 1 in best else [0], key=lambda k: max(best[k], best[k + 2]))
        weight = np.maximum(table[axis], table[axis + 2]) ** power
        evidence = float((weight * (table[axis] - table[axis + 2])).sum())
        total = float((weight * np.maximum(table[axis], table[axis + 2])).sum())
        chosen = axis if evidence >= 0 else axis + 2
        confidence = abs(evidence) / total if total > 0 else 0.0
    else:
        raise ValueError(f"unknown rule {rule!r}: use 'evidence' or 'best'")
    if end_model is not None:
        axis = chosen % 2
        p_up = end_model.p_up(candidates[axis])
        chosen, confidence = (axis, 2 * p_up - 1) if p_up >= 0.5 else (axis + 2, 1 - 2 * p_up)
    match = names[int(np.argmax(table[chosen]))]
    return Alignment(candidates[chosen], match, best[chosen], float(confidence), scores)
