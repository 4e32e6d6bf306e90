"""Homographies and the object's in-plane rotation (thesis section 3.3.2, Listing 3.1).

Angles are in the image plane of the flipped frame (x right, y down): a positive angle turns +x
towards +y, i.e. clockwise as the picture is shown. Functions return radians; features convert.

Two conventions, one switch (``convention``):

``"thesis-code"``
    Listing 3.1 applied to the homography from reference-image pixels to the 500x500 crop around
    the tag, as the author's code did. Corner noise leaves small perspective terms in that
    homography which the destination translation (hundreds of px) multiplies into its first
    column: errors of a degree or two, up to several.
``"corrected"`` (default)
    The same Listing 3.1 on the homography expressed in coordinates centred on the reference tag
    and on the detected tag, which removes that coupling (median error about 0.1 degree).
"""
from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from handoverlib.errors import DegenerateHomographyError
from handoverlib.imageio import contiguous

Convention = Literal["corrected", "thesis-code"]
CONVENTIONS: tuple[str, ...] = ("corrected", "thesis-code")


def check_convention(convention: str) -> str:
    """Return ``convention`` or raise ``ValueError`` naming the allowed ones."""
    if convention not in CONVENTIONS:
        raise ValueError(f"unknown convention {convention!r}: use one of {CONVENTIONS}")
    return convention


def translation(dx: float, dy: float) -> np.ndarray:
    """3x3 homogeneous translation by (dx, dy)."""
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])


def fit_homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Homography mapping the 4 points ``src`` onto ``dst`` (both shape (4, 2), px).

    Raises
    ------
    DegenerateHomographyError
        The points are collinear or repeated, or the fit is not finite or not invertible.
    """
    src = np.asarray(src, np.float64).reshape(-1, 2)
    dst = np.asarray(dst, np.float64).reshape(-1, 2)
    for name, pts in (("source", src), ("destination", dst)):
        if abs(cv2.contourArea(pts.astype(np.float32))) < 1.0:
            raise DegenerateHomographyError(f"{name} corners enclose no area: {pts.round(2).tolist()}")
    H, _ = cv2.findHomography(src, dst)
    if H is None or not np.all(np.isfinite(H)) or abs(np.linalg.det(H)) < 1e-12:
        raise DegenerateHomographyError("cv2.findHomography found no invertible homography")
    return H / H[2, 2]


def rotation_matrix_from_homography(H: np.ndarray) -> np.ndarray:
    """The thesis's Listing 3.1: a 3x3 rotation from a homography.

    Normalise by the norm of the first column, take the first two columns as the first two axes,
    their cross product as the third, and project onto the nearest rotation by SVD.
    """
    H = np.asarray(H, np.float64) / np.linalg.norm(H[:, 0])
    c1, c2 = H[:, 0], H[:, 1]
    R = np.column_stack([c1, c2, np.cross(c1, c2)])
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def z_rotation(H: np.ndarray) -> float:
    """``atan2(R10, R00)`` of the Listing 3.1 rotation of ``H``, radians in (-pi, pi]."""
    R = rotation_matrix_from_homography(H)
    return float(np.arctan2(R[1, 0], R[0, 0]))


def centred_homography(H: np.ndarray, src_centre: np.ndarray, dst_centre: np.ndarray) -> np.ndarray:
    """``H`` expressed in coordinates centred on ``src_centre`` (input) and ``dst_centre`` (output)."""
    Hc = translation(-dst_centre[0], -dst_centre[1]) @ H @ translation(src_centre[0], src_centre[1])
    return Hc / Hc[2, 2]


def object_rotation(H: np.ndarray, src_centre: np.ndarray, dst_centre: np.ndarray,
                    convention: Convention = "corrected") -> float:
    """In-plane rotation of the object from reference pose to frame, radians in (-pi, pi].

    Parameters
    ----------
    H : ndarray, shape (3, 3)
        Homography from reference-image pixels to the crop around the detected tag.
    src_centre, dst_centre : ndarray, shape (2,)
        Tag centre in the reference image and in the crop (used by ``"corrected"``).
    convention : {"corrected", "thesis-code"}
        See the module docstring.
    """
    if check_convention(convention) == "thesis-code":
        return z_rotation(H)
    return z_rotation(centred_homography(H, src_centre, dst_centre))


def crop_around(image: np.ndarray, centre: np.ndarray, size: int) -> tuple[np.ndarray, tuple[int, int]]:
    """A ``size`` x ``size`` crop centred on ``centre`` (x, y), zero-padded where it leaves the image.

    Returns the crop and its top-left corner ``(x0, y0)`` in image coordinates (may be negative).
    The thesis code cropped with ``centre - size / 2`` and failed near the border; this pads.
    """
    x0, y0 = int(round(centre[0])) - size // 2, int(round(centre[1])) - size // 2
    rows, cols = image.shape[:2]
    crop = np.zeros((size, size) + image.shape[2:], image.dtype)
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x0 + size, cols), min(y0 + size, rows)
    if sx1 > sx0 and sy1 > sy0:
        crop[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = contiguous(image[sy0:sy1, sx0:sx1])
    return crop, (x0, y0)


def warp_perspective_fixed_point(image: np.ndarray, M: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``cv2.warpPerspective(image, M, size)`` (bilinear, black border) as OpenCV 4.6 computes it.

    OpenCV up to 4.10 quantised each source position to 1/32 px and interpolated with 15-bit
    fixed-point weights; the pinned OpenCV (5.1) computes the warp differently, so edge pixels
    of a warped mask differ (326 of the 250 000 of one 500x500 crop), which is enough to move a
    grasp. This builds the old position map exactly (OpenCV's 32x16-pixel blocks, the source
    position rounded half to even on the 1/32 grid) and hands it to ``cv2.remap``'s fixed-point
    path, which has not changed. The author's extractor ran with such an OpenCV.

    Parameters
    ----------
    image : ndarray
        Source image (any channels, ``uint8``).
    M : ndarray, shape (3, 3)
        Source -> destination homography (inverted here, as ``warpPerspective`` does).
    size : (int, int)
        Destination (width, height), px.
    """
    inverse = cv2.invert(np.asarray(M, np.float64))[1].ravel()
    width, height = size
    block_w = min(1024 // min(16, height), width)             # OpenCV's BLOCK_SZ = 32 layout
    xs = np.arange(width)
    starts = (xs // block_w) * block_w
    offsets = (xs - starts).astype(np.float64)
    ys = np.arange(height, dtype=np.float64)[:, None]
    x0 = inverse[0] * starts + inverse[1] * ys + inverse[2]
    y0 = inverse[3] * starts + inverse[4] * ys + inverse[5]
    w = inverse[6] * starts + inverse[7] * ys + inverse[8] + inverse[6] * offsets
    with np.errstate(divide="ignore"):
        w = np.where(w != 0, 32.0 / w, 0.0)
    limits = (-2.0 ** 31, 2.0 ** 31 - 1)
    X = np.rint(np.clip((x0 + inverse[0] * offsets) * w, *limits)).astype(np.int64)
    Y = np.rint(np.clip((y0 + inverse[3] * offsets) * w, *limits)).astype(np.int64)
    whole = np.stack([np.clip(X >> 5, -32768, 32767), np.clip(Y >> 5, -32768, 32767)], -1).astype(np.int16)
    fraction = ((Y & 31) * 32 + (X & 31)).astype(np.uint16)
    return cv2.remap(image, whole, fraction, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
