"""The giver's grasp: skin colour inside the masked object, as a rotated rectangle.

Everything here works in the **reference pose**: the object's crop is warped back onto its
reference image, so grasp coordinates are pixels of the (flipped) reference image and compare
directly with the object's centre from ``objects.db``.

The segmentation follows ``convention`` (see :func:`object_in_reference_pose` and
:func:`segment_skin`): ``"thesis-code"`` does what the author's ``handover.cpp`` does (the mask
warped with linear interpolation, the object warped back through the inverted homography and
not masked again, both warps as OpenCV 4.6 computes them, erosion and dilation with OpenCV's default anchor); ``"corrected"`` warps the
mask nearest-neighbour, masks the warped-back object again and opens with centred anchors.
Both give the rectangle in one convention whatever OpenCV is installed
(:func:`normalise_rectangle`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib import thesis
from handoverlib.frames.geometry import Convention, check_convention, warp_perspective_fixed_point


@dataclass(frozen=True)
class SkinRange:
    """A skin colour box in OpenCV's YCrCb (each channel 0-255) and the clean-up kernel.

    The defaults are the thesis's fixed range, ``min (80, 133, 77)``, ``max (255, 173, 127)``,
    followed by a 4x4 erosion and a 4x4 dilation.
    """

    ycrcb_min: tuple[int, int, int] = thesis.SKIN_YCRCB_MIN
    ycrcb_max: tuple[int, int, int] = thesis.SKIN_YCRCB_MAX
    kernel: tuple[int, int] = thesis.SKIN_KERNEL


@dataclass(frozen=True)
class Grasp:
    """A grasp region: OpenCV rotated rectangle in reference-pose pixels.

    ``angle`` is in degrees, in ``(0, 90]``: the rectangle's ``width`` side makes that angle
    with the image's +x axis, turning towards +y (clockwise on screen). This is the range of
    ``cv2.minAreaRect`` in OpenCV 4.5.1 to 4.12 (the thesis-code oracle's 4.6); older and newer
    versions return ``[-90, 0)`` with width and height swapped, which
    :func:`normalise_rectangle` maps back.
    """

    centre: np.ndarray
    width: float
    height: float
    angle: float
    contour: np.ndarray = field(repr=False)

    @property
    def area(self) -> float:
        """Rectangle area ``width x height``, px²."""
        return self.width * self.height

    def box_points(self) -> np.ndarray:
        """The rectangle's 4 corners, shape (4, 2), px."""
        return cv2.boxPoints(((*self.centre,), (self.width, self.height), self.angle))

    def to_dict(self) -> dict:
        return {"centre": np.round(self.centre, 3).tolist(), "width": round(self.width, 3),
                "height": round(self.height, 3), "angle": round(self.angle, 3),
                "area": round(self.area, 3)}


def normalise_rectangle(width: float, height: float, angle: float) -> tuple[float, float, float]:
    """The same rotated rectangle with its angle in ``(0, 90]`` degrees (width and height swapped
    when an odd number of quarter turns was taken off), whatever OpenCV version made it."""
    quarter_turns = math.ceil(angle / 90.0) - 1
    angle -= 90.0 * quarter_turns
    return (height, width, angle) if quarter_turns % 2 else (width, height, angle)


def segment_skin(image: np.ndarray, skin: SkinRange = SkinRange(),
                 convention: Convention = "corrected") -> np.ndarray:
    """Skin pixels of a BGR image as ``uint8`` 0/255, after the erode/dilate clean-up.

    The thesis code erodes and dilates with the same 4x4 kernel and OpenCV's default anchor,
    which, for an even kernel, shifts every region by one pixel right and down
    (``"thesis-code"``). ``"corrected"`` dilates with the mirrored anchor, which makes the pair a
    true morphological opening: a region that survives the erosion comes back where it was.
    """
    ycrcb = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb)
    binary = cv2.inRange(ycrcb, np.array(skin.ycrcb_min, np.uint8), np.array(skin.ycrcb_max, np.uint8))
    kw, kh = skin.kernel
    kernel = np.ones((kh, kw), np.uint8)
    if check_convention(convention) == "thesis-code":
        return cv2.dilate(cv2.erode(binary, kernel), kernel)
    eroded = cv2.erode(binary, kernel, anchor=(kw // 2, kh // 2))
    return cv2.dilate(eroded, kernel, anchor=(kw - 1 - kw // 2, kh - 1 - kh // 2))


def warp_mask_into_crop(mask: np.ndarray, H: np.ndarray, crop_size: int,
                        convention: Convention = "corrected") -> np.ndarray:
    """The reference mask warped by ``H`` (reference -> crop) onto the crop: nearest-neighbour
    (``"corrected"``, 0/255) or OpenCV's default linear interpolation (``"thesis-code"``: edge
    pixels take grey values, and any value above 0 selects the pixel)."""
    if check_convention(convention) == "thesis-code":
        return warp_perspective_fixed_point(mask, H, (crop_size, crop_size))
    return cv2.warpPerspective(mask, H, (crop_size, crop_size), flags=cv2.INTER_NEAREST)


def object_in_reference_pose(crop: np.ndarray, H: np.ndarray, mask: np.ndarray,
                             convention: Convention = "corrected") -> np.ndarray:
    """Mask the object in the crop and warp it back onto its reference pose.

    Parameters
    ----------
    crop : ndarray
        BGR crop around the detected tag (the thesis's 500x500).
    H : ndarray, shape (3, 3)
        Homography from reference-image pixels to crop pixels.
    mask : ndarray
        The reference mask, 0/255, in reference pose; it also sets the output size.

    Returns
    -------
    ndarray
        BGR image of the reference's size: the observed object in reference pose, black elsewhere.
        The author's code (``"thesis-code"``) warps the masked crop back through ``inv(H)`` as
        is; ``"corrected"`` applies the reference mask once more so the resampled mask edge does
        not leak background into the grasp.
    """
    warped_mask = warp_mask_into_crop(mask, H, crop.shape[0], convention)
    masked = cv2.bitwise_and(crop, crop, mask=warped_mask)
    height, width = mask.shape[:2]
    if convention == "thesis-code":
        return warp_perspective_fixed_point(masked, cv2.invert(H)[1], (width, height))
    back = cv2.warpPerspective(masked, H, (width, height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    return cv2.bitwise_and(back, back, mask=mask)


def mask_regions(binary: np.ndarray, min_area: float = 0.0) -> list[np.ndarray]:
    """External contours of a 0/255 image larger than ``min_area`` px², largest first."""
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return sorted((c for c in contours if cv2.contourArea(c) > min_area), key=cv2.contourArea, reverse=True)


def skin_regions(object_image: np.ndarray, skin: SkinRange = SkinRange(), min_area: float = 0.0,
                 convention: Convention = "corrected") -> list[np.ndarray]:
    """External contours of the skin regions of a masked object larger than ``min_area`` px²,
    largest first (the first is the grasp)."""
    return mask_regions(segment_skin(object_image, skin, convention), min_area)


def grasp_from_contour(contour: np.ndarray) -> Grasp:
    """The rotated rectangle (``cv2.minAreaRect``) of a skin contour, angle in ``(0, 90]``."""
    (cx, cy), (w, h), angle = cv2.minAreaRect(contour)
    width, height, angle = normalise_rectangle(float(w), float(h), float(angle))
    return Grasp(centre=np.array([cx, cy]), width=width, height=height, angle=angle, contour=contour)


def find_grasp(object_image: np.ndarray, skin: SkinRange = SkinRange(),
               min_area: float = 0.0, convention: Convention = "corrected") -> Grasp | None:
    """The largest skin region of a masked object as a rotated rectangle, or ``None`` (no skin).

    ``min_area`` (px² of contour) discards specks; the thesis kept any region (0).
    """
    regions = skin_regions(object_image, skin, min_area, convention)
    return grasp_from_contour(regions[0]) if regions else None


def draw_grasp(object_image: np.ndarray, grasp, colour=(0, 0, 255)) -> np.ndarray:
    """A copy of a masked object (reference pose) with the grasp's rotated rectangle and centre
    (BGR ``colour``, OpenCV drawing: no matplotlib)."""
    out = object_image.copy()
    cv2.drawContours(out, [np.round(grasp.box_points()).astype(np.int32)], 0, colour, 2)
    cv2.circle(out, tuple(int(v) for v in grasp.centre), 4, colour, -1)
    return out
