"""Reference objects made from a capture: the thesis's hand work in GIMP (section 3.3.1) as a function.

From one shot of an object carrying its tag, :func:`make_reference` cuts the 500x500 reference
image around the tag from the full-resolution colour image, at that image's own scale (the tag
keeps its size, as in the thesis's references), segments the object in it, and makes its
``objects.db`` record; :func:`add_to_objects` writes the three into an objects folder (``handover
objects add`` also names the object in the study's ``study.yaml``).

Conventions
-----------
* A shot is laid out as the thesis's ``captures/`` folder: colour ``rgb/<n>.jpg`` (1920x1080),
  registered colour ``registered/<n>.jpg`` and raw depth ``depth/<n>`` (512x424, mm). All are stored
  mirrored; every array and coordinate here is unmirrored (flipped), px, x right, y down, the
  frame of ``objects.db``.
* The segmentation is GrabCut (OpenCV) on the crop, started from: the tag's quad (certainly object:
  the tag is on it, and the thesis's masks include it), the pixels whose colour stands out of the
  crop's border (the mat or wall around the object), and, where the shot has depth, what stands
  out of its surroundings in depth, mapped from the registered image to the colour image by an
  affine fit to SIFT matches between the two (the colour camera and the depth camera see the same
  scene from 5 cm apart; the four tag corners alone extrapolate badly). Whether a shot is top-down
  (the object lies on a table) or a side view (the object stands before a wall) is told by the
  depth: a table plane just below the tag, or none.
* How well it reproduces the thesis's 15 hand-made references is measured by
  ``tools/reference_objects.py`` (numbers in ``docs/research-log.md``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from handoverlib import thesis
from handoverlib.config import Validated, bounded
from handoverlib.errors import CaptureError, ObjectsDatabaseError
from handoverlib.frames.geometry import fit_homography
from handoverlib.frames.objects import (ObjectRecord, format_objects_line, mask_properties, read_objects_db,
                                        record_from_reference, save_reference_object)
from handoverlib.frames.tags import TagDetector
from handoverlib.files import write_text_atomically
from handoverlib.imageio import read_image
from handoverlib.rgbd.capture import RGBDCapture, read_capture
from handoverlib.rgbd.segmentation import table_plane

log = logging.getLogger(__name__)


_TOUCH_PX = 2
_WITH_MARGIN = 10 / 8          # tag36h11: 8 cells to the black border's outside, 10 with the white margin


class ReferenceRejected(CaptureError):
    """A shot no reference object can be made from; :attr:`reason` names why.

    Reasons: ``"no tag"``, ``"several tags"``, ``"no object"`` (nothing but the tag stands out),
    ``"cut by the frame"`` (no 500x500 window of the picture holds the object), ``"picture too
    small"`` (smaller than the reference), ``"tag outside the mask"`` (a hand-made mask that leaves
    the tag out).
    """

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class ReferenceConfig(Validated):
    """Settings of :func:`make_reference` (px of the colour image, mm, grey levels).

    Attributes
    ----------
    size : int
        Side of the reference image, px (the thesis's: 500).
    moves : int
        When the object reaches the edge of the reference centred on its tag, the reference is moved
        towards it as far as keeps the object's other end inside, and the object segmented again, at
        most this many times.
    border_px : int
        Width of the crop's border taken as background: its colour model, and GrabCut's certain
        background.
    colour_distance : float
        A pixel whose squared Mahalanobis distance (CIE Lab) to the border's colours exceeds this
        starts as probably object.
    raised_mm : float
        Top-down, a registered pixel starts as probably object when it stands this much above the
        table, a second-order surface fitted under the crop (5 px median of the depth).
    table_tol_mm : float
        Readings within this of that surface are the table when it is fitted.
    core_erosion_px : int
        What stands out of the table, eroded by this many registered px and joined to the tag, is
        certainly object (a dark handle on a dark mat, which colour alone gives to the mat). 0: none.
    band_mm : float
        In a side view, readings within this depth of the tag's start as probably object, when
        they stand upright: ``upright_mm_per_px``.
    upright_mm_per_px : float
        ... their depth changing by less than this from one registered row to the next (the table
        before the object recedes by more).
    table_below_mm : float
        The shot is top-down when the table plane fitted under the picture's middle lies between 0
        and this far behind the tag.
    match_radius_px : float
        Only SIFT matches within this distance of the tag (colour px) fit the registered-to-colour
        map: the plane of the object, not the far wall.
    iterations : int
        GrabCut's iterations.
    seed_margin_px : int
        Top-down, the object keeps only what lies within this many px of the pixels that stand out
        in colour or depth (or of the tag). 0: all GrabCut gives.
    hole_distance : float
        Regions inside the object's outline within this squared Mahalanobis distance (Lab) of the
        border's colours are what it lies on seen through, and are opened (GrabCut fills a pair
        of scissors' handles). 0: none.
    """

    size: int = bounded(500, min=64, max=2000)
    moves: int = bounded(3, min=0, max=10)
    border_px: int = bounded(8, min=2, max=200)
    colour_distance: float = bounded(60.0, above=0, max=1e4)
    raised_mm: float = bounded(6.0, above=0, max=500)
    table_tol_mm: float = bounded(5.0, above=0, max=100)
    core_erosion_px: int = bounded(2, min=0, max=10)
    band_mm: float = bounded(60.0, above=0, max=1000)
    upright_mm_per_px: float = bounded(3.0, above=0, max=100)
    table_below_mm: float = bounded(100.0, above=0, max=1000)
    match_radius_px: float = bounded(450.0, above=0, max=5000)
    iterations: int = bounded(6, min=1, max=50)
    seed_margin_px: int = bounded(8, min=0, max=100)
    hole_distance: float = bounded(25.0, min=0, max=1e4)


@dataclass(frozen=True)
class Shot:
    """One shot to make a reference from, unmirrored: the colour image, and its RGB-D capture if any.

    Attributes
    ----------
    colour : ndarray, shape (rows, cols, 3), uint8
        Full-resolution colour, BGR (the reference is cut from it).
    capture : RGBDCapture or None
        The registered colour and depth (512x424), when the shot has them.
    name : str
    """

    colour: np.ndarray = field(repr=False)
    capture: RGBDCapture | None = field(default=None, repr=False)
    name: str = ""


@dataclass(frozen=True)
class MadeReference:
    """A reference object made by :func:`make_reference`, unmirrored.

    Attributes
    ----------
    image : ndarray, shape (size, size, 3), uint8
        The crop with everything but the object black (the thesis's references).
    mask : ndarray, shape (size, size), uint8
        0/255, the object (tag included).
    crop : ndarray, shape (size, size, 3), uint8
        The crop as photographed.
    tag_id : int
    tag_corners : ndarray, shape (4, 2)
        The tag's corners in the crop, px, AprilTag order (as detected in the colour image).
    centre : ndarray, shape (2,)
        The mask's centre of mass, px.
    view : {"top-down", "side", "colour only", "by hand"}
        What guided the segmentation besides colour ("by hand": :func:`reference_from_files`).
    origin : (int, int)
        The crop's top-left corner in the colour image, px.
    """

    image: np.ndarray = field(repr=False)
    mask: np.ndarray = field(repr=False)
    crop: np.ndarray = field(repr=False)
    tag_id: int
    tag_corners: np.ndarray
    centre: np.ndarray
    view: str
    origin: tuple[int, int]


def read_shot(path: str | Path, *, mirrored: bool = True) -> Shot:
    """Read a shot laid out as the thesis's ``captures/``: ``<folder>/<n>`` or ``<folder>/rgb/<n>.jpg``.

    The registered image and the depth (``<folder>/registered/<n>.jpg``, ``<folder>/depth/<n>``) are
    read when both are there; a colour image alone is a shot too (segmented by colour only).

    Raises
    ------
    CaptureError
        No colour image ``rgb/<n>.jpg`` for it, a registered image without its depth (or the
        reverse), or a registered image whose size is not the depth's.
    UnreadableImageError
        A colour or registered image that cannot be read or decoded, or a bad depth file.
    """
    path = Path(path)
    if path.parent.name == "rgb":
        folder, stem = path.parent.parent, path.stem
    else:
        folder, stem = path.parent, path.name
    colour_path = folder / "rgb" / f"{stem}.jpg"
    if not colour_path.is_file():
        raise CaptureError(f"{path}: no colour image {colour_path} (a shot is <folder>/<n> with "
                           f"<folder>/rgb/<n>.jpg, and optionally registered/<n>.jpg and depth/<n>)")
    colour = read_image(colour_path, mirrored=mirrored)
    registered, depth = folder / "registered" / f"{stem}.jpg", folder / "depth" / stem
    if registered.exists() != depth.exists():
        have, lack = (registered, depth) if registered.exists() else (depth, registered)
        raise CaptureError(f"{path}: {have} has no {lack}: give both, or neither (colour only)")
    capture = read_capture(registered, depth, name=stem, mirrored=mirrored) if registered.exists() else None
    return Shot(colour, capture, f"{folder.name}/{stem}")


def registered_to_colour(registered: np.ndarray, colour: np.ndarray, near: np.ndarray,
                         radius: float = 450.0) -> np.ndarray | None:
    """The 3x3 affine map registered px -> colour px, fitted by RANSAC to SIFT matches near ``near``.

    Parameters
    ----------
    registered, colour : ndarray, uint8 (rows, cols, 3)
        The registered image (512x424) and the full-resolution colour image, both unmirrored.
    near : array-like, shape (2,)
        A point of the colour image (the tag's centre, px): only matches within ``radius`` px of
        it count, so the map is that of the object's plane, not the far wall's.
    radius : float
        px of the colour image.

    Returns
    -------
    ndarray, shape (3, 3), or None
        ``None`` when fewer than 10 matches agree. The registered image is upsampled 2x and the
        colour image downsampled to 2/3 for the matching, so both show the scene at about one scale.
    """
    sift = cv2.SIFT_create()
    up, down = 2.0, 2.0 / 3.0
    small = cv2.resize(registered, None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC)
    large = cv2.resize(colour, None, fx=down, fy=down, interpolation=cv2.INTER_AREA)
    k1, d1 = sift.detectAndCompute(cv2.cvtColor(small, cv2.COLOR_BGR2GRAY), None)
    k2, d2 = sift.detectAndCompute(cv2.cvtColor(large, cv2.COLOR_BGR2GRAY), None)
    if d1 is None or d2 is None or len(k1) < 10 or len(k2) < 10:
        return None
    pairs = [p for p in cv2.BFMatcher().knnMatch(d1, d2, k=2) if len(p) == 2]
    good = [a for a, b in pairs if a.distance < 0.75 * b.distance]
    src = (np.float32([k1[m.queryIdx].pt for m in good]).reshape(-1, 2) + 0.5) / up - 0.5
    dst = (np.float32([k2[m.trainIdx].pt for m in good]).reshape(-1, 2) + 0.5) / down - 0.5
    close = np.linalg.norm(dst - np.asarray(near, np.float32), axis=1) < radius
    if close.sum() < 10:
        return None
    A, inliers = cv2.estimateAffine2D(src[close], dst[close], method=cv2.RANSAC, ransacReprojThreshold=6.0)
    if A is None or inliers is None or int(inliers.sum()) < 10:
        return None
    return np.vstack([A, [0.0, 0.0, 1.0]])


def _the_tag(detector: TagDetector, colour: np.ndarray, tag_id: int | None, name: str):
    found = detector.detect(colour)
    if tag_id is not None:
        found = [d for d in found if d.tag_id == tag_id]
    if not found:
        wanted = f"no tag {tag_id}" if tag_id is not None else "no tag"
        raise ReferenceRejected("no tag", f"{name}: {wanted} found in the image (tag36h11, whole and in "
                                          f"focus); photograph the object with its tag up")
    ids = sorted({d.tag_id for d in found})
    if len(found) > 1:
        raise ReferenceRejected("several tags", f"{name}: several tags ({', '.join(map(str, ids))}): "
                                               f"photograph one object at a time, or name its tag with --tag")
    return found[0]


def _border(shape: tuple[int, int], width: int) -> np.ndarray:
    ring = np.zeros(shape, bool)
    ring[:width], ring[-width:], ring[:, :width], ring[:, -width:] = True, True, True, True
    return ring


def _stands_out_in_colour(crop: np.ndarray, border: np.ndarray, distance: float) -> np.ndarray:
    """Pixels whose Lab colour lies farther than ``distance`` (squared Mahalanobis) from the border's
    (:func:`_border_model`)."""
    lab = cv2.cvtColor(crop, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float64)
    mean, inverse = _border_model(lab[border.ravel()])
    far = _mahalanobis(lab, mean, inverse).reshape(crop.shape[:2]) > distance
    return cv2.morphologyEx(far.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0


def _border_model(around: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and inverse covariance of the border's Lab colours, estimated on their nearest 90 %,
    three times over: an object that crosses the border would otherwise widen them until nothing
    stands out, itself included."""
    kept = around
    for _ in range(3):
        mean, inverse = kept.mean(axis=0), np.linalg.inv(np.cov(kept.T) + np.eye(3))
        spread = _mahalanobis(around, mean, inverse)
        kept = around[spread <= np.quantile(spread, 0.9)]
    return mean, inverse


def _mahalanobis(points: np.ndarray, mean: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    diff = points - mean
    return np.einsum("ij,jk,ik->i", diff, inverse, diff)


def _depth_seed(capture: RGBDCapture, to_crop: np.ndarray, quad: np.ndarray, shape: tuple[int, int],
                config: ReferenceConfig) -> tuple[np.ndarray, np.ndarray, str]:
    """What depth says is probably object and certainly object (both bool, crop px), and the view it
    judged the shot to be; "colour only" (nothing from depth) when the tag has no reading, or the
    picture too few to fit a table to."""
    depth = capture.depth
    warp = lambda image: cv2.warpPerspective(image, to_crop, shape[::-1], flags=cv2.INTER_NEAREST)  # noqa: E731
    depth_crop = warp(depth)
    readings = depth_crop[(quad > 0) & (depth_crop > 0)]
    if readings.size == 0:
        return np.zeros(shape, bool), np.zeros(shape, bool), "colour only"
    tag_mm = float(np.median(readings))
    try:
        plane, _ = table_plane(depth)
    except CaptureError:
        return np.zeros(shape, bool), np.zeros(shape, bool), "colour only"
    behind = float(warp(plane.astype(np.float32))[quad > 0].mean()) - tag_mm
    filled = cv2.medianBlur(np.where(depth > 0, depth, np.median(depth[depth > 0])).astype(np.float32), 5)
    if 0 <= behind <= config.table_below_mm:
        # the table under the crop, fitted there as a second-order surface: a dark mat's readings
        # drift 5-10 mm over a broad patch, which one plane for the whole picture does not follow
        x0, y0, x1, y1 = _footprint(np.linalg.inv(to_crop), shape, depth.shape)
        try:
            local, _ = table_plane(depth[y0:y1, x0:x1], tol_mm=config.table_tol_mm, step=2, quadratic=True)
        except CaptureError:
            return np.zeros(shape, bool), np.zeros(shape, bool), "colour only"
        raised = np.zeros(depth.shape, np.uint8)
        raised[y0:y1, x0:x1] = ((local - filled[y0:y1, x0:x1]) > config.raised_mm) & (depth[y0:y1, x0:x1] > 0)
        core = cv2.erode(raised, np.ones((3, 3), np.uint8), iterations=config.core_erosion_px)
        return warp(raised) > 0, warp(core) > 0 if config.core_erosion_px else np.zeros(shape, bool), "top-down"
    # a side view: the object's faces stand upright, at about the tag's depth; the table before it
    # lies at that depth too, but recedes row by row
    upright = np.abs(np.gradient(filled, axis=0)) < config.upright_mm_per_px
    near_tag = (depth_crop > 0) & (np.abs(depth_crop - tag_mm) < config.band_mm)
    return near_tag & (warp(upright.astype(np.uint8)) > 0), np.zeros(shape, bool), "side"


def _footprint(to_registered: np.ndarray, crop: tuple[int, int], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """The registered image's box (x0, y0, x1, y1) under a crop of ``crop`` (rows, cols), by its corners' map."""
    h, w = crop
    corners = np.float64([[0, 0], [w, 0], [w, h], [0, h]]).reshape(-1, 1, 2)
    xs, ys = cv2.perspectiveTransform(corners, to_registered).reshape(-1, 2).T
    rows, cols = shape
    return (max(0, int(xs.min())), max(0, int(ys.min())), min(cols, int(np.ceil(xs.max())) + 1),
            min(rows, int(np.ceil(ys.max())) + 1))


def _component_of(mask: np.ndarray, quad: np.ndarray) -> np.ndarray:
    _, labels = cv2.connectedComponents(mask.astype(np.uint8))
    return labels == np.bincount(labels[quad > 0]).argmax()


def make_reference(shot: Shot, detector: TagDetector, *, tag_id: int | None = None,
                   config: ReferenceConfig = ReferenceConfig()) -> MadeReference:
    """Make a reference object from a shot of it with its tag.

    Parameters
    ----------
    shot : Shot
        Unmirrored (:func:`read_shot`).
    detector : TagDetector
        One per process, passed in.
    tag_id : int, optional
        The object's tag; required when the shot shows several.
    config : ReferenceConfig

    Returns
    -------
    MadeReference

    Raises
    ------
    ReferenceRejected
        No tag, several tags, a picture smaller than the reference, no object, or an object that
        no window of the reference's size holds; the message says which and what to do.
    """
    size = config.size
    tag = _the_tag(detector, shot.colour, tag_id, shot.name)
    rows, cols = shot.colour.shape[:2]
    if rows < size or cols < size:
        raise ReferenceRejected("picture too small", f"{shot.name}: a {size}x{size} reference does not fit in the "
                                                     f"{cols}x{rows} picture")
    to_colour = None
    if shot.capture is not None:
        to_colour = registered_to_colour(shot.capture.colour, shot.colour, tag.centre, config.match_radius_px)
        if to_colour is None:
            log.warning("%s: the registered image does not match the colour image; colour only", shot.name)
    # centred on the tag, as the thesis's references are; moved towards where the object reaches
    # the edge, for a long object that reaches farther than half the reference from its tag
    origin = np.clip(np.round(tag.centre).astype(int) - size // 2, 0, [cols - size, rows - size])
    for attempt in range(config.moves + 1):
        x0, y0 = (int(v) for v in origin)
        crop = np.ascontiguousarray(shot.colour[y0:y0 + size, x0:x0 + size])
        corners = tag.corners - [x0, y0]
        quad = _tag_quad(corners, size)
        to_crop = None if to_colour is None else np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]]) @ to_colour
        mask, seeded, view = _segment(crop, quad, shot.capture, to_crop, config)
        if mask.sum() < 1.25 * quad.sum():
            raise ReferenceRejected("no object", f"{shot.name}: nothing but tag {tag.tag_id} stands out: is the "
                                                 f"object in the picture, and does it differ from what it lies on?")
        # GrabCut may stop short of the border on an object that goes on across it: what stands out
        # (the seed joined to the tag) tells
        reaches, move = _move_to_hold(mask | seeded, config.border_px)
        moved = np.clip(origin + move, 0, [cols - size, rows - size])
        if not reaches:
            break
        if attempt == config.moves or (moved == origin).all():
            raise ReferenceRejected("cut by the frame", f"{shot.name}: the object does not fit a {size}x{size} "
                                                        f"reference, or reaches the picture's edge, or something "
                                                        f"touches it: photograph it from farther away, in the middle")
        origin = moved
    mask = mask.astype(np.uint8) * 255
    image = np.where(mask[..., None] > 0, crop, 0).astype(np.uint8)
    return MadeReference(image, mask, crop, tag.tag_id, corners, mask_properties(mask).centre, view, (x0, y0))


def _tag_quad(corners: np.ndarray, size: int) -> np.ndarray:
    """The printed tag's square, its white margin included (uint8 0/1)."""
    quad = np.zeros((size, size), np.uint8)
    centre = corners.mean(axis=0)
    # the detector's corners are the black border's; the printed white margin around it (one cell
    # of tag36h11's ten) belongs to the object too, and keeps the tag detectable in the reference
    cv2.fillConvexPoly(quad, np.round(centre + (corners - centre) * _WITH_MARGIN).astype(np.int32), 1)
    return quad


def _move_to_hold(mask: np.ndarray, margin: int) -> tuple[bool, np.ndarray]:
    """Whether the mask reaches an edge of its crop (its certain-background border, or ``_TOUCH_PX``
    inside it), and the move (dx, dy) of the crop that holds it whole if it can: as far towards an edge
    it reaches as keeps its far side inside (0 on an axis it reaches at both ends, or neither)."""
    size = mask.shape[0]
    touching = lambda part: part.sum() > 0.5 * np.sqrt(mask.sum())    # noqa: E731 - more than a stray pixel
    near, far = slice(0, margin + _TOUCH_PX), slice(size - margin - _TOUCH_PX, size)
    ys, xs = np.nonzero(mask)
    keep = margin + _TOUCH_PX + 2                       # px kept free inside the border on the far side
    move, reaches = np.zeros(2, int), False
    for axis, (low, high, coords) in enumerate(((mask[:, near], mask[:, far], xs), (mask[near, :], mask[far, :], ys))):
        at_low, at_high = touching(low), touching(high)
        reaches |= at_low or at_high
        if at_high and not at_low:
            move[axis] = max(0, int(coords.min()) - keep)
        elif at_low and not at_high:
            move[axis] = -max(0, size - 1 - keep - int(coords.max()))
    return reaches, move


def _segment(work: np.ndarray, quad: np.ndarray, capture: RGBDCapture | None, to_work: np.ndarray | None,
             config: ReferenceConfig) -> tuple[np.ndarray, np.ndarray, str]:
    """The object's mask (bool) in the crop, joined to the tag; the seed's region joined to the tag
    (what stands out in colour or depth, bool); and the view that guided it."""
    shape = work.shape[:2]
    border = _border(shape, config.border_px)
    seed = _stands_out_in_colour(work, border, config.colour_distance)
    view, certain = "colour only", quad > 0
    if capture is not None and to_work is not None:
        depth_seed, core, view = _depth_seed(capture, to_work, quad, shape, config)
        seed |= depth_seed
        certain |= _component_of(core | (quad > 0), quad)
    labels = np.full(shape, cv2.GC_PR_BGD, np.uint8)
    labels[_component_of(seed | (quad > 0), quad)] = cv2.GC_PR_FGD
    labels[certain] = cv2.GC_FGD
    labels[border] = cv2.GC_BGD
    # GrabCut's k-means draws from OpenCV's process-wide RNG: seeded, the same shot gives the same
    # mask whatever ran before (the RNG is left seeded)
    cv2.setRNGSeed(0)
    cv2.grabCut(work, labels, None, np.zeros((1, 65)), np.zeros((1, 65)), config.iterations, cv2.GC_INIT_WITH_MASK)
    mask = np.isin(labels, (cv2.GC_FGD, cv2.GC_PR_FGD))
    if view == "top-down" and config.seed_margin_px > 0:
        # GrabCut fills what an object encloses (a pair of scissors' handles); what neither stands out
        # in colour nor in depth there is the mat seen through
        near_seed = cv2.dilate(seed.astype(np.uint8), np.ones((2 * config.seed_margin_px + 1,) * 2, np.uint8)) > 0
        mask &= near_seed | (quad > 0)
    mask = _component_of(mask, quad)
    if config.hole_distance > 0:
        mask &= ~_enclosed_background(work, border, mask, certain, config.hole_distance)
    return _component_of(mask, quad), _component_of(seed | (quad > 0), quad), view


def _enclosed_background(work: np.ndarray, border: np.ndarray, mask: np.ndarray, keep: np.ndarray,
                         distance: float) -> np.ndarray:
    """The regions inside ``mask`` that are what it lies on, seen through: within ``distance``
    (squared Mahalanobis, Lab) of the border's colours, not in ``keep``, and inside the mask's outline.
    GrabCut fills such holes (a pair of scissors' handles) for the smoothness of its cut."""
    lab = cv2.cvtColor(work, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float64)
    mean, inverse = _border_model(lab[border.ravel()])
    like = (_mahalanobis(lab, mean, inverse).reshape(mask.shape) < distance) & mask & ~keep
    like = cv2.morphologyEx(like.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(like, connectivity=4)
    out = np.zeros(mask.shape, bool)
    ring = np.ones((5, 5), np.uint8)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = cv2.drawContours(np.zeros(mask.shape, np.uint8), contours, -1, 1, -1) > 0     # holes filled
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < 20:
            continue
        region = labels == i
        around = (cv2.dilate(region.astype(np.uint8), ring) > 0) & ~region
        if outline[around].mean() >= 0.9:     # inside the object's outline (a hole GrabCut partly opened)
            out |= region
    return out


def reference_from_files(image_path: str | Path, mask_path: str | Path, detector: TagDetector, *,
                         tag_id: int | None = None, mirrored: bool = True) -> MadeReference:
    """A reference made by hand (an image and its mask, as the thesis's were in GIMP), read as a
    :class:`MadeReference` to be written by :func:`add_to_objects`.

    Raises
    ------
    ReferenceRejected
        The image shows no tag, or several (and ``tag_id`` names none of them), or the mask does
        not cover the tag.
    CaptureError
        The mask's size is not the image's.
    UnreadableImageError
        A file that cannot be read or decoded.
    """
    image = read_image(image_path, mirrored=mirrored)
    mask = np.where(read_image(mask_path, grayscale=True, mirrored=mirrored) > thesis.MASK_THRESHOLD, 255, 0)
    if mask.shape != image.shape[:2]:
        raise CaptureError(f"{mask_path}: a mask of {mask.shape[1]}x{mask.shape[0]} px for an image of "
                           f"{image.shape[1]}x{image.shape[0]}")
    tag = _the_tag(detector, image, tag_id, str(image_path))
    mask = mask.astype(np.uint8)
    quad = np.zeros(mask.shape, np.uint8)
    cv2.fillConvexPoly(quad, np.round(tag.corners).astype(np.int32), 1)
    if (mask[quad > 0] > 0).mean() < 0.95:
        raise ReferenceRejected("tag outside the mask", f"{mask_path}: the mask does not cover tag {tag.tag_id} "
                                                        f"(the reference's background is blacked out, and "
                                                        f"the tag with it): the tag belongs to the object")
    return MadeReference(np.where(mask[..., None] > 0, image, 0).astype(np.uint8), mask, image, tag.tag_id,
                         tag.corners, mask_properties(mask).centre, "by hand", (0, 0))


def compare_to_reference(made_corners: np.ndarray, made_mask: np.ndarray, made_centre: np.ndarray,
                         other_corners: np.ndarray, other_mask: np.ndarray, other_centre: np.ndarray) -> dict:
    """A made reference against another of the same object (e.g. the author's hand-made one).

    The made mask is warped onto the other by the homography of the two tags' corners (hand-cut
    crops differ in place and size). Returns ``iou`` (of the 0/255 masks, thresholded at 127) and
    ``centre_px`` (the distance of the warped centre from ``other_centre``, px of the other image).
    """
    H = fit_homography(np.asarray(made_corners, np.float64), np.asarray(other_corners, np.float64))
    rows, cols = other_mask.shape[:2]
    warped = cv2.warpPerspective(made_mask, H, (cols, rows)) > 127
    other = other_mask > 127
    union = (warped | other).sum()
    centre = cv2.perspectiveTransform(np.asarray(made_centre, np.float64).reshape(1, 1, 2), H).reshape(2)
    return {"iou": float((warped & other).sum() / union) if union else 0.0,
            "centre_px": float(np.linalg.norm(centre - np.asarray(other_centre, np.float64)))}


def draw_reference(made: MadeReference) -> np.ndarray:
    """The crop with the made mask's outline (green), the tag (blue) and the centre (red), unmirrored."""
    out = made.crop.copy()
    contours, _ = cv2.findContours(made.mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(out, contours, -1, (0, 255, 0), 2)
    cv2.polylines(out, [np.round(made.tag_corners).astype(np.int32)], True, (255, 0, 0), 2)
    cv2.circle(out, tuple(int(round(v)) for v in made.centre), 5, (0, 0, 255), -1)
    cv2.putText(out, f"tag {made.tag_id}, {made.view}", (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 2)
    return out


def check_can_add(folder: str | Path, tag_id: int, *, replace: bool = False) -> list[ObjectRecord]:
    """The records of ``folder``'s ``objects.db`` (none when there is none yet), checked for ``tag_id``.

    Raises
    ------
    ObjectsDatabaseError
        The db cannot be read, or lists ``tag_id`` already (unless ``replace``).
    """
    db = Path(folder) / "objects.db"
    records = read_objects_db(db) if db.exists() else []
    if any(r.tag_id == tag_id for r in records) and not replace:
        raise ObjectsDatabaseError(f"{db}: tag {tag_id} is there already; --replace to make it again")
    return records


def add_to_objects(folder: str | Path, made: MadeReference, detector: TagDetector, *,
                   replace: bool = False) -> ObjectRecord:
    """Write ``made`` into an objects folder: ``<tag>.jpg``, ``<tag>_mask.jpg`` (mirrored) and its
    ``objects.db`` line, in the thesis's format; all three or none (the images it replaces are
    put back when the db cannot be written).

    The record's corners are detected in the reference image as written (read back from its JPEG),
    as the thesis's are; its centre is the mask's centre of mass.

    Raises
    ------
    ObjectsDatabaseError
        The tag is in ``objects.db`` already (unless ``replace``), the db cannot be read, or the tag
        is not found again in the written image.
    """
    folder = Path(folder)
    records = check_can_add(folder, made.tag_id, replace=replace)
    staging = folder / f".{made.tag_id}.staging"
    staging.mkdir(parents=True, exist_ok=True)
    try:
        new = save_reference_object(staging, made.tag_id, made.image, made.mask)
        record = record_from_reference(made.tag_id, read_image(new[0], mirrored=True), made.mask, detector,
                                       path=f"{made.tag_id}.jpg")
        finals = [folder / path.name for path in new]
        for final in finals:                    # the images replaced, kept until the db is written
            if final.exists():
                final.replace(staging / f"old-{final.name}")
        for path, final in zip(new, finals):
            path.replace(final)
        try:
            kept = [r for r in records if r.tag_id != made.tag_id] + [record]
            write_text_atomically(folder / "objects.db", "".join(format_objects_line(r) + "\n" for r in kept))
        except BaseException:
            for final in finals:
                old = staging / f"old-{final.name}"
                final.unlink(missing_ok=True)
                if old.exists():
                    old.replace(final)
            raise
    finally:
        for leftover in staging.glob("*"):
            leftover.unlink()
        staging.rmdir()
    return record
