"""The object of a prepared RG-D image: what differs from its local background in colour or depth
(:func:`object_mask`), the faint thin lines of a glass's outline (:func:`faint_lines`) and the cloud of
fragments a glass is often found in (:func:`fragment_cloud`).

Units: px of the prepared image (0.5 px/mm at the thesis's camera height) and grey levels of its
depth channel (the thesis's ``max`` normalisation: nearer is darker, 0 = no reading).

Notes
-----
A prepared image is a JPEG, and JPEG does not keep an isolated 0: in the thesis's test images
a no-reading dot (black in colour too) reads 0-78 levels in depth (median 26; the table ~120),
and only 0-98 pixels of an image are exactly 0; on the twin's glass captures the round trip
leaves 0-7 of 160-210 zero pixels at 0 when they are dots and small clumps (large no-reading
areas stay 0). So such dots count as readings far nearer than the table (in ``height_max``, and
in the mask's depth test where they fill a square of ``MaskConfig.depth_opening``: a lone dot
no longer does), and ``holes`` counts only large clumps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from handoverlib.config import Validated, bounded
from handoverlib.errors import SettingsError
from handoverlib.rgbd.segmentation import connected_to

CLOUD_GAP_PX = 8
"""The largest gap (px of the prepared image) between candidate regions that :func:`fragment_cloud`
takes as one object (between runs of :func:`faint_lines`, whose response reaches past a stroke's
ends, gaps up to ``CLOUD_GAP_PX + LINE_LENGTH_PX - 1`` = 16 px are bridged). Chosen on the twin
(default rig) by the descriptor model's mean test accuracy over its 12 test objects (the
profile's 3 folds), as the hysteresis was; the values tried are in the research log
(``docs/research-log.md``)."""

LINE_LENGTH_PX = 9
"""The length (px) along which :func:`faint_lines` averages the fine colour residual."""

LINE_SIGMAS = 4.0
"""How far above the image's typical line response (its median, in robust standard deviations)
:func:`faint_lines` takes a pixel as on a line."""

LINE_MIN_PX = 15
"""The fewest pixels a connected run of :func:`faint_lines` pixels needs to count (a speck of
noise or a single dropout dot does not)."""


def _median_background(channel: np.ndarray, window: int = 41) -> np.ndarray:
    small = cv2.resize(channel, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
    k = max(3, (window // 2) | 1)
    return cv2.resize(cv2.medianBlur(small, k), channel.shape[::-1], interpolation=cv2.INTER_LINEAR)


def backgrounds(image: np.ndarray) -> np.ndarray:
    """The local background of every channel of a prepared image (a median over ~40 px), uint8."""
    return np.dstack([_median_background(np.ascontiguousarray(image[..., c])) for c in range(image.shape[2])])


def _robust_sigma(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation: the standard deviation of the normal part."""
    return float(1.4826 * np.median(np.abs(values - np.median(values))))


def depth_noise(image: np.ndarray, background: np.ndarray) -> float:
    """The depth channel's noise (grey levels): the robust standard deviation (1.4826 x the
    median absolute deviation) of its readings around the local table, ``background``'s."""
    read = image[..., 0] > 0
    if not read.any():
        return 0.0
    return _robust_sigma(image[..., 0].astype(np.float32)[read] - background[..., 0].astype(np.float32)[read])


def colour_noise(image: np.ndarray, background: np.ndarray) -> float:
    """The colour channels' noise (grey levels): the larger robust standard deviation of green
    and red around their local background, ``background``'s (see :func:`depth_noise`)."""
    residual = image[..., 1:].astype(np.float32) - background[..., 1:].astype(np.float32)
    return max(_robust_sigma(r) for r in np.moveaxis(residual, 2, 0))


