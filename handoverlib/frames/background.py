"""A static camera's background, and what of a frame stands out of it.

The tag-free observation's ``"segment"`` method (:mod:`handoverlib.frames.tagless`) finds the
held object as what differs from the room: a recording's camera does not move, so the per-pixel
median of frames spread over a session is the room without the people's arms and the objects,
which are somewhere else in most of them (:func:`median_background`). A single shot has no
other frames: its room is estimated from the shot itself (:func:`room_background`), and what
stands out of it falls in groups (:func:`largest_groups`), the object one of them. What stands
out in a frame (:func:`foreground_parts`) is the object, the hands and the arms, and the
shadows an object lying under a lamp casts; the hands are taken off by their skin colour, the
arms, which reach the handover region from outside it, by the colours the foreground shows on
the search window's border in the parts that reach it, and shadows by their darkness with the
room's colour.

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
_SIDES = int(np.ceil(256 / _ARM_BIN))
#: The darkest a shadow leaves the background, as a share of its lightness.
SHADOW_FLOOR = 0.25
#: Px of an arm's rim that go with it where growing (``grow_threshold``) took the rim.
RIM_GROWN = 3


@dataclass(frozen=True)
class ForegroundParts:
    """Boolean masks (window px) of what stands out of the background in one window.

    Attributes
    ----------
    foreground : ndarray of bool
        Pixels farther than the threshold from the background, or farther than the grow
        threshold and joined to such a pixel (opened by 3 x 3).
    skin : ndarray of bool
        Foreground pixels of skin colour (the hands), grown by 2 px.
    arms : ndarray of bool
        Foreground pixels of a colour the foreground shows on the window's border, in parts
        that reach the border (the sleeves).
    object : ndarray of bool
        The rest of the foreground, opened by 3 x 3 (what is left of a rim) and in parts of at
        least ``min_area`` px: the held object.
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


