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


# ----------------------------------------------------------------------------- tracked search
#: Side of the square tiles the AprilTag detector thresholds by, px of the image it is given
#: (apriltag's ``threshold()``: each 4x4 tile's extrema, then those of the 3x3 tiles around it).
THRESHOLD_TILE = 4


@dataclass(frozen=True)
class TagTrack:
    """Where a session's one tag was seen in the frame before, for a windowed search of the next.

    Attributes
    ----------
    corners : ndarray, shape (4, 2)
        The tag's corners in that frame, px of the flipped frame.
    age : int
        Frames since the tag was last found by a search of the whole ROI (0: that frame's was).
    """

    corners: np.ndarray
    age: int = 0


def search_window(corners: np.ndarray, roi_box: tuple[int, int, int, int], margin: int) -> tuple[int, int, int, int]:
    """The box to search for a tag last seen at ``corners``: their bounding box grown by
    ``margin`` px a side, each edge moved outwards onto the tile grid of a whole-ROI search
    (:data:`THRESHOLD_TILE` px from the ROI's top-left corner) and clipped to the ROI.

    On that grid every tile inside the window is thresholded as in the ROI search, so a tag well
    inside the window is found with the ROI search's corners: to 1e-5 px (the detector's float32
    arithmetic, relative to its image's corner) on most frames of the ci twin, within 0.1 px on
    all (off the grid, 2 px off, they moved 0.03 px on a frame where on it they did not).

    Returns
    -------
    tuple of int
        ``(x0, y0, x1, y1)``, px of the frame; empty (``x0 >= x1``) when the corners and the
        margin miss the ROI.
    """
    rx0, ry0, rx1, ry1 = roi_box
    lo = np.floor(np.asarray(corners, np.float64).min(axis=0)) - margin
    hi = np.ceil(np.asarray(corners, np.float64).max(axis=0)) + margin
    t = THRESHOLD_TILE
    x0 = rx0 + max(0, int(lo[0] - rx0) // t * t)
    y0 = ry0 + max(0, int(lo[1] - ry0) // t * t)
    x1 = min(rx1, rx0 + -(-int(hi[0] - rx0 + 1) // t) * t)
    y1 = min(ry1, ry0 + -(-int(hi[1] - ry0 + 1) // t) * t)
    return x0, y0, x1, y1


def detect_in_window(detector: TagDetector, frame: np.ndarray, window: tuple[int, int, int, int],
                     roi_box: tuple[int, int, int, int], guard: int = 2 * THRESHOLD_TILE) -> list[TagDetection] | None:
    """Tags in ``window`` (a box of the ROI, :func:`search_window`), in frame coordinates; None
    when it holds none, or when a tag comes within ``guard`` px of a window edge that is not an
    edge of the ROI (the window may cut it or the tiles it is thresholded by): then search the ROI.
    """
    x0, y0, x1, y1 = window
    if x1 - x0 < 2 * guard or y1 - y0 < 2 * guard:
        return None
    tags = [d.shifted(x0, y0) for d in detector.detect(frame[y0:y1, x0:x1])]
    if not tags:
        return None
    lo = np.array([x0 + guard if x0 > roi_box[0] else -np.inf, y0 + guard if y0 > roi_box[1] else -np.inf])
    hi = np.array([x1 - guard if x1 < roi_box[2] else np.inf, y1 - guard if y1 < roi_box[3] else np.inf])
    if any((t.corners < lo).any() or (t.corners > hi).any() for t in tags):
        return None
    return tags


# ----------------------------------------------------------------------------- coarse, then fine
#: ``quad_decimate`` of the coarse search: the detector finds quads in an image of half the
#: side (a quarter of the pixels), then refines their edges in the full-resolution image.
COARSE_DECIMATE = 2.0


def detect_coarse_then_fine(coarse: TagDetector, fine: TagDetector, frame: np.ndarray,
                            roi_box: tuple[int, int, int, int], margin: int = 16) -> list[TagDetection]:
    """Tags in the ROI found by a decimated search and measured by a full-resolution one.

    ``coarse`` (a detector with ``quad_decimate`` :data:`COARSE_DECIMATE`) searches the whole
    ROI; where it finds none, the ROI holds none. Where it finds some, ``fine`` (the thesis's
    full-resolution detector) measures them (:func:`refine_tags`); a tag the fine search cannot
    confirm has the ROI searched at full resolution.

    The decimated search is 3.3x faster than the full one on the twin's ROI (1.72 against 5.66
    ms) and found every tag the full search found on 1,155 frames of the default twin, and 8
    more (which the fine search then refuses; decimating by 3 missed 7). Quads smaller than about
    2x the decimation may be missed by it: a tag under ~16 px a side.

    Returns
    -------
    list of TagDetection
        Frame coordinates, as :func:`detect_in_roi` returns them.
    """
    x0, y0, x1, y1 = roi_box
    found = [d.shifted(x0, y0) for d in coarse.detect(frame[y0:y1, x0:x1])]
    if not found:
        return []
    tags = refine_tags(fine, frame, found, roi_box, margin)
    if tags is not None:
        return tags
    return [d.shifted(x0, y0) for d in fine.detect(frame[y0:y1, x0:x1])]


def refine_tags(fine: TagDetector, frame: np.ndarray, found: list[TagDetection],
                roi_box: tuple[int, int, int, int], margin: int = 16) -> list[TagDetection] | None:
    """The tags a coarse search ``found`` (frame coordinates), found again by the full-resolution
    ``fine`` detector in the window around all their corners (:func:`search_window`,
    :func:`detect_in_window`): the corners of a full-resolution search of the ROI, to within 0.15
    px on the default twin. None where that window holds no tag well inside it."""
    corners = np.concatenate([d.corners for d in found])
    return detect_in_window(fine, frame, search_window(corners, roi_box, margin), roi_box)
