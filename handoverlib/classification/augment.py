"""Data augmentation without empty corners: flips, rotations and random crops (thesis section 3.4).

The thesis rotated and cropped the 227 px image itself, which leaves black triangles in the
corners, and then removed those images by hand. Here every augmented image is sampled in one
affine warp straight from a larger source (the whole RG-D capture, see
:func:`handoverlib.rgbd.prepare.rgd_full`) around the object's centre:

* the crop window (227 px, rotated by the angle) is moved, if needed, so that it lies inside the
  source (``border="shift"``): no pixel is invented, the object is then off-centre by the shift;
* where the source is too small for that (e.g. a 227 px prepared image), the missing pixels are
  filled by reflecting the source at its border (``cv2.BORDER_REFLECT_101``), never with zeros.

Conventions: images are ``uint8`` (rows, cols, channels) in any channel order (RG-D: channel 0 =
depth); coordinates are px (x right, y down) in the unmirrored frame; a positive angle turns the
image content clockwise as shown (OpenCV's ``getRotationMatrix2D`` turns it counter-clockwise for
a positive angle; here the sign follows :mod:`handoverlib.frames.geometry`). ``"horizontal"`` flips
left-right (``cv2.flip(img, 1)``), ``"vertical"`` flips top-bottom (``cv2.flip(img, 0)``).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Literal

import cv2
import numpy as np

from handoverlib.config import Validated, bounded
from handoverlib.errors import SettingsError
from handoverlib.rgbd.prepare import jpeg_round_trip

Flip = Literal["none", "horizontal", "vertical", "both"]
FLIPS: tuple[str, ...] = ("none", "horizontal", "vertical", "both")
_FLIP_MATRIX = {"none": (1, 1), "horizontal": (-1, 1), "vertical": (1, -1), "both": (-1, -1)}


@dataclass(frozen=True)
class AugmentConfig(Validated):
    """How each photograph is augmented.

    Attributes
    ----------
    copies : int
        Images made per photograph (the thesis made ``3 * (n^2 + n + 1)`` = 93 with n = 5, then
        discarded by hand those with black corners).
    flips : tuple of {"none", "horizontal", "vertical", "both"}
        Flips used in turn: copy ``i`` gets ``flips[i % len(flips)]``, so each flip gets an equal
        share (the thesis: original, flipped about the x axis, flipped about the y axis).
    rotation_deg : (float, float)
        Range of the uniform random rotation, degrees (the thesis: 1..359).
    crop_jitter_px : int
        The crop centre moves by a uniform integer in ``[-j, j]`` px on each axis around the
        object's centre (the thesis's ``RADIUS = 40``).
    include_original : bool
        Copy 0 is the plain crop (no flip, rotation or jitter).
    border : {"shift", "reflect"}
        ``"shift"`` moves the crop window inside the source when it can (reflection only where
        the source is too small); ``"reflect"`` keeps the window where it was drawn and reflects.
    interpolation : {"linear", "nearest"}
        Resampling; ``"nearest"`` keeps depth values and no-reading zeros unmixed.
    jpeg_quality : (int, int) or None
        Every image (copy 0 too) goes through a JPEG round trip at a quality drawn from this
        range, as the thesis's prepared images are JPEG files (``cv2.imwrite``, quality 95,
        4:2:0 chroma: the depth in the blue channel comes out blocky and noisy). None: no round
        trip (the default; the classification stage passes its ``jpeg_quality``).
    """

    copies: int = bounded(10, min=1, max=1000)
    flips: tuple[str, ...] = ("none", "vertical", "horizontal")
    rotation_deg: tuple[float, float] = bounded((-180.0, 180.0), min=-360, max=360)
    crop_jitter_px: int = bounded(40, min=0, max=1000)
    include_original: bool = True
    border: str = "shift"
    interpolation: str = "linear"
    jpeg_quality: tuple[int, int] | None = bounded(None, min=1, max=100)

    def check(self):
        if self.copies < 1:
            raise SettingsError(f"copies must be at least 1, not {self.copies}")
        bad = [f for f in self.flips if f not in FLIPS]
        if bad or not self.flips:
            raise SettingsError(f"unknown flips {bad}: use some of {FLIPS}")
        if self.rotation_deg[0] > self.rotation_deg[1]:
            raise SettingsError(f"rotation range {self.rotation_deg} is reversed")
        if self.crop_jitter_px < 0:
            raise SettingsError("crop_jitter_px must be >= 0")
        if self.border not in ("shift", "reflect"):
            raise SettingsError(f"unknown border {self.border!r}: use 'shift' or 'reflect'")
        if self.interpolation not in ("linear", "nearest"):
            raise SettingsError(f"unknown interpolation {self.interpolation!r}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality[0] <= self.jpeg_quality[1] <= 100:
            raise SettingsError(f"jpeg_quality {self.jpeg_quality}: a range within 1..100")

    @classmethod
    def thesis(cls) -> AugmentConfig:
        """The author's settings: 93 copies, 3 flips, any rotation, 40 px jitter."""
        return cls(copies=93, flips=("none", "vertical", "horizontal"), rotation_deg=(1.0, 359.0),
                   crop_jitter_px=40)


