"""Reading images and other input files with named errors, bounded in size, instead of ``None``.

OpenCV's ``imread`` returns ``None`` for a missing or unreadable file, silently decodes a
truncated JPEG into a half-grey picture, allocates whatever a header claims and blocks forever on
a FIFO. These helpers raise :class:`~handoverlib.errors.UnreadableImageError` instead, naming the
file and the problem. The limits (:data:`MAX_FILE_BYTES`, :data:`MAX_IMAGE_SIDE`,
:data:`MAX_IMAGE_PIXELS`) hold for every image the package reads.
"""
from __future__ import annotations

import os
import re
import stat
import struct
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import simplejpeg

from handoverlib.errors import UnreadableImageError

#: Largest input file read, bytes (a 1080p Kinect JPEG is about 0.5 MB).
MAX_FILE_BYTES = 64 * 1024 * 1024
#: Largest side and pixel count of an image decoded (checked from its header, before decoding).
MAX_IMAGE_SIDE = 16384
MAX_IMAGE_PIXELS = 40_000_000

_JPEG_SOI = b"\xff\xd8"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# SOF markers carry the frame size; C4 (DHT), C8 (JPG) and CC (DAC) share the range but do not
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def check_output_folder(out_dir: str | Path, error=UnreadableImageError) -> Path:
    """``out_dir`` as a Path, checked (nothing made) to be a folder or a path whose nearest
    existing parent is one.

    Raises
    ------
    error
        ``out_dir``, or a parent of it, is an existing file; the message names which.
    """
    out_dir = Path(out_dir)
    for folder in (out_dir, *out_dir.parents):
        if folder.exists():
            if not folder.is_dir():
                what = "the output folder" if folder == out_dir else f"a parent of the output folder {out_dir}"
                raise error(f"{folder}: {what} is an existing file, not a folder")
            break
    return out_dir


def read_bounded(path: str | Path, limit: int = MAX_FILE_BYTES, *, error=UnreadableImageError) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    A FIFO, device (``/dev/zero``), folder or socket is refused before it is opened, so nothing
    blocks or reads without end; a symlink is followed (a loop is an error).

    Raises
    ------
    error (UnreadableImageError by default)
        Missing, not a regular file, larger than ``limit``, or unreadable; the message names the file.
    """
    path = Path(path)
    try:
        # non-blocking open, then fstat: a FIFO opens at once and is refused, even one swapped in
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise error(f"{path}: {exc.strerror or exc}") from exc
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{path}: not a regular file")
        if info.st_size > limit:
            raise error(f"{path}: {info.st_size} bytes, more than the limit of {limit}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        data = b"".join(chunks)
    except OSError as exc:
        raise error(f"{path}: {exc.strerror or exc}") from exc
    finally:
        os.close(fd)
    if len(data) > limit:
        raise error(f"{path}: more than the limit of {limit} bytes")
    return data


# in entropy-coded data 0xFF is followed by 0x00 (a stuffed byte), a restart marker or a fill byte
_MARKER_IN_SCAN = re.compile(rb"\xff[^\x00\xd0-\xd7\xff]")


def jpeg_end(data: bytes) -> int | None:
    """Offset just past the JPEG's end-of-image marker, found by walking its segments and scans;
    None when the data ends before it (truncated). Bytes after the marker (a trailer) are allowed."""
    i = 2
    n = len(data)
    while i + 2 <= n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:                      # fill byte
            i += 1
            continue
        if marker == 0xD9:
            return i + 2
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:
            i += 2
            continue
        if i + 4 > n:
            return None
        length = struct.unpack(">H", data[i + 2:i + 4])[0]
        i += 2 + length
        if marker == 0xDA:                      # entropy-coded data up to the next real marker
            found = _MARKER_IN_SCAN.search(data, i)
            if found is None:
                return None
            i = found.start()
    return None


def image_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a JPEG's frame header, a PNG's IHDR or a BMP's info header, without
    decoding; None for other formats or when no header is found."""
    if data[:8] == _PNG_SIGNATURE and len(data) >= 24:
        return struct.unpack(">II", data[16:24])
    if data[:2] == b"BM" and len(data) >= 26:
        width, height = struct.unpack("<ii", data[18:26])
        return abs(width), abs(height)
    if data[:2] != _JPEG_SOI:
        return None
    for marker, i in _header_segments(data):
        if marker in _JPEG_SOF:
            if i + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[i + 5:i + 9])
            return width, height
    return None