def colour_difference(image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Per pixel, the larger absolute difference of green and red from their local
    ``background`` (grey levels, int16)."""
    return np.max(np.abs(image[..., 1:].astype(np.int16) - background[..., 1:].astype(np.int16)), axis=2)


@dataclass(frozen=True)
class MaskConfig(Validated):
    """The tests that make a pixel of a prepared image a candidate for the object
    (:func:`object_mask`). Grey levels.

    Attributes
    ----------
    colour_threshold : float
        Green or red this far from the local background (a median over ~40 px): object.
    weak_threshold : float or None
        Green or red this far (or ``weak_sigmas`` times the colour's own noise,
        :func:`colour_noise`, whichever is more) in a region that reaches ``colour_threshold``
        somewhere: object too (hysteresis: a glass's faint outline joins its glints). None: no
        weak pixels.
    weak_sigmas : float
    depth_threshold : float
        Depth this much nearer than the local table (or ``noise_sigmas`` times the channel's own
        noise, :func:`depth_noise`, whichever is more): object, where such pixels fill a square of
        ``depth_opening`` px (a morphological opening of the depth test alone).
    noise_sigmas : float
    depth_opening : int
        The side (px) of that square, odd (an even one would shift the result by a pixel); 1:
        every such pixel (descriptor version 6's test). Most lone nearer pixels are not the
        object: JPEG carries the colour's edges into the depth channel (the prepared image's blue),
        and flying pixels scatter around an edge; the mask's closing would merge them into a blob
        around a thin object (measured in the research log, descriptor version 7).
    """

    colour_threshold: float = bounded(24.0, min=0, max=255)
    weak_threshold: float | None = bounded(12.0, min=0, max=255)
    weak_sigmas: float = bounded(4.0, min=0, max=100)
    depth_threshold: float = bounded(3.0, min=0, max=255)
    noise_sigmas: float = bounded(3.0, min=0, max=100)
    depth_opening: int = bounded(3, min=1, max=99)

    def check(self):
        if isinstance(self.depth_opening, bool) or not isinstance(self.depth_opening, (int, np.integer)) \
                or self.depth_opening < 1 or self.depth_opening % 2 == 0:
            raise SettingsError(f"depth_opening must be an odd int >= 1, not {self.depth_opening!r}")


def candidate_pixels(image: np.ndarray, background: np.ndarray, t: MaskConfig) -> np.ndarray:
    """0/1 ``uint8``: every pixel that may be object (:class:`MaskConfig`), cleaned."""
    depth = image[..., 0]
    contrast = colour_difference(image, background)
    colour = contrast > t.colour_threshold
    if t.weak_threshold is not None:
        weak = contrast > max(t.weak_threshold, t.weak_sigmas * colour_noise(image, background))
        colour |= connected_to(weak, colour)
    table = background[..., 0]
    threshold = max(t.depth_threshold, t.noise_sigmas * depth_noise(image, background))
    nearer = ((table.astype(np.int16) - depth.astype(np.int16)) > threshold) & (depth > 0)
    square = np.ones((t.depth_opening, t.depth_opening), np.uint8)
    nearer = cv2.morphologyEx(nearer.astype(np.uint8), cv2.MORPH_OPEN, square) > 0
    holes = (depth == 0) & (cv2.blur((depth == 0).astype(np.float32), (5, 5)) > 0.15)
    candidate = (colour | nearer | holes).astype(np.uint8)
    candidate = cv2.morphologyEx(candidate, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    return cv2.morphologyEx(candidate, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def _filled(region: np.ndarray) -> np.ndarray:
    """0/1 ``uint8``: ``region`` (bool or 0/1) with its holes filled."""
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    mask = np.zeros(region.shape, np.uint8)
    cv2.drawContours(mask, contours, -1, 1, cv2.FILLED)
    return mask


def central_region(candidate: np.ndarray) -> np.ndarray:
    """0/1 ``uint8``: the region of ``candidate`` nearest the image centre (by its distance to
    it, weighted by its size), its holes filled; all zeros when there is none."""
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(candidate, connectivity=8)
    if n < 2:
        return np.zeros(candidate.shape, np.uint8)
    centre = np.array(candidate.shape[::-1], np.float64) / 2
    distance = np.linalg.norm(centroids[1:] - centre, axis=1)
    best = 1 + int(np.argmax(np.sqrt(stats[1:, cv2.CC_STAT_AREA]) / (1 + distance / 20)))
    return _filled(labels == best)


def object_mask(image: np.ndarray, *, background: np.ndarray | None = None, **thresholds) -> np.ndarray:
    """0/1 ``uint8`` mask of the object in a prepared RG-D image (channel 0 = depth).

    A pixel is object when its colour or depth stands out from the local background (its depth
    in a square of such pixels: :class:`MaskConfig`), or when it has no depth reading next to
    other such pixels. The region nearest the image centre (by its distance to it, weighted by its
    size) is kept and its holes filled. All zeros when nothing stands out.

    Parameters
    ----------
    image : ndarray, uint8 (H, W, 3)
    background : ndarray, optional
        The image's :func:`backgrounds`, when already computed.
    **thresholds
        Fields of :class:`MaskConfig` that differ from its defaults.

    Returns
    -------
    ndarray, uint8 (H, W)
        1 on the object.

    Notes
    -----
    The hysteresis was chosen on the twin (default rig) by the descriptor model's test
    accuracy over its 12 test objects, 6 captures each: 0.90 without, 0.94 with weak pixels
    from 12 levels (10: 0.93, 14: 0.90).
    """
    background = backgrounds(image) if background is None else background
    return central_region(candidate_pixels(image, background, MaskConfig(**thresholds)))


def _check_rgbd(image) -> None:
    """Raise ValueError unless ``image`` is a ``uint8`` (H, W, 3) array."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        shape = getattr(image, "shape", None)
        raise ValueError(f"expected a uint8 RG-D image (H, W, 3), got {getattr(image, 'dtype', type(image).__name__)} "
                         f"of shape {shape}")


def _line_kernels(length_px: int) -> list[np.ndarray]:
    """Averaging kernels along a line of ``length_px`` through the centre, in 12 directions
    (0-165 degrees, image axes), each summing to 1."""
    centre = (length_px - 1) / 2
    steps = np.linspace(-centre, centre, 4 * length_px)
    kernels = []
    for angle in np.radians(np.arange(0.0, 180.0, 15.0)):
        kernel = np.zeros((length_px, length_px), np.float32)
        kernel[np.rint(centre + steps * np.sin(angle)).astype(int), np.rint(centre + steps * np.cos(angle)).astype(int)] = 1
        kernels.append(kernel / kernel.sum())
    return kernels


def faint_lines(image: np.ndarray, *, length_px: int = LINE_LENGTH_PX, sigmas: float = LINE_SIGMAS,
                min_px: int = LINE_MIN_PX) -> np.ndarray:
    """0/1 ``uint8`` mask of the thin faint lines of a prepared image's colour: a glass's wall
    seen edge-on.

    The fine residual of green and red (each minus its 5 px median, which keeps the paper's
    shading and wrinkles out) is averaged along a line of ``length_px`` in 12 directions; a
    pixel is on a line where the largest mean, over directions and both colours, stands
    ``sigmas`` robust standard deviations above the image's median response, in a connected run
    of at least ``min_px`` such pixels. Averaging along the line keeps a 1 px outline's
    contrast and divides the noise by about the square root of its length, so an outline a few
    levels deep stands out where :func:`object_mask`'s pixel thresholds (and its opening, which
    erases anything under 3 px wide) see nothing.

    Parameters
    ----------
    image : ndarray, uint8 (H, W, 3)
        A prepared RG-D image (channel 0 = depth, not used).
    length_px : int
        The averaging length, px (odd values are centred); >= 3.
    sigmas : float
        How far above the image's median response a pixel's must be, in robust standard
        deviations (1.4826 x the median absolute deviation; at least 0.5 grey level); > 0.
    min_px : int
        The fewest pixels (8-connected) a run needs to count; >= 1.

    Returns
    -------
    ndarray, uint8 (H, W)
        1 on the lines.

    Raises
    ------
    ValueError
        An image that is not ``uint8`` (H, W, 3), or a setting out of its range.
    """
    _check_rgbd(image)
    if isinstance(length_px, bool) or not isinstance(length_px, (int, np.integer)) or length_px < 3:
        raise ValueError(f"length_px must be an int >= 3, not {length_px!r}")
    if isinstance(sigmas, bool) or not isinstance(sigmas, (int, float, np.number)) or not 0 < sigmas < math.inf:
        raise ValueError(f"sigmas must be a finite number > 0, not {sigmas!r}")
    if isinstance(min_px, bool) or not isinstance(min_px, (int, np.integer)) or min_px < 1:
        raise ValueError(f"min_px must be an int >= 1, not {min_px!r}")
    response = np.zeros(image.shape[:2], np.float32)
    kernels = _line_kernels(int(length_px))
    for c in (1, 2):
        channel = np.ascontiguousarray(image[..., c])
        residual = channel.astype(np.float32) - cv2.medianBlur(channel, 5).astype(np.float32)
        for kernel in kernels:
            response = np.maximum(response, np.abs(cv2.filter2D(residual, -1, kernel)))
    spread = max(_robust_sigma(response.ravel()), 0.5)    # a noiseless image: 0.5 level, not every pixel
    on_line = (response > np.median(response) + sigmas * spread).astype(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(on_line, connectivity=8)
    long_enough = stats[:, cv2.CC_STAT_AREA] >= min_px
    long_enough[0] = False
    return long_enough[labels].astype(np.uint8)


def cloud_candidates(image: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """0/1 ``uint8``: what :func:`fragment_cloud` may link, ``candidate`` and the faint lines."""
    return candidate | faint_lines(image)


def cloud_of(region: np.ndarray, candidate: np.ndarray, gap_px: int) -> np.ndarray:
    """0/1 ``uint8``: ``region`` and every fragment of ``candidate`` linked to it by gaps of at
    most ``gap_px``, with what they enclose (see :func:`fragment_cloud`)."""
    if not region.any():
        return np.zeros(region.shape, np.uint8)
    size = 2 * ((gap_px + 1) // 2) + 1      # odd, so that the dilation and the erosion are centred alike
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    pixels = (candidate > 0) | (region > 0)
    _, labels = cv2.connectedComponents(cv2.dilate(pixels.astype(np.uint8), kernel), connectivity=8)
    linked = np.unique(labels[region > 0])
    cloud = (np.isin(labels, linked[linked > 0]) & pixels).astype(np.uint8)
    # filled between the dilation and the erosion: a ring broken by gaps is closed, then filled;
    # nothing beyond the image counts as object (the erosion would keep what touches the edge)
    closed = cv2.erode(_filled(cv2.dilate(cloud, kernel)), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return closed | cloud


def fragment_cloud(image: np.ndarray, *, gap_px: int = CLOUD_GAP_PX, background: np.ndarray | None = None,
                   **thresholds) -> np.ndarray:
    """0/1 ``uint8`` mask of the object's fragments taken together.

    :func:`object_mask`'s region and every other candidate region, or run of
    :func:`faint_lines`, linked to it by gaps of at most ``gap_px``, with what they enclose once
    the gaps are bridged (a morphological closing with a disc, filled before its erosion, so it
    also fills notches narrower than the gap). A glass seen in colour is a broken, faint outline
    and a few glints, and its depth mostly reads the table: :func:`object_mask` then finds one
    fragment, while the cloud spans the glass. An opaque object is one region, and its cloud is
    that region with whatever lies within ``gap_px`` of it, and a halo of up to half
    :data:`LINE_LENGTH_PX` where its edge is a faint line too.

    The faint lines' response runs on about ``(LINE_LENGTH_PX - 1) / 2`` px beyond a stroke's
    ends, so between two runs of faint lines the widest gap bridged is about
    ``gap_px + LINE_LENGTH_PX - 1`` (measured: 12 px at ``gap_px=4``, 16 px at the default 8).

    Parameters
    ----------
    image : ndarray, uint8 (H, W, 3)
        A prepared RG-D image (channel 0 = depth).
    gap_px : int
        The widest gap bridged, px (an odd value is rounded up to the next even one); >= 1.
    background : ndarray, optional
        The image's :func:`backgrounds`, when already computed.
    **thresholds
        Fields of :class:`MaskConfig` that differ from its defaults.

    Returns
    -------
    ndarray, uint8 (H, W)
        1 on the cloud; all zeros when nothing stands out.
    """
    if isinstance(gap_px, bool) or not isinstance(gap_px, (int, np.integer)) or gap_px < 1:
        raise ValueError(f"gap_px must be an int >= 1, not {gap_px!r}")
    background = backgrounds(image) if background is None else background
    candidate = candidate_pixels(image, background, MaskConfig(**thresholds))
    return cloud_of(central_region(candidate), cloud_candidates(image, candidate), int(gap_px))


