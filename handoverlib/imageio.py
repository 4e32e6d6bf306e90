"""Reading images and other input files with named errors, bounded in size, instead of ``None``.

OpenCV's ``imread`` returns ``None`` for a missing or unreadable file, silently decodes a
truncated JPEG into a half-grey picture, allocates whatever a header claims and blocks forever on
a FIFO. These helpers raise :class:`~handoverlib.errors.UnreadableImageError` instead, naming the
file and the problem. The limits (:data:`MAX_FILE_BYTES`, :data:`MAX_IMAGE_SIDE`,
:data:`MAX_IMAGE_PIXELS`) hold for every image the package reads.
"""
from __future__ import annotations

import ctypes
import functools
import importlib.util
import logging
import operator
import os
import re
import stat
import struct
import threading
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import simplejpeg

from handoverlib.errors import UnreadableImageError

log = logging.getLogger(__name__)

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


def _check_before_decoding(data: bytes, name: str) -> bool:
    """:func:`decode_image`'s checks of encoded bytes before any decoding; whether they are a JPEG.

    Raises
    ------
    UnreadableImageError
        Empty data, not a JPEG, PNG or BMP, a header claiming an empty image or one above the
        limits, a JPEG without its end-of-image marker.
    """
    if not data:
        raise UnreadableImageError(f"{name}: empty file")
    size = image_size(data)
    if size is None:            # WebP, TIFF, ...: OpenCV would decode up to 2^30 px unchecked
        raise UnreadableImageError(f"{name}: not a JPEG, PNG or BMP image (or its header is cut off)")
    width, height = size
    if width == 0 or height == 0:
        raise UnreadableImageError(f"{name}: the header claims an empty {width}x{height} image")
    if max(width, height) > MAX_IMAGE_SIDE or width * height > MAX_IMAGE_PIXELS:
        raise UnreadableImageError(f"{name}: the header claims {width}x{height} px, above the limit of "
                                   f"{MAX_IMAGE_SIDE} px a side and {MAX_IMAGE_PIXELS} px")
    is_jpeg = data[:2] == _JPEG_SOI
    if is_jpeg and jpeg_end(data) is None:
        raise UnreadableImageError(f"{name}: truncated JPEG (it ends before its end-of-image marker)")
    return is_jpeg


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
    is_jpeg = _check_before_decoding(data, name)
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


# ----------------------------------------------------------------------------- partial decoding
# libturbojpeg's TurboJPEG 3 API (turbojpeg.h), the constants this module uses
_TJINIT_DECOMPRESS = 1
_TJPARAM_JPEGWIDTH, _TJPARAM_JPEGHEIGHT, _TJPARAM_COLORSPACE = 5, 6, 8
_TJCS_YCbCr, _TJCS_GRAY = 1, 2
_TJPF_BGR = 1
# the frames the partial decode takes: sequential, Huffman-coded, 8-bit (SOF0, SOF1)
_SEQUENTIAL_HUFFMAN = {0xC0, 0xC1}
# luma sampling factors (h, v) of the colour layouts it takes (chroma 1x1): 4:4:4, 4:2:2, 4:2:0
_TAKEN_LUMA_SAMPLING = {(1, 1), (2, 1), (2, 2)}


class _Region(ctypes.Structure):
    """TurboJPEG's ``tjregion``: x, y, width, height, px."""

    _fields_ = [("x", ctypes.c_int), ("y", ctypes.c_int), ("w", ctypes.c_int), ("h", ctypes.c_int)]


def turbojpeg_library_path() -> Path | None:
    """The libturbojpeg shared library bundled in the ``turbojpeg`` wheel (environment.lock pins
    it), found beside its module without importing it; None when that package is not installed
    or holds no such library (the partial decode is then refused and :func:`decode_region`
    decodes whole frames)."""
    spec = importlib.util.find_spec("turbojpeg")
    if spec is None or spec.origin is None:
        return None
    site = Path(spec.origin).parent
    found = sorted(p for p in site.glob("turbojpeg*/*turbojpeg*")
                   if ".so" in p.name or p.suffix in (".dylib", ".dll"))
    return found[0] if found else None


class _TurboJpeg:
    """The TurboJPEG 3 functions of one loaded library, and one decompressor handle per thread
    (a handle is not thread-safe)."""

    def __init__(self, path: Path):
        lib = ctypes.CDLL(str(path))
        handle, size = ctypes.c_void_p, ctypes.c_size_t
        for fn, restype, argtypes in (
                ("tj3Init", handle, [ctypes.c_int]),
                ("tj3Destroy", None, [handle]),
                ("tj3DecompressHeader", ctypes.c_int, [handle, ctypes.c_char_p, size]),
                ("tj3Get", ctypes.c_int, [handle, ctypes.c_int]),
                ("tj3SetCroppingRegion", ctypes.c_int, [handle, _Region]),
                ("tj3Decompress8", ctypes.c_int, [handle, ctypes.c_char_p, size, ctypes.c_void_p, ctypes.c_int,
                                                  ctypes.c_int]),
                ("tj3GetErrorStr", ctypes.c_char_p, [handle])):
            getattr(lib, fn).restype, getattr(lib, fn).argtypes = restype, argtypes
        self.lib, self.path, self._local = lib, path, threading.local()

    def handle(self) -> int:
        """This thread's decompressor (made on first use, destroyed with the thread's state)."""
        held = getattr(self._local, "handle", None)
        if held is None:
            pointer = self.lib.tj3Init(_TJINIT_DECOMPRESS)
            if not pointer:
                raise OSError(f"{self.path}: tj3Init failed")
            held = self._local.handle = _Handle(self.lib, pointer)
        return held.pointer

    def error(self, handle: int) -> str:
        return (self.lib.tj3GetErrorStr(handle) or b"").decode(errors="replace")