def colour_channels(data: bytes) -> int | None:
    """How many colour components an encoded image declares (1: greyscale, 3: colour), from a
    JPEG's frame header or a PNG's colour type; None when its header does not say (BMP, others)."""
    if data[:8] == _PNG_SIGNATURE and len(data) >= 26:
        return {0: 1, 4: 1, 2: 3, 3: 3, 6: 3}.get(data[25])        # grey, grey+alpha / RGB, palette, RGBA
    if data[:2] != _JPEG_SOI:
        return None
    for marker, i in _header_segments(data):
        if marker in _JPEG_SOF and i + 10 <= len(data):
            return data[i + 9]
    return None


def exif_orientation(data: bytes) -> int | None:
    """A JPEG's EXIF orientation tag (1-8; 1 upright, 6 and 8 a quarter turn), None without one:
    OpenCV turns the picture by it when decoding."""
    for marker, i in _header_segments(data):
        if marker != 0xE1 or data[i + 4:i + 10] != b"Exif\0\0":
            continue
        tiff = i + 10
        order = {b"II": "<", b"MM": ">"}.get(data[tiff:tiff + 2])
        if order is None or tiff + 8 > len(data):
            return None
        ifd = tiff + struct.unpack(order + "I", data[tiff + 4:tiff + 8])[0]
        if ifd + 2 > len(data):
            return None
        for k in range(min(struct.unpack(order + "H", data[ifd:ifd + 2])[0], 512)):
            entry = ifd + 2 + 12 * k
            if entry + 12 > len(data):
                return None
            if struct.unpack(order + "H", data[entry:entry + 2])[0] == 0x0112:
                return struct.unpack(order + "H", data[entry + 8:entry + 10])[0]
        return None
    return None


def _header_segments(data: bytes) -> Iterator[tuple[int, int]]:
    """``(marker, offset)`` of a JPEG's header segments, from after its start marker up to its
    first scan (``0xDA``, the last one yielded); fill bytes are skipped, and the walk stops where
    the data does not go on as segments."""
    i = 2
    while i + 4 <= len(data) and data[i] == 0xFF:
        marker = data[i + 1]
        if marker == 0xFF:
            i += 1
            continue
        yield marker, i
        if marker == 0xDA:
            return
        i += 2 + struct.unpack(">H", data[i + 2:i + 4])[0]


def _looks_cut_short(image: np.ndarray) -> bool:
    """libjpeg fills the blocks after a premature end of the entropy-coded data with mid-grey:
    the last 16 rows exactly (128, 128, 128) everywhere is that, not a photograph."""
    return image.shape[0] >= 32 and bool(np.all(image[-16:] == 128))


def decode_jpeg_direct(data: bytes, *, grayscale: bool = False) -> np.ndarray | None:
    """A JPEG decoded by libjpeg-turbo called directly (simplejpeg), BGR or grey ``uint8``.

    The same pixels as ``cv2.imdecode`` (the same library and its default, accurate DCT; checked
    by the tests on every kind of JPEG OpenCV writes and on every JPEG of the thesis's assets) in
    about 0.9x its time (``benchmarks/bench.py decode``). None when libjpeg-turbo reports the data
    as damaged or not a JPEG it decodes, and for a JPEG with an EXIF block (OpenCV turns the
    picture by its orientation): :func:`decode_image` then falls back to OpenCV, which decodes
    what it can, and its checks apply as before.
    """
    if _has_exif(data):      # OpenCV turns the picture by its EXIF orientation
        return None
    try:
        image = simplejpeg.decode_jpeg(data, colorspace="GRAY" if grayscale else "BGR")
    except ValueError:
        return None
    return image[..., 0] if grayscale else image


