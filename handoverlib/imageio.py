"""Reading images with named errors instead of ``None``.

OpenCV's ``imread`` returns ``None`` for a missing or unreadable file and silently decodes a
truncated JPEG into a half-grey picture. These helpers raise
:class:`~handoverlib.errors.UnreadableImageError` instead, naming the file and the problem.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from handoverlib.errors import UnreadableImageError

_JPEG_SOI = b"\xff\xd8"
_JPEG_EOI = b"\xff\xd9"


def decode_image(data: bytes, *, name: str = "<bytes>", grayscale: bool = False) -> np.ndarray:
    """Decode encoded image bytes (JPEG, PNG, ...) into a BGR (or grey) ``uint8`` array.

    Raises
    ------
    UnreadableImageError
        Empty data, a JPEG without its end-of-image marker (truncated), or undecodable bytes.
    """
    if not data:
        raise UnreadableImageError(f"{name}: empty file")
    if data[:2] == _JPEG_SOI and _JPEG_EOI not in data[-64:]:
        raise UnreadableImageError(f"{name}: truncated JPEG (no end-of-image marker)")
    flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
    image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if image is None:
        raise UnreadableImageError(f"{name}: not a decodable image")
    return image


def read_image(path: str | Path, *, grayscale: bool = False, mirrored: bool = False) -> np.ndarray:
    """Read an image file; flip it horizontally first when it is stored ``mirrored`` (Kinect).

    Parameters
    ----------
    path : path-like
        Image file.
    grayscale : bool
        Read as one channel instead of BGR.
    mirrored : bool
        The file holds a mirrored picture (every Kinect frame, capture and thesis reference
        image): return it flipped around the vertical axis, the orientation all coordinates in
        handoverlib refer to.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UnreadableImageError(f"{path}: {exc.strerror or exc}") from exc
    image = decode_image(data, name=str(path), grayscale=grayscale)
    return cv2.flip(image, 1) if mirrored else image


def write_image(path: str | Path, image: np.ndarray, *, mirrored: bool = False,
                jpeg_quality: int = 95) -> None:
    """Write an image, mirrored on disk when ``mirrored`` (the inverse of :func:`read_image`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = cv2.flip(image, 1) if mirrored else image
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if path.suffix.lower() in (".jpg", ".jpeg") else []
    ok, buf = cv2.imencode(path.suffix, out, params)
    if not ok:
        raise UnreadableImageError(f"{path}: OpenCV could not encode the image")
    path.write_bytes(buf.tobytes())