class _Handle:
    def __init__(self, lib, pointer: int):
        self.lib, self.pointer = lib, pointer

    def __del__(self):
        self.lib.tj3Destroy(self.pointer)


@functools.lru_cache(maxsize=1)
def _turbojpeg() -> _TurboJpeg | None:
    """The bundled TurboJPEG library, loaded once a process; None (logged once) where it is not
    there or lacks the TurboJPEG 3 functions (an older libturbojpeg)."""
    path = turbojpeg_library_path()
    if path is None:
        log.warning("no libturbojpeg found (the turbojpeg package of environment.lock is not installed): "
                    "decode_region decodes whole images")
        return None
    try:
        return _TurboJpeg(path)
    except (OSError, AttributeError) as exc:
        log.warning("%s: not a TurboJPEG 3 library (%s): decode_region decodes whole images", path, exc)
        return None


def partial_decode_available() -> bool:
    """Whether :func:`decode_region` can decode parts of JPEGs here (the bundled libturbojpeg loads)."""
    return _turbojpeg() is not None


def _sequential_layout(data: bytes) -> tuple[int, int, int] | None:
    """``(width, height, iMCU width)`` of a JPEG the partial decode takes: sequential Huffman
    coding, 8 bits, grey (1x1) or YCbCr 4:4:4, 4:2:2 or 4:2:0 (chroma 1x1); None for any other
    (progressive, arithmetic, lossless, 12-bit, CMYK, other sampling)."""
    for marker, i in _header_segments(data):
        if marker not in _JPEG_SOF:
            continue
        if marker not in _SEQUENTIAL_HUFFMAN or i + 10 > len(data) or data[i + 4] != 8:
            return None
        height, width = struct.unpack(">HH", data[i + 5:i + 9])
        count = data[i + 9]
        if i + 10 + 3 * count > len(data):
            return None
        sampling = [(data[i + 11 + 3 * k] >> 4, data[i + 11 + 3 * k] & 15) for k in range(count)]
        if count == 1 and sampling == [(1, 1)]:
            return width, height, 8
        if count == 3 and sampling[0] in _TAKEN_LUMA_SAMPLING and sampling[1:] == [(1, 1), (1, 1)]:
            return width, height, 8 * sampling[0][0]
        return None
    return None


