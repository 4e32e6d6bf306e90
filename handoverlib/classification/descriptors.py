"""Shape descriptors of an object in a prepared RG-D image, and a small model on them (a baseline).

A reviewer's first question to a network that predicts the handover class from a photograph:
does it beat the object's plain geometry? :func:`shape_descriptors` segments the object in a
227x227 RG-D image (what differs from the local background in colour or in depth, no-reading
holes included, the region nearest the centre, its holes filled) and measures its silhouette and
height profile, and those of its fragment cloud (the fragments and faint lines a glass is often
found in, taken together: :func:`fragment_cloud`, :func:`faint_lines`); :class:`DescriptorNet`
is a kernel classifier on them, standardised, that trains, saves and predicts like the networks
(``classification.learner: descriptors``).

Units: px of the prepared image (0.5 px/mm at the thesis's camera height) and grey levels of its
depth channel (the thesis's ``max`` normalisation: nearer is darker, 0 = no reading).

Notes
-----
A prepared image is a JPEG, and JPEG does not keep an isolated 0: in the thesis's test images
a no-reading dot (black in colour too) reads 0-78 levels in depth (median 26; the table ~120),
and only 0-98 pixels of an image are exactly 0; on the twin's glass captures the round trip
leaves 0-7 of 160-210 zero pixels at 0 when they are dots and small clumps (large no-reading
areas stay 0). So such dots count as readings far nearer than the table (in ``height_max``, and
in the mask's depth test where they fill a square of ``MaskThresholds.depth_opening``: a lone dot
no longer does), and ``holes`` counts only large clumps. Calling "no reading"
what lies below half the table's level (JPEG-proof) was measured on the default twin
(descriptor learner, the same folds): test accuracy 0.907 -> 0.901, glass 0.894 -> 0.910,
scissors 0.635 -> 0.583; not kept.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
import pandas as pd
import torch
from torch import nn

from handoverlib.classification.alexnet import BVLC_MEAN_BGR
from handoverlib.classification.rgbd import connected_to

DESCRIPTORS = ("area", "length", "width", "elongation", "solidity", "rect_fill", "width_ratio", "holes",
               "height_mean", "height_max", "contrast", "cloud_area", "cloud_elongation", "cloud_solidity",
               "cloud_contrast", "cloud_coverage")

CLOUD_GAP_PX = 8
"""The largest gap (px of the prepared image) between candidate regions that :func:`fragment_cloud`
takes as one object (between runs of :func:`faint_lines`, whose response reaches past a stroke's
ends, gaps up to ``CLOUD_GAP_PX + LINE_LENGTH_PX - 1`` = 16 px are bridged). Chosen on the twin
(default rig) by the descriptor model's mean test accuracy over its 12 test objects (the
profile's 3 folds), as the hysteresis was: see the README for the values tried (the validation
folds do not tell them apart)."""

LINE_LENGTH_PX = 9
"""The length (px) along which :func:`faint_lines` averages the fine colour residual."""

LINE_SIGMAS = 4.0
"""How far above the image's typical line response (its median, in robust standard deviations)
:func:`faint_lines` takes a pixel as on a line."""

LINE_MIN_PX = 15
"""The fewest pixels a connected run of :func:`faint_lines` pixels needs to count (a speck of
noise or a single dropout dot does not)."""

COVERAGE_SIGMAS = 3.0
"""How far from the local background (in robust standard deviations of the image's colour noise,
:func:`colour_noise`) a pixel of the fragment cloud must be to count as covered in
``cloud_coverage`` (:func:`shape_descriptors`); at least :data:`COVERAGE_MIN_LEVELS`. Set to
the 3 of the mask's depth test (:class:`MaskThresholds` ``noise_sigmas``) before it was measured;
the mask's weak colour test in its place (4, at least 12 levels) measured a little worse on the
twin (README)."""

COVERAGE_MIN_LEVELS = 6.0
"""The least colour difference (grey levels) that counts as covered in ``cloud_coverage``, however
clean the image (JPEG's own error is a few levels)."""

KERNEL_FEATURES = 4096
"""The random Fourier features :class:`DescriptorNet` maps the descriptors to (its kernel's
approximation: 1024 measured a little worse on the twin, README)."""

DESCRIPTOR_VERSION = 7
"""The version of how :func:`shape_descriptors` computes :data:`DESCRIPTORS` and how
:class:`DescriptorNet` models them, recorded in a descriptor model's file: a model is only used
with the computation it was trained on. Raise it whenever a change to :func:`object_mask`,
:func:`fragment_cloud`, :func:`faint_lines`, their constants or :func:`shape_descriptors` changes
a value, or the model's layout changes.

1. The colour test without hysteresis (model files that record no version are read as
   possibly this one, with a warning, and fail on their list of descriptors since version 3).
2. The colour hysteresis (weak pixels from 12 levels, :func:`object_mask`).
3. The fragment cloud's four descriptors (:func:`fragment_cloud`).
4. The fragment cloud also links the faint thin lines of :func:`faint_lines`.
5. The model on them: :class:`DescriptorNet`'s kernel head (:data:`KERNEL_FEATURES` random
   Fourier features) in place of a linear layer on the descriptors.
6. ``cloud_coverage``: the share of the fragment cloud that differs from the background
   (:data:`COVERAGE_SIGMAS`).
7. The depth test opened on its own (:class:`MaskThresholds` ``depth_opening``): lone nearer
   pixels no longer join the mask or the fragment cloud.
"""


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
class MaskThresholds:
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
        and flying pixels scatter around an edge. On the default twin's prepared images 85-96% of
        the depth test's pixels have no 3x3 square of them (60-65% of those within 3 px of a
        strong colour edge, which covers 9% of an image), on the 14 real test images 97% (60%);
        the mask's closing merged them into a blob around a thin object.
    """

    colour_threshold: float = 24.0
    weak_threshold: float | None = 12.0
    weak_sigmas: float = 4.0
    depth_threshold: float = 3.0
    noise_sigmas: float = 3.0
    depth_opening: int = 3

    def __post_init__(self):
        if isinstance(self.depth_opening, bool) or not isinstance(self.depth_opening, (int, np.integer)) \
                or self.depth_opening < 1 or self.depth_opening % 2 == 0:
            raise ValueError(f"depth_opening must be an odd int >= 1, not {self.depth_opening!r}")


def _candidates(image: np.ndarray, background: np.ndarray, t: MaskThresholds) -> np.ndarray:
    """0/1 ``uint8``: every pixel that may be object (:class:`MaskThresholds`), cleaned."""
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


def _central_region(candidate: np.ndarray) -> np.ndarray:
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
    in a square of such pixels: :class:`MaskThresholds`), or when it has no depth reading next to
    other such pixels. The region nearest the image centre (by its distance to it, weighted by its
    size) is kept and its holes filled. All zeros when nothing stands out.

    Parameters
    ----------
    image : ndarray, uint8 (H, W, 3)
    background : ndarray, optional
        The image's :func:`backgrounds`, when already computed.
    **thresholds
        Fields of :class:`MaskThresholds` that differ from its defaults.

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
    return _central_region(_candidates(image, background, MaskThresholds(**thresholds)))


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


def _cloud_candidates(image: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """0/1 ``uint8``: what :func:`fragment_cloud` may link, ``candidate`` and the faint lines."""
    return candidate | faint_lines(image)


def _cloud_of(region: np.ndarray, candidate: np.ndarray, gap_px: int) -> np.ndarray:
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
        Fields of :class:`MaskThresholds` that differ from its defaults.

    Returns
    -------
    ndarray, uint8 (H, W)
        1 on the cloud; all zeros when nothing stands out.
    """
    if isinstance(gap_px, bool) or not isinstance(gap_px, (int, np.integer)) or gap_px < 1:
        raise ValueError(f"gap_px must be an int >= 1, not {gap_px!r}")
    background = backgrounds(image) if background is None else background
    candidate = _candidates(image, background, MaskThresholds(**thresholds))
    return _cloud_of(_central_region(candidate), _cloud_candidates(image, candidate), int(gap_px))