def room_background(window: np.ndarray, largest_object: float, *, step: int = 4) -> np.ndarray:
    """An estimate of the room behind a single shot, from the shot itself (BGR ``uint8``, its size).

    The per-channel median over a square twice as wide as the largest known object (computed
    at ``1 / step`` resolution): an object covers less than half of any such square, so the
    median is what surrounds it, while the room's surfaces, and the people, which are larger,
    stay as they are.

    Parameters
    ----------
    window : ndarray
        BGR ``uint8`` image (the search window of a single shot).
    largest_object : float
        The largest known object's area at its largest expected scale, px.
    step : int
        Downscaling of the median (it need only be smooth).
    """
    rows, cols = window.shape[:2]
    size = (max(1, cols // step), max(1, rows // step))
    small = cv2.resize(window, size, interpolation=cv2.INTER_AREA)
    side = int(2 * np.sqrt(largest_object) / step) // 2 * 2 + 1
    side = max(3, min(side, (min(size) - 1) // 2 * 2 + 1))
    return cv2.resize(cv2.medianBlur(small, side), (cols, rows), interpolation=cv2.INTER_LINEAR)


def largest_groups(mask: np.ndarray, link: int, count: int, hidden: np.ndarray | None = None) -> list[np.ndarray]:
    """The ``count`` largest groups (px) of ``mask``'s parts that lie within ``link`` px of one
    another, or are joined by what hides them (``hidden``: hands), the largest first: in a
    single shot, the object (its parts apart where a part of it has the room's colour or is
    hidden) and the things, or the room's texture, that stand out elsewhere."""
    if not mask.any():
        return []
    size = 2 * link + 1
    joined = mask if hidden is None else mask | hidden
    linked = cv2.dilate(joined.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
    _, labels = cv2.connectedComponents(linked, connectivity=8)
    labels = np.where(mask, labels, 0)
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    order = [int(i) for i in np.argsort(-counts, kind="stable")[:count] if counts[i] > 0]
    return [labels == i for i in order]


def blurred_lab(bgr: np.ndarray, lightness: float) -> np.ndarray:
    """:func:`weighted_lab` blurred by a 1-px Gaussian (sensor noise)."""
    return cv2.GaussianBlur(weighted_lab(bgr, lightness), (0, 0), 1.0)


def foreground_parts(window: np.ndarray, background: np.ndarray, skins: Sequence[SkinRange] = (SkinRange(),), *,
                     threshold: float = 15.0, border: int = 6, min_area: int = 40,
                     lightness: float = 0.5, shadow_chroma: float = 0.0,
                     grow_threshold: float | None = None) -> ForegroundParts:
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
        Width (px) of the window's border whose foreground colours are the arms' (0: no arms).
    min_area : int
        Smallest part (px) of the object's mask kept.
    lightness : float
        Weight of L in the colour distance.
    shadow_chroma : float
        A pixel darker than the background (down to ``SHADOW_FLOOR`` of its lightness) whose a
        and b lie within this of the background's is a shadow on it, not foreground (8-bit Lab
        units; 0: no shadows).
    grow_threshold : float, optional
        Hysteresis: a pixel above this distance (and at most ``threshold``) stands out too
        where it is joined through such pixels to one above ``threshold`` (8-connected); glass
        on a wall of nearly its colour stands out at its edges only. Default: ``threshold`` (no
        growing). The arms' rims go with them: 1 px wide, ``RIM_GROWN`` px where only growing
        took them.

    What is left of the foreground less the hands and the arms is opened by 3 x 3 (with or
    without growing) before its parts are counted: a rim beside an arm or a hand leaves lines
    thinner than 3 px. A blurred arm's strong rim, further than 1 px from its colour, can still
    leave a part 3 px thick beside it.
    """
    if window.shape != background.shape:
        raise ValueError(f"window {window.shape} and background {background.shape} differ in size")
    lab, room = blurred_lab(window, lightness), blurred_lab(background, lightness)
    distance = np.sqrt(((lab - room) ** 2).sum(axis=2))
    strong = distance > threshold
    stands_out = _hysteresis(distance, strong, threshold if grow_threshold is None else grow_threshold)
    if shadow_chroma > 0:
        chroma = np.sqrt(((lab[..., 1:] - room[..., 1:]) ** 2).sum(axis=2))
        stands_out &= ~((lab[..., 0] < room[..., 0]) & (lab[..., 0] >= SHADOW_FLOOR * room[..., 0])
                        & (chroma <= shadow_chroma))
    foreground = cv2.morphologyEx(stands_out.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    in_skin = np.zeros(window.shape[:2], bool)
    for skin in dict.fromkeys(skins):
        in_skin |= segment_skin(window, skin) > 0
    hands = cv2.dilate(in_skin.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    hands &= foreground
    arms = _arm_colours(window, foreground & ~hands, border, lightness) & foreground & ~hands
    arms = _reaching_in(arms, border)
    # the arms' anti-aliased rims (their colour blended with the room's) go with them: a px wide
    # above the threshold, RIM_GROWN px where only growing took them
    rims = cv2.dilate(arms.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    wide = 2 * RIM_GROWN + 1
    rims |= cv2.dilate(arms.astype(np.uint8), np.ones((wide, wide), np.uint8)).astype(bool) & ~strong
    arms = rims & foreground & ~hands
    # what is left of a rim is mostly thinner than 3 px
    rest = cv2.morphologyEx((foreground & ~hands & ~arms).astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    large = np.zeros(n, bool)
    large[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return ForegroundParts(foreground, hands, arms, large[labels], lab, room)


def _hysteresis(distance: np.ndarray, strong: np.ndarray, low: float) -> np.ndarray:
    """The pixels of ``distance`` above ``low`` joined (8-connected) to one of ``strong``."""
    if not strong.any() or not (distance[~strong] > low).any():
        return strong
    n, labels = cv2.connectedComponents((distance > low).astype(np.uint8), connectivity=8)
    seeded = np.zeros(n, bool)
    seeded[np.unique(labels[strong])] = True
    seeded[0] = False
    return seeded[labels]


def _colour_bins(lab: np.ndarray) -> np.ndarray:
    """Each pixel's weighted-Lab bin (of side ``_ARM_BIN``), as one index."""
    q = np.minimum(lab / _ARM_BIN, _SIDES - 1).astype(np.int32)
    return (q[..., 0] * _SIDES + q[..., 1]) * _SIDES + q[..., 2]


def _border(shape: tuple[int, int], width: int) -> np.ndarray:
    """The pixels within ``width`` of an image's edge (none for 0)."""
    edge = np.zeros(shape, bool)
    if width > 0:
        edge[:width], edge[-width:], edge[:, :width], edge[:, -width:] = True, True, True, True
    return edge


def _reaching_in(mask: np.ndarray, border: int) -> np.ndarray:
    """The parts of ``mask`` that touch the window's border strip (an arm reaches in from
    outside; a part of the object in an arm's colour, beyond the hand, does not)."""
    if border == 0 or not mask.any():
        return mask
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    touching = np.zeros(n, bool)
    touching[np.unique(labels[_border(mask.shape, border) & mask])] = True
    touching[0] = False
    return touching[labels]


def _arm_colours(window: np.ndarray, foreground: np.ndarray, border: int, lightness: float) -> np.ndarray:
    """Pixels whose colour (in bins of ``_ARM_BIN``, one bin of slack) the foreground shows on the border."""
    if border == 0:
        return np.zeros(foreground.shape, bool)
    index = _colour_bins(weighted_lab(window, lightness))
    counts = np.bincount(index[foreground & _border(foreground.shape, border)], minlength=_SIDES ** 3)
    # a bin counts once as many pixels show it as a strip of the border's width would
    seen = maximum_filter((counts >= 2.5 * border).reshape(_SIDES, _SIDES, _SIDES), size=3)
    return seen.ravel()[index]
