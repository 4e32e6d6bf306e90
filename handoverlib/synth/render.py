"""Small rendering helpers: AprilTag markers and pasting an object into a frame by a homography.

Used by the synthetic study and by the tests that need frames with a known truth.
"""
from __future__ import annotations

import cv2
import numpy as np

from handoverlib import thesis

_DICTIONARIES = {"tag36h11": cv2.aruco.DICT_APRILTAG_36h11}


def tag_marker(tag_id: int, size: int, family: str = thesis.TAG_FAMILY) -> np.ndarray:
    """The marker of ``tag_id`` as a grey ``uint8`` square of ``size`` px (black border included).

    The pixels come from OpenCV's exact copy of the AprilTag family; place it on a white
    surround (at least one cell wide) for it to be detectable.
    """
    dictionary = cv2.aruco.getPredefinedDictionary(_DICTIONARIES[family])
    return cv2.aruco.generateImageMarker(dictionary, int(tag_id), int(size))


def similarity_homography(theta: float, scale: float, src_centre, dst_centre,
                          perspective: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Homography that rotates by ``theta`` (radians, +x towards +y), scales by ``scale`` about
    ``src_centre`` and moves it to ``dst_centre``; ``perspective`` adds a small tilt (the
    bottom-row terms, per px, about the source centre).
    """
    c, s = np.cos(theta), np.sin(theta)
    A = np.array([[scale * c, -scale * s, 0.0], [scale * s, scale * c, 0.0],
                  [perspective[0], perspective[1], 1.0]])
    to_origin = np.array([[1, 0, -src_centre[0]], [0, 1, -src_centre[1]], [0, 0, 1.0]])
    to_dst = np.array([[1, 0, dst_centre[0]], [0, 1, dst_centre[1]], [0, 0, 1.0]])
    H = to_dst @ A @ to_origin
    return H / H[2, 2]


def warped_bounds(H: np.ndarray, size: tuple[int, int], frame_size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Pixel box ``(x0, y0, x1, y1)`` of an image of ``size`` (w, h) warped by ``H``, clipped to
    ``frame_size`` (w, h); ``None`` when it falls outside."""
    w, h = size
    corners = cv2.perspectiveTransform(np.array([[[0, 0], [w, 0], [w, h], [0, h]]], np.float64), H)[0]
    x0, y0 = np.floor(corners.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(corners.max(axis=0)).astype(int) + 2
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, frame_size[0]), min(y1, frame_size[1])
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def paste_warped(frame: np.ndarray, image: np.ndarray, mask: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``frame`` with ``image`` warped by ``H`` pasted where the warped ``mask`` is set.

    The mask is used as a soft alpha (anti-aliased edge); only the warped image's bounding box
    is touched, so pasting a small object into a 1080p frame is cheap.
    """
    out = frame.copy()
    box = warped_bounds(H, (image.shape[1], image.shape[0]), (frame.shape[1], frame.shape[0]))
    if box is None:
        return out
    x0, y0, x1, y1 = box
    Hb = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1.0]]) @ H
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(image, Hb, size, flags=cv2.INTER_LINEAR).astype(np.float32)
    alpha = cv2.warpPerspective(mask, Hb, size, flags=cv2.INTER_LINEAR).astype(np.float32) / 255.0
    if frame.ndim == 3:
        alpha = alpha[..., None]
    region = out[y0:y1, x0:x1].astype(np.float32)
    out[y0:y1, x0:x1] = np.clip(region * (1 - alpha) + warped * alpha + 0.5, 0, 255).astype(np.uint8)
    return out


def encode_jpeg(image: np.ndarray, quality: int = 90) -> bytes:
    """JPEG bytes of ``image`` at ``quality``."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return buf.tobytes()


def ycrcb_to_bgr(ycrcb: tuple[int, int, int]) -> tuple[int, int, int]:
    """A single YCrCb colour as BGR (OpenCV's conversion)."""
    pixel = np.array([[ycrcb]], np.uint8)
    return tuple(int(v) for v in cv2.cvtColor(pixel, cv2.COLOR_YCrCb2BGR)[0, 0])


#: A skin tone in the middle of the thesis's fixed YCrCb range (Cr, Cb centred), as BGR.
SKIN_BGR = ycrcb_to_bgr((170, 153, 102))


def bar_object(tag_id: int, *, body: tuple[int, int] = (140, 380), colour=(160, 90, 40),
               tag_px: int = 64, size: int = 500) -> tuple[np.ndarray, np.ndarray]:
    """A plain reference object: a coloured bar of ``body`` (w, h) px on black with its tag in
    the middle on a white label; returns flipped ``(image, mask)`` of ``size`` x ``size``."""
    image = np.zeros((size, size, 3), np.uint8)
    mask = np.zeros((size, size), np.uint8)
    w, h = body
    x0, y0 = (size - w) // 2, (size - h) // 2
    cv2.rectangle(image, (x0, y0), (x0 + w - 1, y0 + h - 1), colour, cv2.FILLED)
    cv2.rectangle(mask, (x0, y0), (x0 + w - 1, y0 + h - 1), 255, cv2.FILLED)
    label = tag_px + 2 * (tag_px // 8)
    l0 = (size - label) // 2
    image[l0:l0 + label, l0:l0 + label] = 255
    t0 = (size - tag_px) // 2
    image[t0:t0 + tag_px, t0:t0 + tag_px] = tag_marker(tag_id, tag_px)[..., None]
    return image, mask
