"""The network's R,G,Depth input (thesis section 3.4, Fig 3.9): normalised depth, crops, prepared
images and their JPEG round trip.

Conventions
-----------
* Every capture and coordinate is unmirrored (:mod:`handoverlib.rgbd.capture`).
* An RG-D image is ``uint8`` in OpenCV channel order with channel 0 (where blue was) replaced by
  the normalised depth: ``[..., 0]`` depth, ``[..., 1]`` green, ``[..., 2]`` red. That is the
  layout of the thesis's prepared images (``thesis-data/test-images-sample``) as ``cv2.imread``
  returns them.
* Depth normalisation ``"max"`` is the author's code (``cv2.normalize(depth, NORM_INF)``, then
  x255): depth divided by the largest depth of the whole capture, so nearer is darker and a
  no-reading pixel stays 0 (black). ``"table"`` is a local alternative with far more grey levels
  on the object: see :func:`normalise_depth`.
* Prepared thesis images are 227x227 crops of the capture at its native scale (the author cropped
  227 px around the object, no resizing). By the author's code (``cv2.imread`` of the mirrored
  registered capture, no flip, ``cv2.imwrite``) they are stored **mirrored**; their content (new
  objects without tags or text) cannot confirm it, whereas the registered captures can: their tags
  decode only after flipping (0 of 27 as stored, 20 of 27 flipped, 23 with 2x upsampling).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import pandas as pd

from handoverlib.errors import CaptureError
from handoverlib.imageio import decode_image, read_image
from handoverlib.rgbd.capture import RGBDCapture

PREPARED_SIZE = 227                           # AlexNet input side, px
DepthNorm = Literal["max", "table"]
LABEL_COLUMNS = ("image", "object", "object_id", "class")


def normalise_depth(depth: np.ndarray, method: DepthNorm = "max", *, table_mm: float | None = None,
                    near_mm: float = 150.0, far_mm: float = 50.0) -> np.ndarray:
    """Depth (mm) -> ``uint8`` grey, nearer darker; a no-reading pixel (0) is always 0.

    Parameters
    ----------
    depth : ndarray, float
        Depth in mm, 0 = no reading.
    method : {"max", "table"}
        ``"max"``: the thesis code, ``round(255 * depth / depth.max())`` over the array given
        (pass the whole capture to match the thesis; a table ~700 mm away with a far wall at
        ~2400 mm lands near 75, objects only a few grey levels below it).
        ``"table"``: ``[table_mm - near_mm, table_mm + far_mm]`` mapped linearly onto 1..255 and
        clipped, so an object up to ``near_mm`` tall spans most of the range; 0 stays reserved
        for no reading.
    table_mm : float, optional
        Table depth for ``"table"``; default the median of the valid pixels.
    """
    depth = np.asarray(depth, np.float32)
    valid = depth > 0
    if not valid.any():
        return np.zeros(depth.shape, np.uint8)
    if method == "max":
        out = np.rint(255.0 * depth / depth.max())
    elif method == "table":
        table = float(np.median(depth[valid])) if table_mm is None else float(table_mm)
        lo = table - near_mm
        out = np.clip(np.rint(1 + 254 * (depth - lo) / (near_mm + far_mm)), 1, 255)
    else:
        raise ValueError(f"unknown depth normalisation {method!r}: use 'max' or 'table'")
    return np.where(valid, out, 0).astype(np.uint8)


def rgd_full(capture: RGBDCapture, method: DepthNorm = "max", *, centre: Sequence[float] | None = None,
             window: int = PREPARED_SIZE, fill_holes: bool = False, **norm) -> np.ndarray:
    """The whole capture as RG-D: ``uint8`` (rows, cols, 3), channel 0 = normalised depth.

    ``"max"`` normalises over the whole capture (the thesis); ``"table"`` takes the table depth
    as the median over a ``window`` square around ``centre`` (default the image centre).
    ``fill_holes`` inpaints no-reading pixels (Telea, 3 px) instead of leaving them black, which
    the thesis did not do. Extra keywords go to :func:`normalise_depth`.
    """
    depth = capture.depth
    if method == "table" and "table_mm" not in norm:
        rows, cols = depth.shape
        cx, cy = centre if centre is not None else (cols / 2, rows / 2)
        x0, y0 = int(max(cx - window / 2, 0)), int(max(cy - window / 2, 0))
        patch = depth[y0:y0 + window, x0:x0 + window]
        norm["table_mm"] = float(np.median(patch[patch > 0])) if (patch > 0).any() else None
    grey = normalise_depth(depth, method, **norm)
    if fill_holes:
        grey = cv2.inpaint(grey, (depth <= 0).astype(np.uint8), 3, cv2.INPAINT_TELEA)
    out = capture.colour.copy()
    out[..., 0] = grey
    return out


def crop_box(shape: tuple[int, ...], centre: Sequence[float], side: int) -> tuple[int, int]:
    """Top-left ``(x0, y0)`` of a ``side`` square centred on ``centre`` and moved inside the image.

    The window is shifted (not padded) where it would leave the image, so no crop has an empty
    border; the object is then off-centre by the shift.

    Raises
    ------
    CaptureError
        ``side`` is larger than the image.
    """
    rows, cols = shape[:2]
    if side > rows or side > cols:
        raise CaptureError(f"a {side} px crop does not fit a {cols}x{rows} capture")
    x0 = int(np.clip(int(round(centre[0])) - side // 2, 0, cols - side))
    y0 = int(np.clip(int(round(centre[1])) - side // 2, 0, rows - side))
    return x0, y0


def crop_square(image: np.ndarray, centre: Sequence[float], side: int, size: int | None = None) -> np.ndarray:
    """A ``side`` px square around ``centre`` (kept inside the image), resized to ``size`` if given."""
    x0, y0 = crop_box(image.shape, centre, side)
    crop = image[y0:y0 + side, x0:x0 + side]
    if size is not None and size != side:
        crop = cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA if side > size else cv2.INTER_LINEAR)
    return np.ascontiguousarray(crop)


def rgd_image(capture: RGBDCapture, centre: Sequence[float], size: int = PREPARED_SIZE, *,
              crop: int | None = None, method: DepthNorm = "max", fill_holes: bool = False,
              **norm) -> np.ndarray:
    """The prepared network input: an RG-D square around the object, ``uint8`` (size, size, 3).

    Parameters
    ----------
    capture : RGBDCapture
        Unmirrored capture.
    centre : (float, float)
        Object centre, capture px (e.g. :attr:`ObjectLocation.centre`).
    size : int
        Output side, px (227 for AlexNet).
    crop : int, optional
        Side of the square cut from the capture, px; default ``size``: the thesis's native scale
        (0.5 px/mm on the twin, so objects up to ~450 mm long fit). A larger crop is resized.
    method, fill_holes, **norm
        Depth normalisation, see :func:`rgd_full` and :func:`normalise_depth`.
    """
    full = rgd_full(capture, method, centre=centre, window=crop or size, fill_holes=fill_holes, **norm)
    return crop_square(full, centre, crop or size, size)


def rgbd_panels(capture: RGBDCapture, centre: Sequence[float], size: int = PREPARED_SIZE, *,
                crop: int | None = None, method: DepthNorm = "max", **norm
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three panels of Fig 3.9, same crop: colour (BGR), depth (grey ``uint8``), RG-D."""
    rgd = rgd_image(capture, centre, size, crop=crop, method=method, **norm)
    colour = crop_square(capture.colour, centre, crop or size, size)
    return colour, rgd[..., 0].copy(), rgd



