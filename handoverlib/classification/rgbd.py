"""RGB-D captures and the network's R,G,Depth input (thesis section 3.4, Fig 3.9).

Conventions
-----------
* A capture is a Kinect v2 shot: registered colour ``<k>.jpg`` (512x424, BGR) and raw depth
  ``depth/<k>`` (little-endian float32, 512x424, millimetres, 0 = no reading). Both are stored
  **mirrored**; the readers here flip them, so every array and coordinate in this module is in the
  unmirrored frame, px, x to the right, y down (the frame of :mod:`handoverlib.frames.tags` and
  ``objects.db``).
* An RG-D image is ``uint8`` in OpenCV channel order with channel 0 (where blue was) replaced by
  the normalised depth: ``[..., 0]`` depth, ``[..., 1]`` green, ``[..., 2]`` red. That is the
  layout of the thesis's prepared images (``thesis-data/test-images-sample``) as ``cv2.imread``
  returns them.
* Depth normalisation ``"max"`` is the author's code (``cv2.normalize(depth, NORM_INF)``, then
  x255): depth divided by the largest depth of the whole capture, so nearer is darker and a
  no-reading pixel stays 0 (black). ``"table"`` is a local alternative with far more grey levels
  on the object: see :func:`normalise_depth`.
* Prepared thesis images are 227x227 crops of the capture at its native scale (the author cropped
  227 px around the object, no resizing). By the author's code (``cv2.imread`` of the mirrored
  registered capture, no flip, ``cv2.imwrite``) they are stored **mirrored**; their content (new
  objects without tags or text) cannot confirm it, whereas the registered captures can: their tags
  decode only after flipping (0 of 27 as stored, 20 of 27 flipped, 23 with 2x upsampling).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import pandas as pd

from handoverlib.errors import CaptureError
from handoverlib.frames.geometry import fit_homography
from handoverlib.imageio import read_bounded, read_image
from handoverlib.frames.objects import ReferenceObject, largest_contour
from handoverlib.frames.tags import TagDetector

log = logging.getLogger(__name__)

DEPTH_SHAPE: tuple[int, int] = (424, 512)     # rows, cols of a Kinect v2 depth frame
PREPARED_SIZE = 227                           # AlexNet input side, px
DepthNorm = Literal["max", "table"]
LABEL_COLUMNS = ("image", "object", "object_id", "class")


# ----------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class RGBDCapture:
    """One RGB-D photograph, as read from disk (:func:`read_capture`), in the unmirrored frame.

    Attributes
    ----------
    colour : ndarray, shape (424, 512, 3), uint8
        Registered colour, BGR.
    depth : ndarray, shape (424, 512), float32
        Depth in mm, 0 where the sensor had no reading.
    name : str
        Identifier, e.g. ``"hammer/3"``.
    """

    colour: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    name: str = ""


def read_depth(path: str | Path, shape: tuple[int, int] = DEPTH_SHAPE, *,
               mirrored: bool = True) -> np.ndarray:
    """Read a raw Kinect depth file: little-endian float32, ``shape`` (rows, cols), mm.

    Parameters
    ----------
    path : path-like
        The raw file (no header).
    shape : (int, int)
        Rows and columns; the file must hold exactly ``rows * cols * 4`` bytes.
    mirrored : bool
        The file is mirrored (every Kinect depth file is): return it flipped horizontally.

    Raises
    ------
    CaptureError
        Missing file, or a byte size other than the expected one (both sizes are named).
    """
    path = Path(path)
    expected = int(np.prod(shape)) * 4
    data = read_bounded(path, expected, error=CaptureError)      # a regular file, never more than one depth frame
    if len(data) != expected:
        raise CaptureError(f"{path}: depth file of {len(data)} bytes, expected {expected} "
                           f"({shape[1]}x{shape[0]} float32)")
    depth = np.frombuffer(data, "<f4").reshape(shape).astype(np.float32)
    depth = np.where(np.isfinite(depth), depth, 0).astype(np.float32)
    return np.ascontiguousarray(depth[:, ::-1]) if mirrored else depth


def read_capture(colour_path: str | Path, depth_path: str | Path, *, name: str | None = None,
                 mirrored: bool = True) -> RGBDCapture:
    """Read a registered colour image and its depth file into a :class:`RGBDCapture` (unmirrored).

    Raises
    ------
    CaptureError
        A colour image whose size is not the depth's, or a bad depth file.
    UnreadableImageError
        A missing or undecodable colour image.
    """
    colour = read_image(colour_path, mirrored=mirrored)
    depth = read_depth(depth_path, mirrored=mirrored)
    if colour.shape[:2] != depth.shape:
        raise CaptureError(f"{colour_path}: colour of {colour.shape[1]}x{colour.shape[0]} px, "
                           f"expected {depth.shape[1]}x{depth.shape[0]} (the depth frame)")
    if name is None:
        name = f"{Path(colour_path).parent.parent.name}/{Path(colour_path).stem}"
    return RGBDCapture(colour, depth, name)


# ----------------------------------------------------------------------------- locating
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


@dataclass(frozen=True)
class DepthSegmentation:
    """Settings of the depth fallback (mm and px).

    Attributes
    ----------
    min_height_mm, max_height_mm : float
        A valid pixel is object when it stands this far above the fitted table plane.
    plane_tol_mm : float
        Residual within which a pixel counts as table when fitting the plane.
    holes_as_object : bool
        Also take dense no-reading regions on the table as object (glass returns almost no depth).
    hole_density : float
        Fraction of no-reading pixels in a ``hole_window`` square above which a region is a hole
        (isolated dropouts and the missing edge pixels stay below it).
    hole_window : int
        Side of that square, px.
    min_area_px : int
        Smallest region accepted as an object.
    colour_contrast : float
        Also take as object the pixels whose colour differs by more than this (grey levels, any
        channel) from the local background, a median of the colour over ``background_px``
        (glass and thin tools barely stand out of the table in depth; the median keeps the
        straight edges of sunlit and shadow bands, so they do not count). 0 turns it off (depth
        only, the package before issue 16).
    background_px : int
        Side of that median's window, px: wider than the objects' parts, narrower than the
        light's patches.
    weak_contrast : float
        Hysteresis of the colour test: pixels that differ by more than this (grey levels, less
        than ``colour_contrast``) count too when they are connected to the object's region or to
        a pixel over ``colour_contrast`` (a glass's faint body joins its rim and glints). 0
        turns it off (the package before it was added). Chosen on the twin: see
        :func:`segment_by_depth`.
    grow_px : int
        How far beyond the convex hull of the depth's region the contrasting colour may grow
        the object, px (was ``background_px // 4``, 20 px, before the hysteresis).
    glass_by_colour : bool
        When nothing stands out in depth at all, not even a little, take the contrasting colour
        region nearest the middle (hysteresis included) as the object: a glass whose readings
        all lie on the table behind it. False: no object found then (the package before).
    fill : bool
        Fill the holes of a region that is not opaque (a glass seen by its rim); an opaque
        object's holes (a pair of scissors' handles) stay open.
    relief_mm : float
        Readings less than this high above the table (mm, a 5 px median of the height) lie flat
        on it. Colour that contrasts on flat readings belongs to the scene (the object's cast
        shadow, a stain, the paper's edge), not to a solid object: it neither picks a thin
        object's region nor grows an opaque one. 0 turns the test off (colour alone decides, as
        before the test was added).
    relief_support : float
        A region found by colour alone (an object too thin to stand out in depth) needs at least
        this share of its pixels raised above ``relief_mm``.
    opaque_share : float
        A depth region with at least this share of raised readings is opaque, and is not grown
        over flat readings. A glass is seen through to the table: its readings are flat, so its
        region grows over them.
    step_mm : float
        A depth region is an object when the readings just inside its outline stand this much
        above those just outside it, or when it is seen through (``glass_holes``), and the
        table surrounds it (``surrounded``); of those, the one nearest the middle by its size
        is taken, and a region that encloses another gives way to it (:func:`segment_by_depth`).
        0: the largest region, whatever it is (the package before; on the thesis's real Kinect
        shots that was the drift of a dark mat's readings or a person's arm, IoU 0 with the
        object).
    step_band_px : int
        Width of the bands just inside and just outside a region's outline that ``step_mm``
        compares, px (at least 1).
    glass_holes, glass_holes_max : float
        A region with this share of its pixels without a reading, from ``glass_holes`` to
        ``glass_holes_max``, is seen through (a glass: the twin's leave 4-25 % without a
        reading) and counts without standing out; more is a patch of no readings (a dark spot).
    surrounded : float
        The share of the readings just outside a region that must lie on the table (within
        ``plane_tol_mm``) for it to be an object lying on it.
    """

    min_height_mm: float = 6.0
    max_height_mm: float = 400.0
    plane_tol_mm: float = 12.0
    holes_as_object: bool = True
    hole_density: float = 0.5
    hole_window: int = 7
    min_area_px: int = 40
    colour_contrast: float = 28.0
    weak_contrast: float = 10.0
    background_px: int = 81
    grow_px: int = 40
    glass_by_colour: bool = True
    fill: bool = True
    relief_mm: float = 1.5
    relief_support: float = 0.3
    opaque_share: float = 0.5
    step_mm: float = 6.0
    step_band_px: int = 6
    glass_holes: float = 0.02
    glass_holes_max: float = 0.5
    surrounded: float = 0.75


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


def table_plane(depth: np.ndarray, tol_mm: float = 12.0, iterations: int = 3,
                step: int = 4, quadratic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Fit the table as a plane ``z = a x + b y + c`` (mm) under the middle of the picture.

    Starts from the median depth of the central half of the frame (the object lies on the
    table in the middle of every capture; the floor around it would win a histogram) and refits by least squares to the pixels
    within ``tol_mm`` of the plane, on every ``step``-th pixel; ``quadratic`` fits a second-order
    surface instead (for warped tables). Returns the plane's depth at every
    pixel and the table mask (valid pixels within ``tol_mm``).
    """
    rows, cols = depth.shape
    yy, xx = np.mgrid[0:rows:step, 0:cols:step]
    z = depth[::step, ::step]
    valid = z > 0
    if valid.sum() < 10:
        raise CaptureError("no depth readings to fit a table plane to")
    centre = np.zeros_like(valid)
    centre[z.shape[0] // 4:3 * z.shape[0] // 4, z.shape[1] // 4:3 * z.shape[1] // 4] = True
    level = float(np.median(z[valid & centre] if (valid & centre).any() else z[valid]))
    inliers = valid & (np.abs(z - level) < 3 * tol_mm)
    def terms(x, y):
        x, y = x / cols - 0.5, y / rows - 0.5
        return [np.ones_like(x), x, y] + ([x * x, x * y, y * y] if quadratic else [])

    for _ in range(iterations):
        A = np.column_stack([t[inliers] for t in terms(xx.astype(np.float64), yy.astype(np.float64))])
        coef, *_ = np.linalg.lstsq(A, z[inliers], rcond=None)
        fit = sum(c * t for c, t in zip(coef, terms(xx.astype(np.float64), yy.astype(np.float64))))
        inliers = valid & (np.abs(z - fit) < tol_mm)
    Y, X = np.mgrid[0:rows, 0:cols].astype(np.float64)
    plane = sum(c * t for c, t in zip(coef, terms(X, Y))).astype(np.float32)
    table = (depth > 0) & (np.abs(depth - plane) < tol_mm)
    return plane, table


def _table_area(table: np.ndarray) -> np.ndarray:
    """The convex hull of the largest table region: where holes may belong to an object."""
    contour = largest_contour(table.astype(np.uint8) * 255)
    area = np.zeros(table.shape, np.uint8)
    if contour is not None:
        cv2.fillPoly(area, [cv2.convexHull(contour)], 255)
    return area > 0


def colour_contrast(colour: np.ndarray, window: int = 81) -> np.ndarray:
    """Largest per-channel difference (grey levels) of every pixel from its local background.

    The background is the median of the colour over a ``window`` px square, computed at a
    quarter of the resolution: parts narrower than half the window vanish from it, while the
    straight edge of a sunlit band or a shadow survives a median, so such edges score ~0.
    """
    rows, cols = colour.shape[:2]
    small = cv2.resize(colour, (cols // 4, rows // 4), interpolation=cv2.INTER_AREA)
    k = max(3, (window // 4) | 1)
    background = cv2.resize(cv2.medianBlur(small, k), (cols, rows), interpolation=cv2.INTER_LINEAR)
    return np.abs(colour.astype(np.int16) - background.astype(np.int16)).max(axis=2).astype(np.float32)


def connected_to(weak: np.ndarray, strong: np.ndarray) -> np.ndarray:
    """The pixels of ``weak`` (bool) in an 8-connected region of it that holds a pixel of
    ``strong`` (bool): the second threshold of a hysteresis."""
    n, labels = cv2.connectedComponents(weak.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[strong & weak])] = True
    keep[0] = False
    return keep[labels]


def _filled(mask: np.ndarray) -> np.ndarray:
    """``mask`` (0/1 uint8) with the holes of its regions filled."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros_like(mask)
    cv2.drawContours(out, contours, -1, 1, cv2.FILLED)
    return out


def _largest(mask: np.ndarray, min_area: int) -> np.ndarray:
    """The largest 8-connected region of a 0/1 ``mask`` (bool), empty when under ``min_area``."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n < 2:
        return np.zeros(mask.shape, bool)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < min_area:
        return np.zeros(mask.shape, bool)
    return labels == best


def _standing_out(candidate: np.ndarray, depth: np.ndarray, plane: np.ndarray, config: DepthSegmentation
                  ) -> np.ndarray:
    """The regions of ``candidate`` (0/1) that are objects lying on the table, bool (empty when
    none).

    A region of ``min_area_px`` or more is one when the table surrounds it (``surrounded`` of
    the readings just outside its outline lie within ``plane_tol_mm`` of the table: a person
    reaching in over the table's edge is not) and it stands out of it: the median height of the
    readings just inside its outline (``step_band_px``) at least ``step_mm`` above that of the
    readings just outside, or, seen through like a glass, between ``glass_holes`` and
    ``glass_holes_max`` of it without a reading. A Kinect's broad misreadings of a flat surface
    (a plane fitted across a warped board, a dark mat read deeper than its printed border) cross
    the plane gradually and do not stand out; nor does a patch of no readings alone (a dark
    spot). A region that encloses another one with readings (in a hole of its outline: a mat's
    raised border, a tray's rim) is what the object lies in, and gives way to it; the opening of
    a curved object does not enclose.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats(candidate.astype(np.uint8), connectivity=8)
    valid = depth > 0
    height = np.where(valid, plane - depth, 0).astype(np.float32)
    rows, cols = depth.shape
    band = max(1, config.step_band_px)
    kernel = np.ones((2 * band + 1,) * 2, np.uint8)
    kept, read = [], np.zeros(n)
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if area < config.min_area_px:
            continue
        x0, y0, x1, y1 = max(0, x - band - 1), max(0, y - band - 1), min(cols, x + w + band + 1), min(rows, y + h + band + 1)
        inside = (labels[y0:y1, x0:x1] == i).astype(np.uint8)
        window_valid, window_height = valid[y0:y1, x0:x1], height[y0:y1, x0:x1]
        rim_in = (inside > 0) & ~(cv2.erode(inside, kernel) > 0) & window_valid
        rim_out = (cv2.dilate(inside, kernel) > 0) & ~(candidate[y0:y1, x0:x1] > 0) & window_valid
        if not rim_out.any():
            continue
        heights_around = window_height[rim_out]
        if np.mean(np.abs(heights_around) <= config.plane_tol_mm) < config.surrounded:
            continue                                        # not lying on the table
        read[i] = window_valid[inside > 0].mean()
        seen_through = config.glass_holes <= 1 - read[i] <= config.glass_holes_max
        if seen_through or (rim_in.any() and
                            np.median(window_height[rim_in]) - np.median(heights_around) >= config.step_mm):
            kept.append(i)
    is_kept = np.zeros(n, bool)
    is_kept[kept] = True
    objects = []
    for i in kept:
        x, y, w, h, _ = stats[i]
        box = labels[y:y + h, x:x + w]
        inside = (box == i).astype(np.uint8)
        enclosed = np.bincount(box[(_filled(inside) > 0) & (inside == 0)], minlength=n)
        held = is_kept & (enclosed >= 0.9 * stats[:, cv2.CC_STAT_AREA]) & (read >= 0.5)
        held[i] = False
        if not held.any():
            objects.append(i)
    return np.isin(labels, objects)


def _central(mask: np.ndarray, min_area: int, max_area: int, support: np.ndarray | None = None,
             min_support: float = 0.0) -> np.ndarray:
    """The region of a 0/1 ``mask`` that is large and near the image centre (by ``sqrt(area)``
    over one plus its distance to the centre in units of 50 px), of ``min_area`` to ``max_area``
    px (larger is the background itself) and, given ``support`` (bool, per pixel), with at least
    ``min_support`` of its pixels in it; empty when there is none."""
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n < 2:
        return np.zeros(mask.shape, bool)
    areas = stats[1:, cv2.CC_STAT_AREA].astype(np.float64)
    distance = np.linalg.norm(centroids[1:] - np.array(mask.shape[::-1]) / 2, axis=1)
    eligible = (areas >= min_area) & (areas <= max_area)
    if support is not None:
        supported = np.bincount(labels.ravel(), weights=support.ravel().astype(np.float64), minlength=n)[1:]
        eligible &= supported >= min_support * areas
    score = np.where(eligible, np.sqrt(areas) / (1 + distance / 50), -1)
    best = int(np.argmax(score))
    return labels == best + 1 if score[best] > 0 else np.zeros(mask.shape, bool)


def raised_above_table(depth: np.ndarray, config: DepthSegmentation = DepthSegmentation(),
                       plane: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Which readings stand out of the table (``raised``) and which lie on it (``flat``), both
    bool: a 5 px median of the height above :func:`table_plane` (``plane``, when already fitted)
    against ``config.relief_mm`` (the median keeps a 4 mm fork's readings and drops the sensor's
    speckle). No-reading pixels are neither. With ``relief_mm`` 0 (the test off) every pixel is
    raised and none flat."""
    valid = depth > 0
    if config.relief_mm <= 0:
        return np.ones(depth.shape, bool), np.zeros(depth.shape, bool)
    if plane is None:
        plane, _ = table_plane(depth, config.plane_tol_mm)
    height = cv2.medianBlur(np.where(valid, plane - depth, 0).astype(np.float32), 5)
    raised = height > config.relief_mm
    return raised, valid & ~raised


def _cleaned(mask: np.ndarray) -> np.ndarray:
    # close first: the Kinect drops most edge pixels, which would cut thin parts (shafts, tines)
    # into specks that an opening removes; the opening then takes isolated noise away
    mask = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def _depth_candidate(depth: np.ndarray, config: DepthSegmentation, holes: bool | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What stands out of the table in depth (cleaned, 0/1), the table's area (bool) and its
    fitted plane (mm); with ``holes`` (default ``config.holes_as_object``) the dense no-reading
    regions count too."""
    plane, table = table_plane(depth, config.plane_tol_mm)
    height = plane - depth
    valid = depth > 0
    on_table = _table_area(table)
    candidate = valid & (height > config.min_height_mm) & (height < config.max_height_mm)
    if config.holes_as_object if holes is None else holes:
        density = cv2.blur((~valid).astype(np.float32), (config.hole_window,) * 2)
        candidate |= (density > config.hole_density) & on_table
        # the dropouts along an object's outline: several missing readings close together
        candidate |= (cv2.blur((~valid).astype(np.float32), (5, 5)) > 0.15) & on_table
    return _cleaned(candidate), on_table, plane


def other_objects(depth: np.ndarray, mask: np.ndarray, config: DepthSegmentation = DepthSegmentation(), *,
                  colour: np.ndarray | None = None, min_share: float = 0.5, gap_px: int = 40) -> list[int]:
    """Areas (px, largest first) of the things other than the object ``mask`` that stand out of
    the table in depth: regions at least ``min_share`` of the object's area (and 8 x
    ``min_area_px``) lying more than ``gap_px`` from it. Only readings count, not holes (the
    Kinect's holes at a mat's edge or under a glass are not objects), and only regions that are
    objects as :func:`segment_by_depth` judges them (``step_mm``; without the holes, a second
    glass counts only where it stands out); given ``colour``, a region joined to the object by
    a band of contrasting colour (the pieces a thin object breaks into in depth) is the object.
    Any entry: another object in the picture."""
    candidate, on_table, plane = _depth_candidate(depth, config, holes=False)
    if config.step_mm > 0:
        candidate = _standing_out(candidate, depth, plane, config).astype(np.uint8)
    obj = mask > 0
    if colour is not None and config.colour_contrast > 0:
        contrast = (colour_contrast(colour, config.background_px) > config.colour_contrast) & on_table
        _, joined = cv2.connectedComponents((contrast | obj | (candidate > 0)).astype(np.uint8), connectivity=8)
        obj = np.isin(joined, np.unique(joined[obj]))
    near = cv2.dilate(obj.astype(np.uint8), np.ones((2 * gap_px + 1,) * 2, np.uint8)) > 0
    n, labels, stats, _ = cv2.connectedComponentsWithStats(candidate, connectivity=8)
    least = max(min_share * float((mask > 0).sum()), 8 * config.min_area_px)
    out = [int(stats[i, cv2.CC_STAT_AREA]) for i in range(1, n)
           if stats[i, cv2.CC_STAT_AREA] >= least and not near[labels == i].any()]
    return sorted(out, reverse=True)


def _hysteresis(difference: np.ndarray, strong: np.ndarray, config: DepthSegmentation, where: np.ndarray) -> np.ndarray:
    """The pixels of ``where`` whose colour ``difference`` exceeds ``config.weak_contrast`` in a
    region connected to ``strong`` (``strong`` itself where the hysteresis is off)."""
    if not 0 < config.weak_contrast < config.colour_contrast:
        return strong
    return strong | connected_to((difference > config.weak_contrast) & where, strong)


def segment_by_depth(depth: np.ndarray, config: DepthSegmentation = DepthSegmentation(), *,
                     colour: np.ndarray | None = None) -> np.ndarray:
    """0/255 mask of the object lying on the table.

    First from depth: the region nearest the middle, by its size, of those that are objects
    lying on the table's surface (:func:`table_plane`; ``step_mm``, below), with the dense holes
    and edge dropouts the Kinect leaves on and around objects (glass returns almost nothing),
    inside the convex hull of the table. Then, given ``colour``, grown by what differs in colour
    from the local background (:func:`colour_contrast`) within ``grow_px`` of that region's
    convex hull. Colour far from the depth's region (paper corners, a crease, a shadow's edge)
    never counts, unless depth found nothing of the object's size: a fork too
    thin to stand out is then the contrasting region nearest the middle of the picture that
    stands out of the table a little (:func:`raised_above_table`), and if none does, the
    contrasting region nearest the middle (``glass_by_colour``: a glass that reads only the table
    behind it). An opaque region is not grown over readings that lie flat on the table (its cast
    shadow); a glass, seen through, is, and its holes are filled (``fill``).

    The depth's region is the one that is an object lying on the table (``step_mm``): it stands
    out of the readings around it, or is seen through (glass), and the table surrounds it. The
    largest region is not always it on real Kinect shots: a dark mat's readings drift 5-10 mm
    above the table's plane over a broad patch, rising gradually, and a person reaching in over
    the table's edge is larger still. On the thesis's 21 shots whose tag is found, the IoU with
    the tag's silhouette (``tools/segmentation_iou.py --real``) was under 0.08 on every one (one
    rejected); now 13 of the 16 shots of an object on a mat find it (IoU 0.24-0.71, median 0.576
    over the 16), the 5 of a standing object seen from the side are still missed (median 0.407
    over the 21). On the default twin's 216 captures the medians moved 0.744 -> 0.746 (test)
    and 0.827 -> 0.828 (training), the means 0.647 -> 0.655 and 0.737 -> 0.745, and its 2
    rejected captures (two objects) were found. ``step_mm`` is the 6 mm an object must stand
    above the table (4 and 5 mm gave the same real median); ``glass_holes`` lies under the
    twin's glass regions (4-25 % without a reading) and over the real drift's (none).

    Colour counts by hysteresis (``weak_contrast``): a pixel over 10 levels joins when it is
    connected to the region or to a pixel over ``colour_contrast``, so a faint glass's body joins
    its rim. Chosen on in-memory renders of the twin's rig (4 captures per catalogue object, 2
    seeds the study does not use; IoU with the true silhouettes): test objects' mean IoU 0.57 ->
    0.73 and 0.50 -> 0.60 against no hysteresis, growth by 20 px and no fill; 8, 12 and 14 levels
    and 20 px of growth were each worse on one seed or both.
    """
    candidate, on_table, plane = _depth_candidate(depth, config)
    if config.step_mm > 0:
        region = _central(_standing_out(candidate, depth, plane, config), config.min_area_px, candidate.size)
    else:
        region = _largest(candidate, config.min_area_px)
    opaque = True
    if colour is not None and config.colour_contrast > 0:
        seen = cv2.erode(colour.any(axis=2).astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        difference = colour_contrast(colour, config.background_px)
        contrast = (difference > config.colour_contrast) & on_table & seen
        raised, flat = raised_above_table(depth, config, plane)
        if region.sum() < 4 * config.min_area_px:
            # too thin or too flat to stand out in depth: the contrasting region nearest the
            # middle that stands out a little (a shadow's or the paper's edge does not); grown
            # over flat readings too, where a thin object's own readings lie
            found = _central(_cleaned((contrast & ~flat) | region), config.min_area_px, max_area=region.size // 8,
                             support=raised, min_support=config.relief_support)
            if not found.any() and config.glass_by_colour:
                # nothing stands out at all: a glass, seen only by its outline and glints
                found = _central(_cleaned(_hysteresis(difference, contrast, config, on_table & seen) | region),
                                 config.min_area_px, max_area=region.size // 8)
                opaque = not found.any()
            region = found
        elif raised[region].mean() >= config.opaque_share:
            contrast &= ~flat                   # an opaque object: not grown over its cast shadow
        else:
            opaque = False                      # seen through: grown over the flat readings, holes filled
        if region.any():
            weak_where = on_table & seen & (~flat if opaque else True)
            contrast |= _hysteresis(difference, contrast | region, config, weak_where)
            hull = np.zeros(region.shape, np.uint8)
            points = cv2.findNonZero(region.astype(np.uint8))
            cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
            reach = max(3, config.grow_px)
            near = cv2.dilate(hull, np.ones((2 * reach + 1,) * 2, np.uint8)) > 0
            region = _largest(_cleaned(region | (contrast & near)), config.min_area_px)
    if config.fill and not opaque and region.any():
        region = _filled(region.astype(np.uint8)) > 0
    return np.where(region, 255, 0).astype(np.uint8)


def locate_by_depth(capture: RGBDCapture, config: DepthSegmentation = DepthSegmentation()) -> ObjectLocation | None:
    """Locate the object as the region that stands out of the table around it, in depth or in
    colour (:func:`segment_by_depth`); ``None`` if none."""
    mask = segment_by_depth(capture.depth, config, colour=capture.colour)
    if not mask.any():
        return None
    angle, extent = _rect(mask)
    return ObjectLocation(_centroid(mask), "depth", angle, extent, mask)


def locate_in_capture(capture: RGBDCapture, references: Mapping[int, ReferenceObject] | None = None,
                      detector: TagDetector | None = None, *, scales: Sequence[float] = (1, 2),
                      depth_config: DepthSegmentation = DepthSegmentation()) -> ObjectLocation:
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
    depth_config : DepthSegmentation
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


# ----------------------------------------------------------------------------- RG-D images
def normalise_depth(depth: np.ndarray, method: DepthNorm = "max", *, table_mm: float | None = None,
                    near_mm: float = 150.0, far_mm: float = 50.0) -> np.ndarray:
    """Depth (mm) -> ``uint8`` grey, nearer darker; a no-reading pixel (0) is always 0.

    Parameters
    ----------
    depth : ndarray, float
        Depth in mm, 0 = no reading.
    method : {"max", "table"}
        ``"max"``: the thesis code, ``round(255 * depth / depth.max())`` over the array given
        (pass the whole capture to match the thesis; a table ~700 mm away with a far wall at
        ~2400 mm lands near 75, objects only a few grey levels below it).
        ``"table"``: ``[table_mm - near_mm, table_mm + far_mm]`` mapped linearly onto 1..255 and
        clipped, so an object up to ``near_mm`` tall spans most of the range; 0 stays reserved
        for no reading.
    table_mm : float, optional
        Table depth for ``"table"``; default the median of the valid pixels.
    """
    depth = np.asarray(depth, np.float32)
    valid = depth > 0
    if not valid.any():
        return np.zeros(depth.shape, np.uint8)
    if method == "max":
        out = np.rint(255.0 * depth / depth.max())
    elif method == "table":
        table = float(np.median(depth[valid])) if table_mm is None else float(table_mm)
        lo = table - near_mm
        out = np.clip(np.rint(1 + 254 * (depth - lo) / (near_mm + far_mm)), 1, 255)
    else:
        raise ValueError(f"unknown depth normalisation {method!r}: use 'max' or 'table'")
    return np.where(valid, out, 0).astype(np.uint8)


def rgd_full(capture: RGBDCapture, method: DepthNorm = "max", *, centre: Sequence[float] | None = None,
             window: int = PREPARED_SIZE, fill_holes: bool = False, **norm) -> np.ndarray:
    """The whole capture as RG-D: ``uint8`` (rows, cols, 3), channel 0 = normalised depth.

    ``"max"`` normalises over the whole capture (the thesis); ``"table"`` takes the table depth
    as the median over a ``window`` square around ``centre`` (default the image centre).
    ``fill_holes`` inpaints no-reading pixels (Telea, 3 px) instead of leaving them black, which
    the thesis did not do. Extra keywords go to :func:`normalise_depth`.
    """
    depth = capture.depth
    if method == "table" and "table_mm" not in norm:
        rows, cols = depth.shape
        cx, cy = centre if centre is not None else (cols / 2, rows / 2)
        x0, y0 = int(max(cx - window / 2, 0)), int(max(cy - window / 2, 0))
        patch = depth[y0:y0 + window, x0:x0 + window]
        norm["table_mm"] = float(np.median(patch[patch > 0])) if (patch > 0).any() else None
    grey = normalise_depth(depth, method, **norm)
    if fill_holes:
        grey = cv2.inpaint(grey, (depth <= 0).astype(np.uint8), 3, cv2.INPAINT_TELEA)
    out = capture.colour.copy()
    out[..., 0] = grey
    return out


def crop_box(shape: tuple[int, ...], centre: Sequence[float], side: int) -> tuple[int, int]:
    """Top-left ``(x0, y0)`` of a ``side`` square centred on ``centre`` and moved inside the image.

    The window is shifted (not padded) where it would leave the image, so no crop has an empty
    border; the object is then off-centre by the shift.

    Raises
    ------
    CaptureError
        ``side`` is larger than the image.
    """
    rows, cols = shape[:2]
    if side > rows or side > cols:
        raise CaptureError(f"a {side} px crop does not fit a {cols}x{rows} capture")
    x0 = int(np.clip(int(round(centre[0])) - side // 2, 0, cols - side))
    y0 = int(np.clip(int(round(centre[1])) - side // 2, 0, rows - side))
    return x0, y0


def crop_square(image: np.ndarray, centre: Sequence[float], side: int, size: int | None = None) -> np.ndarray:
    """A ``side`` px square around ``centre`` (kept inside the image), resized to ``size`` if given."""
    x0, y0 = crop_box(image.shape, centre, side)
    crop = image[y0:y0 + side, x0:x0 + side]
    if size is not None and size != side:
        crop = cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA if side > size else cv2.INTER_LINEAR)
    return np.ascontiguousarray(crop)


def rgd_image(capture: RGBDCapture, centre: Sequence[float], size: int = PREPARED_SIZE, *,
              crop: int | None = None, method: DepthNorm = "max", fill_holes: bool = False,
              **norm) -> np.ndarray:
    """The prepared network input: an RG-D square around the object, ``uint8`` (size, size, 3).

    Parameters
    ----------
    capture : RGBDCapture
        Unmirrored capture.
    centre : (float, float)
        Object centre, capture px (e.g. :attr:`ObjectLocation.centre`).
    size : int
        Output side, px (227 for AlexNet).
    crop : int, optional
        Side of the square cut from the capture, px; default ``size``: the thesis's native scale
        (0.5 px/mm on the twin, so objects up to ~450 mm long fit). A larger crop is resized.
    method, fill_holes, **norm
        Depth normalisation, see :func:`rgd_full` and :func:`normalise_depth`.
    """
    full = rgd_full(capture, method, centre=centre, window=crop or size, fill_holes=fill_holes, **norm)
    return crop_square(full, centre, crop or size, size)


def rgbd_panels(capture: RGBDCapture, centre: Sequence[float], size: int = PREPARED_SIZE, *,
                crop: int | None = None, method: DepthNorm = "max", **norm
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three panels of Fig 3.9, same crop: colour (BGR), depth (grey ``uint8``), RG-D."""
    rgd = rgd_image(capture, centre, size, crop=crop, method=method, **norm)
    colour = crop_square(capture.colour, centre, crop or size, size)
    return colour, rgd[..., 0].copy(), rgd


# ----------------------------------------------------------------------------- prepared images
def read_prepared(path: str | Path, *, size: int = PREPARED_SIZE, mirrored: bool = True) -> np.ndarray:
    """Read a prepared RG-D image (``uint8`` (size, size, 3), channel 0 = depth, OpenCV order).

    ``mirrored`` (default, as the thesis's prepared images are stored) flips it into the
    unmirrored frame.

    Raises
    ------
    CaptureError
        An image that is not ``size`` x ``size`` with 3 channels.
    """
    image = read_image(path, mirrored=mirrored)
    if image.shape != (size, size, 3):
        raise CaptureError(f"{path}: prepared image of shape {image.shape}, expected ({size}, {size}, 3)")
    return image


def read_prepared_folder(folder: str | Path, *, labels: str = "labels.csv", size: int = PREPARED_SIZE,
                         mirrored: bool = True) -> tuple[pd.DataFrame, np.ndarray]:
    """Read a folder of prepared images and its ``labels.csv`` (image, object, object_id, class).

    Returns the table (file order) and the image stack, ``uint8`` (N, size, size, 3).

    Raises
    ------
    CaptureError
        No labels file, a missing column, or a bad image.
    """
    folder = Path(folder)
    path = folder / labels
    if not path.is_file():
        raise CaptureError(f"{folder}: no {labels}")
    table = pd.read_csv(path)
    missing = [c for c in LABEL_COLUMNS if c not in table.columns]
    if missing:
        raise CaptureError(f"{path}: missing columns {missing}")
    images = np.stack([read_prepared(folder / name, size=size, mirrored=mirrored) for name in table["image"]]) \
        if len(table) else np.zeros((0, size, size, 3), np.uint8)
    return table, images