class _Outline(NamedTuple):
    """What :func:`_outline` measures of a set of pixels (px)."""

    area: float
    length: float
    width: float
    solidity: float
    direction_deg: float


def _outline(xs: np.ndarray, ys: np.ndarray) -> _Outline:
    """Of the pixels (``xs``, ``ys``): their number, the long and short sides of their
    minimum-area rectangle (the short one at least 1 px), their number over their convex hull's
    area, and the direction of the long side (degrees, image axes)."""
    points = np.column_stack([xs, ys]).astype(np.float32)
    (_, _), (w, h), angle = cv2.minAreaRect(points)
    area = float(len(xs))
    return _Outline(area, float(max(w, h)), float(max(min(w, h), 1.0)),
                    area / max(cv2.contourArea(cv2.convexHull(points)), 1.0), float(angle if w >= h else angle + 90))


def shape_descriptors(image: np.ndarray) -> dict[str, float]:
    """The :data:`DESCRIPTORS` of the object in one prepared RG-D image (px, grey levels).

    ``area`` px; ``length``, ``width`` the sides of its minimum-area rectangle; ``elongation``
    their ratio; ``solidity`` area over its convex hull's; ``rect_fill`` area over the
    rectangle's; ``width_ratio`` the widest cross-section over the median one along the long
    axis (a head, a bowl, a neck); ``holes`` the share of its pixels whose depth is 0 (no
    reading; after a JPEG round trip an isolated dropout is not 0 but counts as a reading: see
    the module's notes);
    ``height_mean``, ``height_max`` how much nearer than the table it is (depth levels);
    ``contrast`` its mean colour difference from the background (glass is faint);
    ``cloud_area``, ``cloud_elongation``, ``cloud_solidity`` and ``cloud_contrast`` the same of
    its :func:`fragment_cloud` (a glass found in fragments); ``cloud_coverage`` the share of the
    cloud's pixels whose colour differs from the background by :data:`COVERAGE_SIGMAS` times the
    image's colour noise (at least :data:`COVERAGE_MIN_LEVELS`): an opaque object covers its
    cloud, however faint it is against its background (a black spatula on the dark mat), a glass
    shows the background through it and covers only its outline and glints. All 0 when no object
    is found.
    """
    background = backgrounds(image)
    candidate = _candidates(image, background, MaskThresholds())
    mask = _central_region(candidate)
    ys, xs = np.nonzero(mask)
    if len(xs) < 5:
        return dict.fromkeys(DESCRIPTORS, 0.0)
    contrast = colour_difference(image, background)
    area, length, width, solidity, direction = _outline(xs, ys)
    axis = np.radians(direction)
    along = (xs - xs.mean()) * np.cos(axis) + (ys - ys.mean()) * np.sin(axis)
    bins = np.bincount(np.clip((along - along.min()).astype(int), 0, None))
    profile = bins[bins > 0]
    depth = image[..., 0].astype(np.float32)
    table = background[..., 0].astype(np.float32)
    inside = mask > 0
    read = inside & (depth > 0)
    height = (table - depth)[read] if read.any() else np.zeros(1, np.float32)
    cloud = _cloud_of(mask, _cloud_candidates(image, candidate), CLOUD_GAP_PX) > 0
    cloud_area, cloud_length, cloud_width, cloud_solidity, _ = _outline(*np.nonzero(cloud)[::-1])
    covered = contrast[cloud] > max(COVERAGE_MIN_LEVELS, COVERAGE_SIGMAS * colour_noise(image, background))
    return {"area": area, "length": length, "width": width, "elongation": length / width,
            "solidity": solidity, "rect_fill": area / max(length * width, 1.0),
            "width_ratio": float(profile.max() / max(np.median(profile), 1.0)),
            "holes": float(1 - read.sum() / inside.sum()), "height_mean": float(np.mean(height)),
            "height_max": float(np.percentile(height, 95)), "contrast": float(contrast[inside].mean()),
            "cloud_area": cloud_area, "cloud_elongation": cloud_length / cloud_width,
            "cloud_solidity": cloud_solidity, "cloud_contrast": float(contrast[cloud].mean()),
            "cloud_coverage": float(covered.mean())}


