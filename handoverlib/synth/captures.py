"""RGB-D captures: an object lying on the table, photographed top-down by a Kinect v2.

Registered colour 512x424 (BGR) and raw float32 depth 512x424 in millimetres (0 = no reading),
with the Kinect's artefacts: noise growing with distance, no reading at object edges (flying
pixels removed), glass that returns almost nothing, the colour camera's blind band at the bottom.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from handoverlib.synth.drawing import RenderedObject

WIDTH, HEIGHT = 512, 424
CAPTURE_PX_PER_MM = 0.5          # the real captures: a 250 mm knife spans ~120 px at ~670 mm


@dataclass(frozen=True)
class RenderedCapture:
    """The twin's record of one rendered RGB-D capture: the images and where the object truly is.

    The study writes the images to disk (mirrored, like the Kinect), where the classification
    stage reads them back as :class:`handoverlib.classification.rgbd.RGBDCapture`.

    Attributes
    ----------
    colour : ndarray, shape (424, 512, 3), uint8
        Registered colour, BGR, unmirrored.
    depth : ndarray, shape (424, 512), float32
        Depth in mm, 0 where there is no reading, unmirrored.
    centre : (float, float)
        The object's reference centre in capture px (x, y).
    rotation : float
        In-plane rotation of the object, degrees.
    homography : ndarray, shape (3, 3)
        Reference-image px -> capture px.
    """

    colour: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    centre: tuple[float, float]
    rotation: float
    homography: np.ndarray = field(repr=False)


def _room(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int, int]]:
    """Floor, table and a cutting mat, colour and depth (mm), and the mat's box."""
    colour = np.empty((HEIGHT, WIDTH, 3), np.float32)
    colour[:] = (70, 120, 170)                                     # wooden floor
    colour += (np.sin(np.arange(WIDTH, dtype=np.float32) / 9.0) * 12)[None, :, None]
    depth = np.full((HEIGHT, WIDTH), 1500.0, np.float32)
    tx0, ty0 = int(rng.integers(110, 150)), 15
    cv2.rectangle(colour, (tx0, ty0), (WIDTH - 1, 330), (60, 40, 160), cv2.FILLED)  # red table
    yy = np.arange(HEIGHT, dtype=np.float32)[:, None]
    table_depth = 640 + 0.12 * (yy - 200) + 0.03 * (np.arange(WIDTH)[None, :] - 256)
    depth[ty0:331, tx0:] = table_depth[ty0:331, tx0:]
    mat = (tx0 + 45, 60, WIDTH - 15, 300)
    cv2.rectangle(colour, mat[:2], mat[2:], (35, 38, 30), cv2.FILLED)
    cv2.rectangle(colour, (mat[0] + 45, mat[1] + 20), (mat[2] - 10, mat[3] - 15), (75, 60, 45), cv2.FILLED)
    depth[mat[1]:mat[3], mat[0]:mat[2]] -= 3
    return colour, depth, mat


def render_capture(obj: RenderedObject, rng: np.random.Generator) -> RenderedCapture:
    """One capture of ``obj`` at a random place and rotation on the mat."""
    colour, depth, (mx0, my0, mx1, my1) = _room(rng)
    rotation = float(rng.uniform(-180, 180))
    centre = (float(rng.uniform(mx0 + 90, mx1 - 90)), float(rng.uniform(my0 + 80, my1 - 80)))
    scale = CAPTURE_PX_PER_MM / obj.px_per_mm
    ref_centre = np.array(obj.mask.shape[::-1], np.float64) / 2
    c, s = np.cos(np.radians(rotation)), np.sin(np.radians(rotation))
    H = np.array([[scale * c, -scale * s, 0], [scale * s, scale * c, 0], [0, 0, 1.0]])
    H[:2, 2] = np.array(centre) - H[:2, :2] @ ref_centre
    size = (WIDTH, HEIGHT)
    warped = cv2.warpPerspective(obj.image, H, size, flags=cv2.INTER_AREA).astype(np.float32)
    alpha = cv2.warpPerspective(obj.alpha, H, size, flags=cv2.INTER_LINEAR).astype(np.float32)[..., None] / 255
    mask = cv2.warpPerspective(obj.mask, H, size, flags=cv2.INTER_LINEAR) > 127
    # glass: the part of the object with alpha well below 1
    glass = mask & (alpha[..., 0] < 0.8)
    colour = colour * (1 - alpha) + warped * alpha
    # a soft shadow and the light from the window
    colour *= np.linspace(1.08, 0.9, WIDTH, dtype=np.float32)[None, :, None]
    colour += rng.normal(0, 3, colour.shape).astype(np.float32)
    colour = np.clip(colour, 0, 255).astype(np.uint8)
    colour[380:] = 0                                               # the colour camera's blind band
    colour[:14, :100] = 0

    height = obj.spec.thickness_mm
    profile = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    depth = depth - height * profile * mask
    depth += rng.normal(0, 1.0, depth.shape).astype(np.float32) * (depth / 700.0) ** 2 * 2.0
    edge = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    depth[edge & (rng.random(depth.shape) < 0.6)] = 0
    depth[glass & (rng.random(depth.shape) < 0.85)] = 0
    depth[glass & (depth > 0)] += height * 0.9                     # light passes: the table behind
    depth[rng.random(depth.shape) < 0.004] = 0
    depth[:, :6] = 0
    return RenderedCapture(colour, depth.astype(np.float32), centre, rotation, H)
