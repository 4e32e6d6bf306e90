"""RGB-D captures read from disk: a Kinect v2 shot's registered colour and raw depth, unmirrored.

Conventions
-----------
* A capture is a Kinect v2 shot: registered colour ``<k>.jpg`` (512x424, BGR) and raw depth
  ``depth/<k>`` (little-endian float32, 512x424, millimetres, 0 = no reading). Both are stored
  **mirrored**; the readers here flip them, so every array and coordinate in this module is in the
  unmirrored frame, px, x to the right, y down (the frame of :mod:`handoverlib.frames.tags` and
  ``objects.db``).
* Prepared images (the network's RG-D input) have conventions of their own: see
  :mod:`handoverlib.rgbd.prepare`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from handoverlib.errors import CaptureError
from handoverlib.imageio import colour_channels, decode_image, exif_orientation, read_bounded

#: What each EXIF orientation does to the picture when it is read.
_ORIENTATIONS = {2: "mirrored", 3: "turned half a turn", 4: "flipped upside down", 5: "mirrored and turned a quarter",
                 6: "turned a quarter clockwise", 7: "mirrored and turned a quarter", 8: "turned a quarter anticlockwise"}

DEPTH_SHAPE: tuple[int, int] = (424, 512)     # rows, cols of a Kinect v2 depth frame


@dataclass(frozen=True)
class RGBDCapture:
    """One RGB-D photograph, as read from disk (:func:`read_capture`), in the unmirrored frame.

    Attributes
    ----------
    colour : ndarray, shape (424, 512, 3), uint8
        Registered colour, BGR.
    depth : ndarray, shape (424, 512), float32
        Depth in mm, 0 where the sensor had no reading.
    name : str
        Identifier, e.g. ``"hammer/3"``.
    """

    colour: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    name: str = ""


def read_depth(path: str | Path, shape: tuple[int, int] = DEPTH_SHAPE, *,
               mirrored: bool = True) -> np.ndarray:
    """Read a raw Kinect depth file: little-endian float32, ``shape`` (rows, cols), mm.

    Parameters
    ----------
    path : path-like
        The raw file (no header).
    shape : (int, int)
        Rows and columns; the file must hold exactly ``rows * cols * 4`` bytes.
    mirrored : bool
        The file is mirrored (every Kinect depth file is): return it flipped horizontally.

    Raises
    ------
    CaptureError
        Missing file, or a byte size other than the expected one (both sizes are named).
    """
    path = Path(path)
    expected = int(np.prod(shape)) * 4
    data = read_bounded(path, expected, error=CaptureError)      # a regular file, never more than one depth frame
    if len(data) != expected:
        raise CaptureError(f"{path}: depth file of {len(data)} bytes, expected {expected} "
                           f"({shape[1]}x{shape[0]} float32)")
    depth = np.frombuffer(data, "<f4").reshape(shape).astype(np.float32)
    depth = np.where(np.isfinite(depth), depth, 0).astype(np.float32)
    return np.ascontiguousarray(depth[:, ::-1]) if mirrored else depth


#: Largest difference (grey levels) between the channels of a colour image taken as grey (a grey
#: picture saved as colour JPEG differs by rounding).
GREY_TOLERANCE = 2


def read_capture(colour_path: str | Path, depth_path: str | Path, *, name: str | None = None,
                 mirrored: bool = True) -> RGBDCapture:
    """Read a registered colour image and its depth file into a :class:`RGBDCapture` (unmirrored).

    Raises
    ------
    CaptureError
        A greyscale colour image (one channel, or three equal ones), one with an EXIF orientation that turns it, one whose size is not
        the depth's, or a bad depth file.
    UnreadableImageError
        A missing or undecodable colour image.
    """
    data = read_bounded(colour_path)
    if colour_channels(data) == 1:
        raise CaptureError(f"{colour_path}: a greyscale image; the object is told from the table and its grasp "
                           "measured by colour, so a capture without colour would measure another thing: give the "
                           "registered colour image")
    turned = exif_orientation(data)
    if turned not in (None, 1):                 # OpenCV would turn it: its pixels would no longer meet the depth's
        raise CaptureError(f"{colour_path}: its EXIF orientation ({turned}: {_ORIENTATIONS.get(turned, 'turned')}) "
                           "turns the picture when it is read, and a registered capture must be used as the camera "
                           "wrote it, pixel for pixel with its depth: save it without the orientation tag")
    colour = decode_image(data, name=str(colour_path))
    colour = cv2.flip(colour, 1) if mirrored else colour
    depth = read_depth(depth_path, mirrored=mirrored)
    if colour.shape[:2] != depth.shape:
        raise CaptureError(f"{colour_path}: colour of {colour.shape[1]}x{colour.shape[0]} px, "
                           f"expected {depth.shape[1]}x{depth.shape[0]} (the depth frame)")
    if int(np.abs(np.diff(colour.astype(np.int16), axis=2)).max(initial=0)) <= GREY_TOLERANCE:
        raise CaptureError(f"{colour_path}: a greyscale image (its three channels are equal); the object is told from "
                           "the table and its grasp measured by colour, so a capture without colour would measure "
                           "another thing: give the registered colour image")
    if name is None:
        name = f"{Path(colour_path).parent.parent.name}/{Path(colour_path).stem}"
    return RGBDCapture(colour, depth, name)

