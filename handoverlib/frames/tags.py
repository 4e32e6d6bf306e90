"""AprilTag detection (pupil-apriltags, tag36h11) inside the handover region of interest.

Coordinates are pixels of the flipped (unmirrored) frame, x to the right, y down. Corners come in
the AprilTag library's order, the same order ``objects.db`` stores.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pupil_apriltags

from handoverlib import thesis
from handoverlib.imageio import contiguous


@dataclass(frozen=True)
class TagDetection:
    """One detected tag: its id, 4 corners (shape (4, 2), px) and centre (shape (2,), px)."""

    tag_id: int
    corners: np.ndarray
    centre: np.ndarray
    decision_margin: float = 0.0
    hamming: int = 0

    def shifted(self, dx: float, dy: float) -> "TagDetection":
        """The same detection with its coordinates moved by (dx, dy)."""
        offset = np.array([dx, dy], dtype=np.float64)
        return TagDetection(self.tag_id, self.corners + offset, self.centre + offset,
                            self.decision_margin, self.hamming)

    def to_dict(self) -> dict:
        return {"tag_id": self.tag_id, "corners": self.corners.round(3).tolist(),
                "centre": self.centre.round(3).tolist(),
                "decision_margin": round(float(self.decision_margin), 3), "hamming": self.hamming}


@dataclass(frozen=True)
class Roi:
    """The handover region of interest, placed relative to the frame centre (thesis code).

    The top-left corner is at ``(width_of_frame // 2 + x_offset, height_of_frame // 2 + y_offset)``.
    """

    width: int = 350
    height: int = 400
    x_offset: int = -175
    y_offset: int = -100

    def bounds(self, frame_shape: tuple[int, ...]) -> tuple[int, int, int, int]:
        """``(x0, y0, x1, y1)`` of the ROI in a frame of ``frame_shape`` (rows, cols, ...).

        Raises
        ------
        ValueError
            The ROI does not lie inside the frame.
        """
        rows, cols = frame_shape[:2]
        x0, y0 = cols // 2 + self.x_offset, rows // 2 + self.y_offset
        x1, y1 = x0 + self.width, y0 + self.height
        if x0 < 0 or y0 < 0 or x1 > cols or y1 > rows:
            raise ValueError(f"ROI {self} does not fit a {cols}x{rows} frame")
        return x0, y0, x1, y1


def _to_gray(image: np.ndarray) -> np.ndarray:
    gray = cv2.cvtColor(contiguous(image), cv2.COLOR_BGR2GRAY) if image.ndim == 3 else contiguous(image)
    return np.ascontiguousarray(gray, dtype=np.uint8)


class TagDetector:
    """A tag36h11 detector; one per process (it holds C state and is not picklable).

    Parameters mirror pupil-apriltags; the defaults are the thesis code's (``quad_decimate=1``,
    no blur, edge refinement). Use it as a context manager or call :meth:`close`.
    """

    def __init__(self, family: str = thesis.TAG_FAMILY, *, quad_decimate: float = 1.0,
                 quad_sigma: float = 0.0, refine_edges: bool = True,
                 decode_sharpening: float = 0.25, nthreads: int = 1):
        self.family = family
        self._detector = pupil_apriltags.Detector(
            families=family, nthreads=nthreads, quad_decimate=quad_decimate,
            quad_sigma=quad_sigma, refine_edges=int(refine_edges),
            decode_sharpening=decode_sharpening)

    def detect(self, image: np.ndarray) -> list[TagDetection]:
        """Every tag in a BGR or grey image, in image coordinates."""
        if self._detector is None:
            raise RuntimeError("TagDetector is closed")
        return [TagDetection(int(d.tag_id), np.asarray(d.corners, np.float64),
                             np.asarray(d.center, np.float64), float(d.decision_margin),
                             int(d.hamming))
                for d in self._detector.detect(_to_gray(image))]

    def close(self) -> None:
        """Free the C detector.

        pupil-apriltags 1.0.4 frees the tag family before the detector that still points at it
        and segfaults at exit after many detections; clearing the families first avoids that.
        """
        detector, self._detector = getattr(self, "_detector", None), None
        if detector is not None and detector.tag_detector_ptr is not None:
            detector.libc.apriltag_detector_clear_families(detector.tag_detector_ptr)

    def __enter__(self) -> "TagDetector":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


def detect_in_roi(detector: TagDetector, frame: np.ndarray, roi: Roi = Roi()) -> list[TagDetection]:
    """Tags inside the ROI: crop the ROI, detect there, shift the coordinates back to the frame."""
    x0, y0, x1, y1 = roi.bounds(frame.shape)
    return [d.shifted(x0, y0) for d in detector.detect(frame[y0:y1, x0:x1])]


def detect_masked_full_frame(detector: TagDetector, frame: np.ndarray,
                             roi: Roi = Roi()) -> list[TagDetection]:
    """The thesis code's way: black out everything outside the ROI, then scan the whole frame.

    What the ``thesis-code`` convention uses, and the baseline of the frame benchmark. It finds
    the same tags as :func:`detect_in_roi` on nearly every frame, not all: the detector sees the
    blacked-out border as an edge and quantises the image differently, so a tag near the ROI's
    edge can be found by one and not the other (6 of 360 frames of a twin with the real objects).
    """
    x0, y0, x1, y1 = roi.bounds(frame.shape)
    gray = _to_gray(frame)
    masked = np.zeros_like(gray)
    masked[y0:y1, x0:x1] = gray[y0:y1, x0:x1]
    return detector.detect(masked)
