"""The object of an RGB-D capture found without its tag: the table plane, and the region that stands
out of the table around it in depth or in colour (:func:`segment_by_depth`).

Arrays and coordinates are in the unmirrored capture frame (:mod:`handoverlib.rgbd.capture`), depth in mm.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handoverlib.config import Validated, bounded
from handoverlib.errors import CaptureError, SettingsError
from handoverlib.frames.objects import largest_contour


@dataclass(frozen=True)
class SegmentationConfig(Validated):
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
        only).
    background_px : int
        Side of that median's window, px: wider than the objects' parts, narrower than the
        light's patches.
    weak_contrast : float
        Hysteresis of the colour test: pixels that differ by more than this (grey levels, less
        than ``colour_contrast``) count too when they are connected to the object's region or to
        a pixel over ``colour_contrast`` (a glass's faint body joins its rim and glints). 0
        turns it off. Chosen on the twin: see :func:`segment_by_depth`.
    grow_px : int
        How far beyond the convex hull of the depth's region the contrasting colour may grow
        the object, px.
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

    min_height_mm: float = bounded(6.0, min=0, max=2000)
    max_height_mm: float = bounded(400.0, above=0, max=5000)
    plane_tol_mm: float = bounded(12.0, above=0, max=500)
    holes_as_object: bool = True
    hole_density: float = bounded(0.5, min=0, max=1)
    hole_window: int = bounded(7, min=1, max=201)
    min_area_px: int = bounded(40, min=1, max=10 ** 7)
    colour_contrast: float = bounded(28.0, min=0, max=255)
    weak_contrast: float = bounded(10.0, min=0, max=255)
    background_px: int = bounded(81, min=3, max=2001)
    grow_px: int = bounded(40, min=0, max=2000)
    glass_by_colour: bool = True
    fill: bool = True
    relief_mm: float = bounded(1.5, min=0, max=1000)
    relief_support: float = bounded(0.3, min=0, max=1)
    opaque_share: float = bounded(0.5, min=0, max=1)
    step_mm: float = bounded(6.0, min=0, max=1000)
    step_band_px: int = bounded(6, min=1, max=100)
    glass_holes: float = bounded(0.02, min=0, max=1)
    glass_holes_max: float = bounded(0.5, min=0, max=1)
    surrounded: float = bounded(0.75, min=0, max=1)

    def check(self) -> None:
        if self.min_height_mm >= self.max_height_mm:
            raise SettingsError(f"min_height_mm ({self.min_height_mm}) must be below max_height_mm "
                                f"({self.max_height_mm})")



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


def _standing_out(candidate: np.ndarray, depth: np.ndarray, plane: np.ndarray, config: SegmentationConfig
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


def raised_above_table(depth: np.ndarray, config: SegmentationConfig = SegmentationConfig(),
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


def _depth_candidate(depth: np.ndarray, config: SegmentationConfig, holes: bool | None = None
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


def other_objects(depth: np.ndarray, mask: np.ndarray, config: SegmentationConfig = SegmentationConfig(), *,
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


def _hysteresis(difference: np.ndarray, strong: np.ndarray, config: SegmentationConfig, where: np.ndarray) -> np.ndarray:
    """The pixels of ``where`` whose colour ``difference`` exceeds ``config.weak_contrast`` in a
    region connected to ``strong`` (``strong`` itself where the hysteresis is off)."""
    if not 0 < config.weak_contrast < config.colour_contrast:
        return strong
    return strong | connected_to((difference > config.weak_contrast) & where, strong)


def segment_by_depth(depth: np.ndarray, config: SegmentationConfig = SegmentationConfig(), *,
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
    the table's edge is larger still. ``step_mm`` is the 6 mm an object must stand above the
    table; ``glass_holes`` lies under the twin's glass regions (4-25 % without a reading) and over
    the real drift's (none). How well it finds the thesis's real shots and the twin's captures
    (``tools/segmentation_iou.py``) is in the research log.

    Colour counts by hysteresis (``weak_contrast``): a pixel over 10 levels joins when it is
    connected to the region or to a pixel over ``colour_contrast``, so a faint glass's body joins
    its rim. Chosen on in-memory renders of the twin's rig with seeds the study does not use
    (IoU with the true silhouettes; the research log has the values tried).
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