def _check_box(box, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """``box`` as four whole numbers, checked to be a non-empty box inside an image of ``shape``."""
    try:
        x0, y0, x1, y1 = (operator.index(v) for v in box)
    except (TypeError, ValueError):
        raise ValueError(f"a box is four whole numbers (x0, y0, x1, y1), not {box!r}") from None
    rows, cols = shape[:2]
    if not (0 <= x0 < x1 <= cols and 0 <= y0 < y1 <= rows):
        raise ValueError(f"the box (x0, y0, x1, y1) = {(x0, y0, x1, y1)} is empty or leaves the {cols}x{rows} image")
    return x0, y0, x1, y1


def _decode_partial(data: bytes, box: tuple[int, int, int, int], out: np.ndarray | None,
                    to_bottom: bool = True) -> np.ndarray | None:
    """The box of a JPEG decoded by libturbojpeg (cropped and skipped scanlines), None where the
    fast path refuses it: no library, a layout :func:`_sequential_layout` does not take, an EXIF
    block, a box outside the header's size, or any error or warning of the decoder (damaged or
    cut-short data: a premature end is a warning, as every row to the bottom is decoded unless
    not ``to_bottom``)."""
    turbo = _turbojpeg()
    layout = _sequential_layout(data) if turbo is not None and not _has_exif(data) else None
    if layout is None:
        return None
    width, height, mcu = layout
    x0, y0, x1, y1 = box
    if x1 > width or y1 > height:
        return None
    # One iMCU more on each side: the fancy upsampling of a cropped edge column would see the
    # crop's edge as the image's (its chroma repeated) and differ from a full decode there.
    # Every row down to the bottom: a cut-short scan is then a warning, refused.
    ax, bx = max(0, (x0 // mcu - 1) * mcu), min(width, (-(-x1 // mcu) + 1) * mcu)
    handle = turbo.handle()
    lib = turbo.lib
    if lib.tj3DecompressHeader(handle, data, len(data)) != 0:
        return None
    if (lib.tj3Get(handle, _TJPARAM_JPEGWIDTH), lib.tj3Get(handle, _TJPARAM_JPEGHEIGHT)) != (width, height) \
            or lib.tj3Get(handle, _TJPARAM_COLORSPACE) not in (_TJCS_YCbCr, _TJCS_GRAY):
        return None
    bottom = height if to_bottom else y1
    whole = (ax, y0, bx, bottom) == (0, 0, width, height)
    if lib.tj3SetCroppingRegion(handle, _Region(0, 0, 0, 0) if whole else _Region(ax, y0, bx - ax, bottom - y0)) != 0:
        log.debug("tj3SetCroppingRegion refused %s: %s", (ax, y0, bx, bottom), turbo.error(handle))
        return None
    if out is None:
        target = np.empty((bottom - y0, bx - ax, 3), np.uint8)
        address, pitch, view = target.ctypes.data, target.strides[0], target[:y1 - y0, x0 - ax:x1 - ax]
    else:
        address, pitch, view = out.ctypes.data + y0 * out.strides[0] + ax * 3, out.strides[0], out[y0:y1, x0:x1]
    if lib.tj3Decompress8(handle, data, len(data), address, pitch, _TJPF_BGR) != 0:
        log.debug("partial decode refused: %s", turbo.error(handle))
        return None
    return view


def decode_region(data: bytes, box: tuple[int, int, int, int], *, name: str = "<bytes>",
                  out: np.ndarray | None = None, to_bottom: bool = True) -> np.ndarray:
    """The pixels of :func:`decode_image` (BGR ``uint8``) inside ``box``, decoding little else.

    A JPEG is decoded by libturbojpeg with its rows above the box skipped and the columns
    outside it cropped (one iMCU, 8 or 16 px, kept on each side; the rows below the box are
    decoded too, so that a JPEG cut short is noticed): the same library and settings as a full
    decode, so exactly the same pixels (checked by the tests on every kind of JPEG OpenCV writes,
    the twin's frames and the thesis's JPEGs). For the ROI grown by half a 500 px crop, every row
    below it included, that took 0.68x the time of ``cv2.imdecode`` of the whole frame on the ci
    twin's 1920x1080 frames (2.46 against 3.60 ms) and 0.82x on the thesis's Kinect frames (5.21
    against 6.39 ms; their larger entropy-coded data, decoded to the bottom either way, is the
    larger share). What that fast path refuses is
    decoded whole by :func:`decode_image`, with all its checks, and cut: PNG and BMP, progressive,
    arithmetic-coded, 12-bit and CMYK JPEGs, sampling other than grey, 4:4:4, 4:2:2 and 4:2:0,
    an EXIF block (OpenCV turns by its orientation), any decoder warning or error (damaged or
    truncated data), and every JPEG where the bundled library is missing.

    Parameters
    ----------
    data : bytes
        An encoded image, as :func:`decode_image` takes.
    box : tuple of int
        ``(x0, y0, x1, y1)``, px of the image as stored (not flipped), x right, y down; ``x1``
        and ``y1`` exclusive.
    name : str
        Names the image in errors.
    out : ndarray, optional
        A writable C-contiguous ``(height, width, 3)`` ``uint8`` array of the image's size: the box
        is decoded into its place there (the pixels beside it, up to one iMCU either side and down
        to the bottom, may be overwritten too; the others are left as they were) and the returned
        array is the view ``out[y0:y1, x0:x1]``.
    to_bottom : bool
        Decode every row below the box too (default), so that a JPEG cut short or damaged
        anywhere is refused as :func:`decode_image` refuses it. False stops at the box's last
        row (0.6x the time for the twin's ROI): the box's pixels are still a full decode's, but
        damage below the box goes unnoticed.

    Returns
    -------
    ndarray, shape (y1 - y0, x1 - x0, 3)

    Raises
    ------
    UnreadableImageError
        What :func:`decode_image` raises for these bytes.
    ValueError
        ``box`` is not four whole numbers of a non-empty box inside the image, or ``out`` is not
        an array of the image's size as above.
    """
    is_jpeg = _check_before_decoding(data, name)
    width, height = image_size(data)
    turned = is_jpeg and exif_orientation(data) not in (None, 1)      # decoded turned: not the header's size
    if out is not None and (out.dtype != np.uint8 or not out.flags["C_CONTIGUOUS"] or not out.flags["WRITEABLE"]
                            or (not turned and out.shape != (height, width, 3))):
        raise ValueError(f"out must be a writable C-contiguous ({height}, {width}, 3) uint8 array, not "
                         f"{out.dtype} {out.shape}")
    if is_jpeg and not turned:
        fast = _decode_partial(data, _check_box(box, (height, width)), out, to_bottom)
        if fast is not None:
            return fast
    image = decode_image(data, name=name)
    x0, y0, x1, y1 = _check_box(box, image.shape)
    if out is None:
        return image[y0:y1, x0:x1]
    if out.shape != image.shape:
        raise ValueError(f"{name}: decoded as {image.shape[1]}x{image.shape[0]} px (turned by its EXIF "
                         f"orientation), not the size of out {out.shape}")
    out[y0:y1, x0:x1] = image[y0:y1, x0:x1]
    return out[y0:y1, x0:x1]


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
