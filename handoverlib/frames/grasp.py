"""The giver's grasp: skin colour inside the masked object, as a rotated rectangle.

Everything here works in the **reference pose**: the object's crop is warped back onto its
reference image, so grasp coordinates are pixels of the (flipped) reference image and compare
directly with the object's centre from ``objects.db``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib import thesis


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

    ``angle`` is ``cv2.minAreaRect``'s angle in degrees (OpenCV >= 4.5: in (0, 90]).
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


def segment_skin(image: np.ndarray, skin: SkinRange = SkinRange()) -> np.ndarray:
    """Skin pixels of a BGR image as ``uint8`` 0/255, after the erode/dilate clean-up.

    The thesis eroded and dilated with the same 4x4 kernel and OpenCV's default anchor, which,
    for an even kernel, shifts every region by one pixel right and down. Here the dilation uses
    the mirrored anchor, which makes the pair a true morphological opening: a region that
    survives the erosion comes back exactly where it was.
    """
    ycrcb = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb)
    binary = cv2.inRange(ycrcb, np.array(skin.ycrcb_min, np.uint8), np.array(skin.ycrcb_max, np.uint8))
    kw, kh = skin.kernel
    kernel = np.ones((kh, kw), np.uint8)
    eroded = cv2.erode(binary, kernel, anchor=(kw // 2, kh // 2))
    return cv2.dilate(eroded, kernel, anchor=(kw - 1 - kw // 2, kh - 1 - kh // 2))


def warp_mask_into_crop(mask: np.ndarray, H: np.ndarray, crop_size: int) -> np.ndarray:
    """The reference mask warped by ``H`` (reference -> crop) onto the crop, 0/255."""
    return cv2.warpPerspective(mask, H, (crop_size, crop_size), flags=cv2.INTER_NEAREST)


def object_in_reference_pose(crop: np.ndarray, H: np.ndarray, mask: np.ndarray) -> np.ndarray:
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
        The thesis warped the masked crop back as is; the reference mask is applied once more
        here so the resampled mask edge does not leak background into the grasp.
    """
    warped_mask = warp_mask_into_crop(mask, H, crop.shape[0])
    masked = cv2.bitwise_and(crop, crop, mask=warped_mask)
    height, width = mask.shape[:2]
    back = cv2.warpPerspective(masked, H, (width, height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    return cv2.bitwise_and(back, back, mask=mask)


def mask_regions(binary: np.ndarray, min_area: float = 0.0) -> list[np.ndarray]:
    """External contours of a 0/255 image larger than ``min_area`` px², largest first."""
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return sorted((c for c in contours if cv2.contourArea(c) > min_area), key=cv2.contourArea, reverse=True)


def skin_regions(object_image: np.ndarray, skin: SkinRange = SkinRange(), min_area: float = 0.0) -> list[np.ndarray]:
    """External contours of the skin regions of a masked object larger than ``min_area`` px²,
    largest first (the first is the grasp)."""
    return mask_regions(segment_skin(object_image, skin), min_area)


def grasp_from_contour(contour: np.ndarray) -> Grasp:
    """The rotated rectangle (``cv2.minAreaRect``) of a skin contour."""
    (cx, cy), (w, h), angle = cv2.minAreaRect(contour)
    return Grasp(centre=np.array([cx, cy]), width=float(w), height=float(h), angle=float(angle),
                 contour=contour)


def find_grasp(object_image: np.ndarray, skin: SkinRange = SkinRange(),
               min_area: float = 0.0) -> Grasp | None:
    """The largest skin region of a masked object as a rotated rectangle, or ``None`` (no skin).

    ``min_area`` (px² of contour) discards specks; the thesis kept any region (0).
    """
    regions = skin_regions(object_image, skin, min_area)
    return grasp_from_contour(regions[0]) if regions else None
