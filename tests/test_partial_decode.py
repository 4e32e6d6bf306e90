"""decode_region gives a full decode's pixels inside its box, on every kind of JPEG OpenCV writes,
the twin's frames and the thesis's JPEGs, and keeps every rejection of decode_image."""
from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest

from handoverlib.errors import UnreadableImageError
from handoverlib.imageio import _decode_partial, decode_image, decode_region, partial_decode_available

JPEG_KINDS = {
    "4:2:0": [cv2.IMWRITE_JPEG_QUALITY, 90],
    "4:2:2": [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422],
    "4:4:4": [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444],
    "restart markers": [cv2.IMWRITE_JPEG_RST_INTERVAL, 4],
    "quality 20": [cv2.IMWRITE_JPEG_QUALITY, 20],
    "optimised Huffman": [cv2.IMWRITE_JPEG_OPTIMIZE, 1],
}


def _picture(rng, shape=(123, 157)) -> np.ndarray:
    base = cv2.GaussianBlur(rng.integers(0, 256, (*shape, 3), dtype=np.uint8), (0, 0), 3)
    return cv2.addWeighted(base, 0.7, rng.integers(0, 256, (*shape, 3), dtype=np.uint8), 0.3, 0)


def _boxes(rng, width: int, height: int, n: int = 12) -> list[tuple[int, int, int, int]]:
    """The whole image, single pixels at the corners, boxes on and off the 8 and 16 px grid, random ones."""
    boxes = [(0, 0, width, height), (0, 0, 1, 1), (width - 1, height - 1, width, height),
             (16, 16, min(width, 48), min(height, 48)), (15, 17, min(width, 49), min(height, 47)),
             (1, 0, width - 1, height)]
    for _ in range(n):
        x0, y0 = int(rng.integers(0, width - 1)), int(rng.integers(0, height - 1))
        boxes.append((x0, y0, int(rng.integers(x0 + 1, width + 1)), int(rng.integers(y0 + 1, height + 1))))
    return boxes


def _assert_region(data: bytes, box, full: np.ndarray, fast: bool, to_bottom: bool = True) -> None:
    x0, y0, x1, y1 = box
    region = decode_region(data, box, to_bottom=to_bottom)
    assert region.shape == (y1 - y0, x1 - x0, 3)
    assert np.array_equal(region, full[y0:y1, x0:x1]), box
    taken = _decode_partial(data, box, None, to_bottom)
    assert (taken is not None) == fast, f"the fast path {'refused' if fast else 'took'} {box}"


def test_the_bundled_library_loads():
    assert partial_decode_available(), "libturbojpeg of the pinned turbojpeg wheel did not load"


@pytest.mark.parametrize("to_bottom", [True, False])       # False: the decode stops at the box's last row
@pytest.mark.parametrize("kind", [*JPEG_KINDS, "grey"])
def test_every_kind_opencv_writes_gives_a_full_decodes_pixels(kind, to_bottom, rng):
    picture = _picture(rng)                       # a size that is not whole blocks
    if kind == "grey":
        data = cv2.imencode(".jpg", cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY))[1].tobytes()
    else:
        data = cv2.imencode(".jpg", picture, JPEG_KINDS[kind])[1].tobytes()
    full = decode_image(data)
    for box in _boxes(rng, full.shape[1], full.shape[0]):
        _assert_region(data, box, full, fast=True, to_bottom=to_bottom)