@dataclass(frozen=True)
class AugmentParams:
    """One augmentation: flip, rotation (degrees, clockwise as shown), crop offset (px) and the
    quality of the JPEG round trip (0: none)."""

    flip: str = "none"
    angle_deg: float = 0.0
    dx: int = 0
    dy: int = 0
    jpeg_quality: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def sample_params(n: int, rng: np.random.Generator, config: AugmentConfig = AugmentConfig()
                  ) -> list[AugmentParams]:
    """``n`` augmentations drawn from ``rng`` (deterministic for a seeded generator)."""
    out = []
    for i in range(n):
        quality = 0 if config.jpeg_quality is None else int(rng.integers(config.jpeg_quality[0], config.jpeg_quality[1] + 1))
        if i == 0 and config.include_original:
            out.append(AugmentParams(jpeg_quality=quality))
            continue
        angle = float(rng.uniform(*config.rotation_deg))
        j = config.crop_jitter_px
        dx, dy = (int(v) for v in rng.integers(-j, j + 1, size=2))
        out.append(AugmentParams(config.flips[i % len(config.flips)], angle, dx, dy, quality))
    return out


def _half_extent(size: int, angle_deg: float) -> float:
    """Half the side of the axis-aligned box around a ``size`` square turned by ``angle_deg``."""
    a = np.radians(angle_deg)
    return (size - 1) / 2 * (abs(np.cos(a)) + abs(np.sin(a)))


def _inside(centre: float, half: float, length: int) -> float:
    """``centre`` moved so that ``[centre - half, centre + half]`` lies in ``[0, length - 1]``."""
    lo, hi = half, length - 1 - half
    return float(np.clip(centre, lo, hi)) if lo <= hi else centre


def window_centre(shape: tuple[int, ...], centre: Sequence[float], params: AugmentParams, size: int,
                  border: str = "shift") -> np.ndarray:
    """Centre (x, y) of the rotated crop window in the source, px.

    The object's centre is snapped the way :func:`handoverlib.rgbd.prepare.crop_square` does (so the
    plain copy is exactly that crop), moved by the jitter and, with ``border="shift"``, moved
    inside the source.
    """
    rows, cols = shape[:2]
    x0 = int(round(centre[0])) - size // 2 + params.dx
    y0 = int(round(centre[1])) - size // 2 + params.dy
    c = np.array([x0 + (size - 1) / 2, y0 + (size - 1) / 2])
    if border == "shift":
        half = _half_extent(size, params.angle_deg)
        c = np.array([_inside(c[0], half, cols), _inside(c[1], half, rows)])
    return c


def warp_matrix(window: np.ndarray, params: AugmentParams, size: int) -> np.ndarray:
    """2x3 affine map from output px to source px: the window turned by the angle about its centre, then flipped."""
    a = np.radians(params.angle_deg)
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])   # inverse of a clockwise turn
    fx, fy = _FLIP_MATRIX[params.flip]
    A = rot @ np.diag([fx, fy]).astype(np.float64)
    o = np.full(2, (size - 1) / 2)
    return np.column_stack([A, window - A @ o])


def apply(source: np.ndarray, centre: Sequence[float], params: AugmentParams, size: int = 227, *,
          border: str = "shift", interpolation: str = "linear") -> np.ndarray:
    """One augmented ``size`` x ``size`` image of ``source`` around ``centre`` (px)."""
    window = window_centre(source.shape, centre, params, size, border)
    M = warp_matrix(window, params, size)
    flags = (cv2.INTER_NEAREST if interpolation == "nearest" else cv2.INTER_LINEAR) | cv2.WARP_INVERSE_MAP
    # an axis-aligned window inside the source samples whole pixels: take them exactly
    if params.angle_deg % 360 == 0 and np.allclose(M[:, 2], np.round(M[:, 2])):
        flags = cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
    out = cv2.warpAffine(source, M, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT_101)
    return jpeg_round_trip(out, params.jpeg_quality) if params.jpeg_quality else out


def augment(source: np.ndarray, n: int | None = None, rng: np.random.Generator | int | None = None,
            config: AugmentConfig = AugmentConfig(), *, centre: Sequence[float] | None = None,
            size: int = 227) -> np.ndarray:
    """``n`` augmented images of one photograph, ``uint8`` array (n, size, size, channels).

    Parameters
    ----------
    source : ndarray (rows, cols[, channels])
        The photograph, best the whole RG-D capture (room to rotate without reflection); a
        prepared ``size`` image works too (the corners are then filled by reflection).
    n : int, optional
        Number of images; default ``config.copies``.
    rng : numpy Generator or int seed
        Source of randomness; the same seed gives the same images.
    config : AugmentConfig
        Flips, rotation range, jitter, border policy.
    centre : (float, float), optional
        Object centre in ``source``, px; default the source's centre.
    size : int
        Output side, px.
    """
    params = sample_params(config.copies if n is None else n, np.random.default_rng(rng), config)
    return augment_with(source, params, centre=centre, size=size, config=config)


def augment_with(source: np.ndarray, params: Sequence[AugmentParams], *, centre: Sequence[float] | None = None,
                 size: int = 227, config: AugmentConfig = AugmentConfig()) -> np.ndarray:
    """The images of :func:`augment` for given ``params`` (e.g. to record them in a table)."""
    if centre is None:
        centre = ((source.shape[1] - 1) / 2, (source.shape[0] - 1) / 2)
    out = np.empty((len(params), size, size) + source.shape[2:], source.dtype)
    for i, p in enumerate(params):
        out[i] = apply(source, centre, p, size, border=config.border, interpolation=config.interpolation)
    return out