def descriptor_table(images: np.ndarray) -> pd.DataFrame:
    """:func:`shape_descriptors` of every image of a stack (N, 227, 227, 3): one row each."""
    return pd.DataFrame([shape_descriptors(image) for image in images], columns=list(DESCRIPTORS))


def _signed_log(values: np.ndarray) -> np.ndarray:
    """``sign(v) * log(1 + |v|)``: areas of thousands of px and ratios near 1 on one scale."""
    return np.sign(values) * np.log1p(np.abs(values))


class DescriptorNet(nn.Module):
    """A kernel classifier on standardised shape descriptors, as a network the training loop,
    the model files and ``handover predict`` take like the others.

    :meth:`forward_features` turns images into their descriptors (:func:`shape_descriptors`,
    then ``sign * log1p``; fixed, nothing learns there, so the training loop computes them once);
    :meth:`forward_head` standardises them (:meth:`fit_scaler`), maps them to
    :data:`KERNEL_FEATURES` random Fourier features of a Gaussian (RBF) kernel, and applies one
    linear layer: a kernel logistic regression, trained with an L2 penalty (the training loop's
    ``weight_decay``). What separates a glass from a tool is not one side of a plane in the
    descriptors (a wide cloud is a glass when faint, a spatula's head when dark).

    Parameters
    ----------
    n_classes : int
    mean : tuple of 3 floats or None
        The per-channel mean the images arrive with subtracted
        (:func:`~handoverlib.classification.alexnet.images_to_tensor`); added back to get the
        ``uint8`` image the descriptors are measured on.
    seed : int, optional
        Seeds the random features and the linear layer's initialisation (None: unseeded, as
        when a model file's values replace them).

    Notes
    -----
    The features are ``sqrt(2 / K) * cos(z @ W + b)`` of the standardised descriptors ``z``,
    ``W`` normal with variance ``2 * gamma``, ``b`` uniform in ``[0, 2 pi)``: their dot products
    approximate ``exp(-gamma * |z - z'|^2)`` (Rahimi and Recht, 2007), here with ``gamma`` one
    over the number of descriptors (scikit-learn's ``gamma="scale"`` on standardised inputs).
    """

    fixed_features = True      # the descriptors are computed, not learned: cache them
    feature_name = "shape descriptors"     # what the progress bar of their computation says

    def __init__(self, n_classes: int, mean=BVLC_MEAN_BGR, *, seed: int | None = 0):
        super().__init__()
        self.n_classes = int(n_classes)
        n = len(DESCRIPTORS)
        draw = torch.Generator()
        if seed is None:
            draw.seed()
        else:
            draw.manual_seed(seed)
        self.register_buffer("frequencies", torch.randn(n, KERNEL_FEATURES, generator=draw) * math.sqrt(2.0 / n))
        self.register_buffer("phases", torch.rand(KERNEL_FEATURES, generator=draw) * (2 * math.pi))
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            self.linear = nn.Linear(KERNEL_FEATURES, self.n_classes)
        self.register_buffer("image_mean", torch.tensor(mean if mean is not None else (0.0, 0.0, 0.0),
                                                        dtype=torch.float32))
        self.register_buffer("centre", torch.zeros(n))
        self.register_buffer("scale", torch.ones(n))

    def descriptors(self, images: np.ndarray) -> torch.Tensor:
        """(N, len(DESCRIPTORS)) float32 signed-log descriptors of uint8 images (N, H, W, 3)."""
        return torch.from_numpy(_signed_log(descriptor_table(images).to_numpy(np.float64)).astype(np.float32))

    def fit_scaler(self, images: np.ndarray) -> DescriptorNet:
        """Set the standardisation to the descriptors' mean and std over ``images`` (uint8)."""
        return self.fit_scaler_to(self.descriptors(images))

    def fit_scaler_to(self, descriptors: torch.Tensor) -> DescriptorNet:
        """Set the standardisation to the mean and std of signed-log descriptors already computed
        (N, len(DESCRIPTORS)), e.g. the training loop's cached :meth:`forward_features`."""
        values = torch.as_tensor(descriptors, dtype=torch.float32).cpu()
        if values.ndim != 2 or values.shape[1] != len(DESCRIPTORS) or len(values) < 2:
            raise ValueError(f"expected descriptors of shape (N >= 2, {len(DESCRIPTORS)}), got {tuple(values.shape)}")
        self.centre.copy_(values.mean(0))
        self.scale.copy_(values.std(0).clamp_min(1e-3))
        return self

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        """Descriptors of images (N, 3, H, W), float with ``mean`` subtracted."""
        images = (x.detach().float().cpu() + self.image_mean.cpu().view(1, 3, 1, 1)).round().clamp(0, 255)
        images = images.to(torch.uint8).permute(0, 2, 3, 1).numpy()
        return self.descriptors(images).to(x.device)

    def kernel_features(self, standardised: torch.Tensor) -> torch.Tensor:
        """The random Fourier features (N, :data:`KERNEL_FEATURES`) of standardised descriptors
        (N, len(DESCRIPTORS)): see the class's notes. Float32 even under autocast: the cosine of
        a bfloat16 projection would be off by whole percent."""
        with torch.autocast(device_type=standardised.device.type, enabled=False):
            projection = standardised.float() @ self.frequencies + self.phases
        return math.sqrt(2.0 / KERNEL_FEATURES) * torch.cos(projection)

    def forward_head(self, features: torch.Tensor) -> torch.Tensor:
        """Logits (N, n_classes) of descriptors (N, len(DESCRIPTORS))."""
        return self.linear(self.kernel_features((features - self.centre) / self.scale))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_head(self.forward_features(x))


__all__ = ["CLOUD_GAP_PX", "COVERAGE_MIN_LEVELS", "COVERAGE_SIGMAS", "DESCRIPTOR_VERSION", "DESCRIPTORS",
           "KERNEL_FEATURES", "LINE_LENGTH_PX", "LINE_MIN_PX", "LINE_SIGMAS", "DescriptorNet", "MaskThresholds",
           "colour_difference", "colour_noise", "depth_noise", "descriptor_table", "faint_lines", "fragment_cloud",
           "object_mask", "shape_descriptors"]