def read_prepared(path: str | Path, *, size: int = PREPARED_SIZE, mirrored: bool = True) -> np.ndarray:
    """Read a prepared RG-D image (``uint8`` (size, size, 3), channel 0 = depth, OpenCV order).

    ``mirrored`` (default, as the thesis's prepared images are stored) flips it into the
    unmirrored frame.

    Raises
    ------
    CaptureError
        An image that is not ``size`` x ``size`` with 3 channels.
    """
    image = read_image(path, mirrored=mirrored)
    if image.shape != (size, size, 3):
        raise CaptureError(f"{path}: prepared image of shape {image.shape}, expected ({size}, {size}, 3)")
    return image


def read_prepared_folder(folder: str | Path, *, labels: str = "labels.csv", size: int = PREPARED_SIZE,
                         mirrored: bool = True) -> tuple[pd.DataFrame, np.ndarray]:
    """Read a folder of prepared images and its ``labels.csv`` (image, object, object_id, class).

    Returns the table (file order) and the image stack, ``uint8`` (N, size, size, 3).

    Raises
    ------
    CaptureError
        No labels file, a missing column, or a bad image.
    """
    folder = Path(folder)
    path = folder / labels
    if not path.is_file():
        raise CaptureError(f"{folder}: no {labels}")
    table = pd.read_csv(path)
    missing = [c for c in LABEL_COLUMNS if c not in table.columns]
    if missing:
        raise CaptureError(f"{path}: missing columns {missing}")
    images = np.stack([read_prepared(folder / name, size=size, mirrored=mirrored) for name in table["image"]]) \
        if len(table) else np.zeros((0, size, size, 3), np.uint8)
    return table, images


def jpeg_round_trip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image`` written as a JPEG at ``quality`` (OpenCV, 4:2:0) and read back (the package's
    one JPEG decode, :func:`~handoverlib.imageio.decode_image`)."""
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return decode_image(data.tobytes(), name="JPEG round trip", grayscale=image.ndim == 2 or image.shape[2] == 1)


def capture_input(capture: RGBDCapture, centre, preprocessing: Mapping) -> np.ndarray:
    """A model's input for the object at ``centre`` (unmirrored capture px) of a raw capture,
    made as its training and test images were: the prepared RG-D square (:func:`rgd_image`) and
    a JPEG round trip at the model's ``preprocessing["jpeg_quality"]``, the least lossy quality
    of its training range (the thesis's prepared files are JPEG 95). The round trip matters: it
    sets the noise of the image that the descriptor mask's thresholds scale with, and the
    network never saw an image without it. A model file saved before the key existed gets none."""
    image = rgd_image(capture, centre, int(preprocessing.get("size", PREPARED_SIZE)))
    quality = int(preprocessing.get("jpeg_quality", 0))
    return jpeg_round_trip(image, quality) if quality else image
