"""The direct libjpeg-turbo decode gives OpenCV's pixels, on every kind of JPEG and every real one."""
from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest

from handoverlib.imageio import decode_image, decode_jpeg_direct


def _picture(rng, shape=(120, 160)) -> np.ndarray:
    base = cv2.GaussianBlur(rng.integers(0, 256, (*shape, 3), dtype=np.uint8), (0, 0), 3)
    return cv2.addWeighted(base, 0.7, rng.integers(0, 256, (*shape, 3), dtype=np.uint8), 0.3, 0)


def _opencv(data: bytes, grayscale: bool) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE if grayscale else cv2.IMREAD_COLOR)


JPEG_KINDS = {
    "4:2:0": [cv2.IMWRITE_JPEG_QUALITY, 90],
    "4:2:2": [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422],
    "4:4:4": [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444],
    "progressive": [cv2.IMWRITE_JPEG_PROGRESSIVE, 1],
    "restart markers": [cv2.IMWRITE_JPEG_RST_INTERVAL, 4],
    "quality 20": [cv2.IMWRITE_JPEG_QUALITY, 20],
}


@pytest.mark.parametrize("kind", [*JPEG_KINDS, "grey"])
@pytest.mark.parametrize("grayscale", [False, True])
def test_direct_decode_gives_opencvs_pixels(kind, grayscale, rng):
    picture = _picture(rng, (123, 157))           # sizes that are not whole blocks
    if kind == "grey":
        ok, encoded = cv2.imencode(".jpg", cv2.cvtColor(picture, cv2.COLOR_BGR2GRAY))
    else:
        ok, encoded = cv2.imencode(".jpg", picture, JPEG_KINDS[kind])
    data = encoded.tobytes()
    direct = decode_jpeg_direct(data, grayscale=grayscale)
    assert direct is not None, "the direct decode refused a plain JPEG"
    expected = _opencv(data, grayscale)
    assert direct.shape == expected.shape and np.array_equal(direct, expected)
    assert np.array_equal(decode_image(data, grayscale=grayscale), expected)


def _with_exif_orientation(data: bytes, orientation: int) -> bytes:
    """The JPEG with an EXIF block (APP1) holding only the orientation tag (0x0112)."""
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1)
    tiff += struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0) + struct.pack("<I", 0)
    payload = b"Exif\x00\x00" + tiff
    return data[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + data[2:]


@pytest.mark.parametrize("grayscale", [False, True])
def test_exif_orientation_is_applied_as_opencv_does(grayscale, rng):
    data = _with_exif_orientation(cv2.imencode(".jpg", _picture(rng))[1].tobytes(), orientation=6)
    expected = _opencv(data, grayscale)
    assert expected.shape[:2] == (160, 120), "OpenCV no longer turns by EXIF: revisit decode_jpeg_direct"
    assert decode_jpeg_direct(data, grayscale=grayscale) is None
    assert np.array_equal(decode_image(data, grayscale=grayscale), expected)


def test_damaged_entropy_data_falls_back_to_opencv(rng):
    data = bytearray(cv2.imencode(".jpg", _picture(rng, (240, 320)))[1].tobytes())
    middle = len(data) // 2
    data[middle:middle + 40] = bytes(range(0x30, 0x58))       # no 0xFF: the file's structure holds
    data = bytes(data)
    assert decode_jpeg_direct(data) is None
    assert np.array_equal(decode_image(data), _opencv(data, False))


def test_every_thesis_jpeg_decodes_to_opencvs_pixels(thesis_data):
    files = sorted(p for p in thesis_data.rglob("*") if p.suffix.lower() in (".jpg", ".jpeg"))
    assert files, f"no JPEG under {thesis_data}"
    direct = 0
    for path in files:
        data = path.read_bytes()
        direct += decode_jpeg_direct(data) is not None
        for grayscale in (False, True):
            assert np.array_equal(decode_image(data, name=str(path), grayscale=grayscale),
                                  _opencv(data, grayscale)), (path, grayscale)
    assert direct >= 0.9 * len(files), f"only {direct} of {len(files)} thesis JPEGs took the direct decode"


@pytest.mark.parametrize("view", ["flipped", "flipped grey", "every other column", "empty", "already contiguous"])
def test_contiguous_copies_any_view_to_the_same_pixels(view, rng):
    from handoverlib.imageio import contiguous

    picture = _picture(rng, (60, 80))
    image = {"flipped": picture[5:50, ::-1][:, 3:70], "flipped grey": picture[..., 1][:, ::-1],
             "every other column": picture[:, ::2], "empty": picture[:, ::-1][:, 10:10],
             "already contiguous": picture}[view]
    out = contiguous(image)
    assert out.flags["C_CONTIGUOUS"] and out.shape == image.shape and np.array_equal(out, image)
    if view == "already contiguous":
        assert out is image
