"""A static camera's background, and what of a frame stands out of it.

The tag-free observation's ``"segment"`` method (:mod:`handoverlib.frames.tagless`) finds the
held object as what differs from the room: a recording's camera does not move, so the per-pixel
median of frames spread over a session is the room without the people's arms and the objects,
which are somewhere else in most of them (:func:`median_background`). What stands out of it in a
frame (:func:`foreground_parts`) is the object, the hands and the arms; the hands are taken off
by their skin colour and the arms, which reach the handover region from outside it, by the
colours the foreground shows on the search window's border.

Conventions
-----------
Images are BGR ``uint8`` of the same size (the search window of every frame, unmirrored);
colour distances are in the weighted CIE Lab of the tag-free observation (OpenCV's 8-bit Lab,
L scaled by ``lightness``).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import maximum_filter

from handoverlib.frames.grasp import SkinRange, segment_skin

#: Side of the weighted-Lab bins (8-bit units) the arms' colours are collected in.
_ARM_BIN = 8


@dataclass(frozen=True)
class ForegroundParts:
    """Boolean masks (window px) of what stands out of the background in one window.

    Attributes
    ----------
    foreground : ndarray of bool
        Pixels farther than the threshold from the background.
    skin : ndarray of bool
        Foreground pixels of skin colour (the hands), grown by 2 px.
    arms : ndarray of bool
        Foreground pixels of a colour the foreground shows on the window's border (the sleeves).
    object : ndarray of bool
        The rest of the foreground, in parts of at least ``min_area`` px: the held object.
    lab, room : ndarray
        The window's and the background's weighted Lab, lightly blurred (:func:`blurred_lab`):
        what the foreground was told by, kept for whoever compares colours next.
    """

    foreground: np.ndarray
    skin: np.ndarray
    arms: np.ndarray
    object: np.ndarray
    lab: np.ndarray
    room: np.ndarray


def weighted_lab(bgr: np.ndarray, lightness: float) -> np.ndarray:
    """OpenCV's 8-bit Lab of ``bgr`` as float32, L multiplied by ``lightness`` (lighting moves L most)."""
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB).astype(np.float32)
    lab[..., 0] *= lightness
    return lab


def median_background(images: Sequence[np.ndarray]) -> np.ndarray:
    """The per-pixel median of ``images`` (BGR ``uint8``, one size): a static camera's background.

    Raises
    ------
    ValueError
        No image, or images of different sizes.
    """
    if not images:
        raise ValueError("a background needs at least one image")
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise ValueError(f"images of different sizes for one background: {sorted(shapes)}")
    return np.median(np.stack(images), axis=0).astype(np.uint8)


def blurred_lab(bgr: np.ndarray, lightness: float) -> np.ndarray:
    """:func:`weighted_lab` blurred by a 1-px Gaussian (sensor noise)."""
    return cv2.GaussianBlur(weighted_lab(bgr, lightness), (0, 0), 1.0)


def foreground_parts(window: np.ndarray, background: np.ndarray, skins: Sequence[SkinRange] = (SkinRange(),), *,
                     threshold: float = 15.0, border: int = 6, min_area: int = 40,
                     lightness: float = 0.5) -> ForegroundParts:
    """Split what stands out of ``background`` in ``window`` into skin, arms and the object.

    Parameters
    ----------
    window, background : ndarray
        BGR ``uint8`` of one size.
    skins : sequence of SkinRange
        The hands' colour ranges (YCrCb): a pixel in any of them is a hand's.
    threshold : float
        Weighted-Lab distance from the background above which a pixel is foreground.
    border : int
        Width (px) of the window's border whose foreground colours are the arms'.
    min_area : int
        Smallest part (px) of the object's mask kept.
    lightness : float
        Weight of L in the colour distance.
    """
    if window.shape != background.shape:
        raise ValueError(f"window {window.shape} and background {background.shape} differ in size")
    lab, room = blurred_lab(window, lightness), blurred_lab(background, lightness)
    distance = np.sqrt(((lab - room) ** 2).sum(axis=2))
    foreground = cv2.morphologyEx((distance > threshold).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    in_skin = np.zeros(window.shape[:2], bool)
    for skin in dict.fromkeys(skins):
        in_skin |= segment_skin(window, skin) > 0
    hands = cv2.dilate(in_skin.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    hands &= foreground
    arms = _arm_colours(window, foreground & ~hands, border, lightness) & foreground & ~hands
    # the arms' anti-aliased rims (their colour blended with the room's) go with them
    arms = cv2.dilate(arms.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & foreground & ~hands
    rest = (foreground & ~hands & ~arms).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    large = np.zeros(n, bool)
    large[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return ForegroundParts(foreground, hands, arms, large[labels], lab, room)


def _arm_colours(window: np.ndarray, foreground: np.ndarray, border: int, lightness: float) -> np.ndarray:
    """Pixels whose colour (in bins of ``_ARM_BIN``, one bin of slack) the foreground shows on the border."""
    lab = weighted_lab(window, lightness)
    sides = int(np.ceil(256 / _ARM_BIN))
    q = np.minimum(lab / _ARM_BIN, sides - 1).astype(np.int32)
    index = (q[..., 0] * sides + q[..., 1]) * sides + q[..., 2]
    edge = np.zeros(foreground.shape, bool)
    edge[:border], edge[-border:], edge[:, :border], edge[:, -border:] = True, True, True, True
    counts = np.bincount(index[foreground & edge], minlength=sides ** 3)
    # a bin counts once as many pixels show it as a strip of the border's width would
    seen = maximum_filter((counts >= 2.5 * border).reshape(sides, sides, sides), size=3)
    return seen.ravel()[index]