def test_a_jpeg_cut_short_below_the_box_is_refused_only_when_decoded_to_the_bottom(rng):
    data = cv2.imencode(".jpg", _picture(rng, (480, 320)))[1].tobytes()
    full = decode_image(data)
    cut = data[:len(data) * 3 // 4] + b"\xff\xd9"           # the last quarter of the scan lost
    box = (40, 16, 200, 120)                                 # well above the cut
    with pytest.raises(UnreadableImageError):
        decode_region(cut, box)
    region = decode_region(cut, box, to_bottom=False)        # damage below the box goes unnoticed
    assert np.array_equal(region, full[16:120, 40:200])


def test_the_region_lands_in_its_place_in_out(rng):
    data = cv2.imencode(".jpg", _picture(rng, (200, 300)))[1].tobytes()
    full = decode_image(data)
    out = np.full((200, 300, 3), 7, np.uint8)
    region = decode_region(data, (33, 41, 170, 120), out=out)
    assert np.shares_memory(region, out) and np.array_equal(region, full[41:120, 33:170])
    assert np.array_equal(out[41:120, 33:170], full[41:120, 33:170])
    assert (out[:41] == 7).all(), "rows above the box were written"
    with pytest.raises(ValueError, match="out must be"):
        decode_region(data, (0, 0, 10, 10), out=np.zeros((200, 301, 3), np.uint8))


@pytest.mark.parametrize("kind", ["progressive", "png", "exif orientation", "damaged scan"])
def test_what_the_fast_path_refuses_is_decoded_whole_and_cut(kind, rng):
    picture = _picture(rng, (240, 320))
    if kind == "progressive":
        data = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])[1].tobytes()
    elif kind == "png":
        data = cv2.imencode(".png", picture)[1].tobytes()
    elif kind == "exif orientation":              # OpenCV turns the picture by it
        plain = cv2.imencode(".jpg", picture)[1].tobytes()
        tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1)
        tiff += struct.pack("<HHIHH", 0x0112, 3, 1, 6, 0) + struct.pack("<I", 0)
        payload = b"Exif\x00\x00" + tiff
        data = plain[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + plain[2:]
    else:                                         # as test_imageio's: a warning for libjpeg
        damaged = bytearray(cv2.imencode(".jpg", picture)[1].tobytes())
        middle = len(damaged) // 2
        damaged[middle:middle + 40] = bytes(range(0x30, 0x58))
        data = bytes(damaged)
    full = decode_image(data)
    for box in _boxes(rng, full.shape[1], full.shape[0], n=4):
        x0, y0, x1, y1 = box
        assert np.array_equal(decode_region(data, box), full[y0:y1, x0:x1]), (kind, box)
        if kind != "damaged scan":               # a damaged scan libjpeg does not warn of decodes alike
            assert _decode_partial(data, box, None) is None


def _rejections(rng) -> dict[str, bytes]:
    data = cv2.imencode(".jpg", _picture(rng, (240, 320)))[1].tobytes()
    huge, sof = bytearray(data), data.index(b"\xff\xc0")
    huge[sof + 5:sof + 9] = struct.pack(">HH", 20000, 20000)
    return {"empty": b"", "not an image": b"GIF89a" + bytes(100), "no end marker": data[:-200],
            "cut short, end marker appended": data[:len(data) * 2 // 3] + b"\xff\xd9",
            "above the size limits": bytes(huge)}


@pytest.mark.parametrize("kind", ["empty", "not an image", "no end marker", "cut short, end marker appended",
                                  "above the size limits"])
def test_every_rejection_of_decode_image_is_kept(kind, rng):
    data = _rejections(rng)[kind]
    with pytest.raises(UnreadableImageError) as full:
        decode_image(data, name="frame.jpg")
    with pytest.raises(UnreadableImageError) as region:
        decode_region(data, (0, 0, 10, 10), name="frame.jpg")
    assert str(region.value) == str(full.value)


@pytest.mark.parametrize("box", [(0, 0, 0, 10), (5, 5, 4, 10), (-1, 0, 10, 10), (0, 0, 321, 10), (0, 0, 10, 241),
                                 (0.5, 0, 10, 10), (0, 0, 10)])
def test_a_box_that_is_not_one_inside_the_image_is_a_value_error(box, rng):
    data = cv2.imencode(".jpg", _picture(rng, (240, 320)))[1].tobytes()
    with pytest.raises(ValueError, match="box"):
        decode_region(data, box)


def test_the_twins_frames_give_a_full_decodes_pixels(ci_study, rng):
    frames = [f for s in ci_study.sessions for f in s.frames()][::9]
    assert frames
    for path in frames:
        data = path.read_bytes()
        full = decode_image(data, name=str(path))
        height, width = full.shape[:2]
        # the ROI and the 500 px crop about it (x mirrored: the ROI is centred), and random boxes
        boxes = [(width // 2 - 425, height // 2 - 350, width // 2 + 425, height),
                 (width // 2 - 175, height // 2 - 100, width // 2 + 175, height // 2 + 300)]
        for box in boxes + _boxes(rng, width, height, n=3):
            _assert_region(data, box, full, fast=True)


@pytest.mark.thesis_data
def test_the_thesis_jpegs_give_a_full_decodes_pixels(thesis_data, rng):
    files = sorted(p for p in thesis_data.rglob("*") if p.suffix.lower() in (".jpg", ".jpeg"))
    assert files, f"no JPEG under {thesis_data}"
    frames = fast = 0
    for path in files:
        data = path.read_bytes()
        full = decode_image(data, name=str(path))
        height, width = full.shape[:2]
        took = _decode_partial(data, (0, 0, width, height), None) is not None
        fast += took
        frames += (width, height) == (1920, 1080)
        for box in _boxes(rng, width, height, n=2):
            x0, y0, x1, y1 = box
            assert np.array_equal(decode_region(data, box, name=str(path)), full[y0:y1, x0:x1]), (path, box)
        if (width, height) == (1920, 1080):
            assert took, f"{path}: a Kinect frame the fast path refused"
    assert frames >= 10, f"only {frames} full-size frames among the thesis's JPEGs"