def _has_exif(data: bytes) -> bool:
    """Whether a JPEG's header segments (before its first scan) hold an EXIF block."""
    return any(marker == 0xE1 and data[i + 4:i + 10] == b"Exif\0\0" for marker, i in _header_segments(data))


def decode_image(data: bytes, *, name: str = "<bytes>", grayscale: bool = False) -> np.ndarray:
    """Decode encoded image bytes (JPEG, PNG or BMP) into a BGR (or grey) ``uint8`` array.

    Raises
    ------
    UnreadableImageError
        Empty data; not a JPEG, PNG or BMP (the formats whose size is checked); a header claiming more than :data:`MAX_IMAGE_SIDE` per side or
        :data:`MAX_IMAGE_PIXELS` (refused before decoding); a JPEG truncated (no end-of-image
        marker after its scans, or its last rows the decoder's mid-grey fill: the data ended early
        and an end marker was appended); undecodable bytes.
    """
    if not data:
        raise UnreadableImageError(f"{name}: empty file")
    size = image_size(data)
    if size is None:            # WebP, TIFF, ...: OpenCV would decode up to 2^30 px unchecked
        raise UnreadableImageError(f"{name}: not a JPEG, PNG or BMP image (or its header is cut off)")
    if size is not None:
        width, height = size
        if width == 0 or height == 0:
            raise UnreadableImageError(f"{name}: the header claims an empty {width}x{height} image")
        if max(width, height) > MAX_IMAGE_SIDE or width * height > MAX_IMAGE_PIXELS:
            raise UnreadableImageError(f"{name}: the header claims {width}x{height} px, above the limit of "
                                       f"{MAX_IMAGE_SIDE} px a side and {MAX_IMAGE_PIXELS} px")
    is_jpeg = data[:2] == _JPEG_SOI
    if is_jpeg and jpeg_end(data) is None:
        raise UnreadableImageError(f"{name}: truncated JPEG (it ends before its end-of-image marker)")
    image = decode_jpeg_direct(data, grayscale=grayscale) if is_jpeg else None
    if image is None:
        flags = cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR
        try:
            image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
        except cv2.error as exc:
            raise UnreadableImageError(f"{name}: not a decodable image ({str(exc).strip().splitlines()[-1]})") from exc
    if image is None:
        raise UnreadableImageError(f"{name}: not a decodable image")
    if is_jpeg and _looks_cut_short(image):
        raise UnreadableImageError(f"{name}: truncated JPEG (its data ends before the last rows)")
    return image


def contiguous(image: np.ndarray) -> np.ndarray:
    """A C-contiguous copy of ``image`` (or ``image`` itself when it already is one).

    A frame flipped by its strides is a view with a negative column stride (the extraction's
    frames, :func:`~handoverlib.study.sources.read_frames` with ``flip_view``); NumPy copies
    such a view pixel by pixel, 10x slower than OpenCV's flip of the same pixels, which is
    what this uses for it (1.0 against 0.09 ms for the 350x400 ROI). The pixels are the same.
    """
    if image.flags["C_CONTIGUOUS"]:
        return image
    if image.ndim >= 2 and image.strides[1] < 0 and image.shape[1] > 0:
        return cv2.flip(image[:, ::-1], 1)
    return np.ascontiguousarray(image)


def read_image(path: str | Path, *, grayscale: bool = False, mirrored: bool = False) -> np.ndarray:
    """Read an image file; flip it horizontally first when it is stored ``mirrored`` (Kinect).

    Parameters
    ----------
    path : path-like
        Image file: a regular file of at most :data:`MAX_FILE_BYTES` (see :func:`read_bounded`).
    grayscale : bool
        Read as one channel instead of BGR.
    mirrored : bool
        The file holds a mirrored picture (every Kinect frame, capture and thesis reference
        image): return it flipped around the vertical axis, the orientation all coordinates in
        handoverlib refer to.

    Raises
    ------
    UnreadableImageError
        See :func:`read_bounded` and :func:`decode_image`.
    """
    path = Path(path)
    image = decode_image(read_bounded(path), name=str(path), grayscale=grayscale)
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
