"""A session's frames in order, decoding only what the extraction reads and searching for the tag
where it was: the study extraction's ``decode="partial"`` and ``tag_search="tracked"``.

The ``corrected`` chain reads two parts of a frame: the ROI (searched for the tag) and the
``crop_size`` square around the tag found there (warped to the reference pose). So a frame's
JPEG is decoded only in the ROI grown by half a crop on each side, every row below included
(:func:`~handoverlib.imageio.decode_region`: the pixels of a full decode), into a frame-sized
buffer kept from frame to frame; every pixel the chain reads lies in that box (checked for the
crop, decoded further where it would not). With a tracked search, a frame after one without a
tag (which seldom shows one) is decoded in its ROI only, down to the ROI's last row, and its crop
(with every row below) only where a tag is found: such a frame damaged below its ROI, showing no
tag there, is a ``no-tag-in-roi`` rejection, not an ``unreadable-image`` one.

With ``tag_search="tracked"``, a frame whose frame before showed one tag is first searched in a
window around that tag's corners (:func:`~handoverlib.frames.tags.search_window`, aligned to the
detector's threshold tiles, so a tag inside it is found with the corners the ROI search finds,
to within 0.1 px on the ci twin);
the whole ROI is searched when the window holds no tag (or one near its edge), on the first
frame, after a frame without exactly one tag, and every ``reanchor_every`` frames, so that a
track cannot outlive a tag that left or a second one that entered the ROI.

``tag_search="coarse"`` tracks as ``"tracked"`` does, and searches the window and the whole ROI
coarse, then fine (:func:`~handoverlib.frames.tags.detect_coarse_then_fine`): at half
resolution, and at full resolution only in a window around what that found.

The ``thesis-code`` convention is refused: it keeps the author's detection (masked full frame).
"""
from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handoverlib.errors import UnreadableImageError
from handoverlib.frames.extract import Detector, ExtractionConfig, FrameAnalysis, analyse_frame
from handoverlib.frames.objects import ObjectLibrary
from handoverlib.frames.tags import (COARSE_DECIMATE, TagDetection, TagDetector, TagTrack, detect_coarse_then_fine,
                                      detect_in_roi, detect_in_window, refine_tags, search_window)
from handoverlib.imageio import decode_image, decode_region, exif_orientation, image_size, read_bounded

log = logging.getLogger(__name__)

Box = tuple[int, int, int, int]


@dataclass(frozen=True)
class FrameOutcome:
    """One frame of :func:`analyse_frame_files`.

    Attributes
    ----------
    name : str
        The frame's file name.
    size : tuple of int or None
        ``(width, height)`` px; None when the file could not be read.
    analysis : FrameAnalysis or None
        The chain's result; None when the frame was not analysed (``error``, or a size other
        than the session's ``frame_size``).
    error : UnreadableImageError or None
        Why the frame could not be read (what :func:`~handoverlib.imageio.read_image` raises).
    search : str
        Where the tag was searched: ``"roi"``, ``"window"``, ``"window+roi"`` (the window found
        none), ``""`` (not analysed).
    """

    name: str
    size: tuple[int, int] | None
    analysis: FrameAnalysis | None = None
    error: UnreadableImageError | None = None
    search: str = ""


class _RegionFrame:
    """One frame's pixels decoded box by box into a frame-sized buffer (kept between frames);
    ``view`` is the frame as the chain sees it (flipped when stored mirrored)."""

    def __init__(self):
        self._buffer: np.ndarray | None = None
        self.data, self.name, self.mirrored, self.decoded, self.view = b"", "", True, None, None

    def start(self, data: bytes, name: str, size: tuple[int, int], mirrored: bool, partial: bool) -> None:
        width, height = size
        if self._buffer is None or self._buffer.shape != (height, width, 3):
            self._buffer = np.zeros((height, width, 3), np.uint8)
        self.data, self.name, self.mirrored, self.decoded = data, name, mirrored, None
        view = self._buffer[:, ::-1] if mirrored else self._buffer[:]
        view.flags.writeable = False
        self.view = view
        if not partial:                          # every pixel, once: decode_image's own pixels
            self._buffer[:] = decode_image(data, name=name)
            self.decoded = (0, 0, width, height)

    def ensure(self, box: Box, to_bottom: bool = True) -> None:
        """Decode ``box`` (px of the flipped frame, clipped to it) unless it already is (and
        every row below it, unless not ``to_bottom``: see :func:`~handoverlib.imageio.decode_region`)."""
        rows, cols = self._buffer.shape[:2]
        x0, y0, x1, y1 = max(box[0], 0), max(box[1], 0), min(box[2], cols), min(box[3], rows)
        if x0 >= x1 or y0 >= y1 or (self.decoded is not None and _inside((x0, y0, x1, y1), self.decoded)):
            return
        if self.decoded is not None:
            d = self.decoded
            x0, y0, x1, y1 = min(x0, d[0]), min(y0, d[1]), max(x1, d[2]), max(y1, d[3])
        stored = (cols - x1, y0, cols - x0, y1) if self.mirrored else (x0, y0, x1, y1)
        decode_region(self.data, stored, name=self.name, out=self._buffer, to_bottom=to_bottom)
        self.decoded = (x0, y0, x1, y1)


def _inside(box: Box, outer: Box) -> bool:
    return outer[0] <= box[0] and outer[1] <= box[1] and box[2] <= outer[2] and box[3] <= outer[3]


def _grown(box: Box, by: int) -> Box:
    return box[0] - by, box[1] - by, box[2] + by, box[3] + by


def crop_box(centre: np.ndarray, size: int) -> Box:
    """The ``size`` square :func:`~handoverlib.frames.geometry.crop_around` takes around ``centre``
    (x, y; px), as ``(x0, y0, x1, y1)`` (it may leave the frame: the crop pads there)."""
    x0, y0 = int(round(centre[0])) - size // 2, int(round(centre[1])) - size // 2
    return x0, y0, x0 + size, y0 + size


def analyse_frame_files(folder: Path, names: Iterable[str], objects: ObjectLibrary, detector: Detector,
                        settings: ExtractionConfig = ExtractionConfig(), *, mirrored: bool = True,
                        decode: str = "partial", tag_search: str = "tracked", track_margin: int = 48,
                        reanchor_every: int = 10, frame_size: tuple[int, int] | None = None,
                        coarse_detector: Detector | None = None) -> Iterator[FrameOutcome]:
    """:func:`~handoverlib.frames.extract.analyse_frame` of each named frame of a JPEG folder, in order.

    Parameters
    ----------
    folder : Path
        The session's image folder.
    names : iterable of str
        Its frames to analyse, in recording order (the track goes from one to the next).
    objects, detector, settings
        As :func:`~handoverlib.frames.extract.analyse_frame`'s; ``settings.convention`` must be
        ``"corrected"``.
    mirrored : bool
        The frames are stored mirrored (the chain sees them flipped).
    decode : {"partial", "full"}
        Decode only the searched box and the crop, or every frame whole.
    tag_search : {"tracked", "coarse", "roi"}
        Search a window around the tag of the frame before first, or always the whole ROI;
        ``"coarse"``: tracked, and the whole ROI searched at half resolution first.
    track_margin : int
        Px the window reaches beyond the tag's last corners.
    reanchor_every : int
        Frames between whole-ROI searches while tracking (1: every frame).
    frame_size : tuple of int, optional
        The session's ``(width, height)``: a frame of another size is not analysed.
    coarse_detector : TagDetector, optional
        The decimated detector of ``tag_search="coarse"`` (``quad_decimate``
        :data:`~handoverlib.frames.tags.COARSE_DECIMATE`); None: one made here for these frames.

    Yields
    ------
    FrameOutcome
        One per name, in order; an unreadable frame is an outcome with its error, never raised.

    Raises
    ------
    ValueError
        The ``thesis-code`` convention, or an unknown ``decode`` or ``tag_search``.
    """
    if settings.convention != "corrected":
        raise ValueError("the thesis-code convention keeps the author's detection: analyse its frames with "
                         "extract_frame, not with a partial decode or a tracked search")
    if decode not in ("partial", "full") or tag_search not in ("tracked", "coarse", "roi"):
        raise ValueError(f"decode is 'partial' or 'full' and tag_search 'tracked', 'coarse' or 'roi', not "
                         f"{decode!r}, {tag_search!r}")
    own = coarse_detector is None and tag_search == "coarse"
    coarse = TagDetector(quad_decimate=COARSE_DECIMATE) if own else coarse_detector
    frame, track = _RegionFrame(), None
    search = _Search(detector, coarse if tag_search == "coarse" else None, tag_search != "roi", track_margin,
                     reanchor_every)
    try:
        for name in names:
            path = Path(folder) / name
            try:
                data = read_bounded(path)
                outcome, track = _analyse_one(data, str(path), name, frame, track, objects, search, settings,
                                              mirrored, decode == "partial", frame_size)
            except UnreadableImageError as exc:
                outcome, track = FrameOutcome(name, None, error=exc), None
            yield outcome
    finally:
        if own:
            coarse.close()


@dataclass(frozen=True)
class _Search:
    """How :func:`analyse_frame_files` searches a frame for its tag."""

    fine: Detector
    coarse: Detector | None          # None: the whole ROI searched at full resolution
    tracked: bool
    margin: int
    reanchor_every: int

    def roi(self, view: np.ndarray, settings: ExtractionConfig, roi_box: Box) -> list[TagDetection]:
        """The tags of the whole ROI."""
        if self.coarse is None:
            return detect_in_roi(self.fine, view, settings.roi)
        return detect_coarse_then_fine(self.coarse, self.fine, view, roi_box)

    def window(self, view: np.ndarray, window: Box, roi_box: Box) -> list[TagDetection] | None:
        """The tags of a window of the ROI; None: search the ROI."""
        if self.coarse is None:
            return detect_in_window(self.fine, view, window, roi_box)
        x0, y0, x1, y1 = window
        found = [d.shifted(x0, y0) for d in self.coarse.detect(view[y0:y1, x0:x1])]
        return refine_tags(self.fine, view, found, roi_box) if found else None


def _analyse_one(data: bytes, label: str, name: str, frame: _RegionFrame, track: TagTrack | None,
                 objects: ObjectLibrary, search: _Search, settings: ExtractionConfig, mirrored: bool,
                 partial: bool, frame_size: tuple[int, int] | None) -> tuple[FrameOutcome, TagTrack | None]:
    size = image_size(data)
    roi_box = None
    if size is not None and size[0] > 0 and size[1] > 0 and exif_orientation(data) in (None, 1):
        try:
            roi_box = settings.roi.bounds((size[1], size[0]))
        except ValueError:
            roi_box = None
    if roi_box is None or (frame_size is not None and size != frame_size):
        # what the fast path does not take (another format's header, an EXIF turn, a frame the
        # ROI does not fit, another size than the session's): the whole frame, as read_image reads it
        image = decode_image(data, name=label)
        view = image[:, ::-1] if mirrored else image
        shape = (view.shape[1], view.shape[0])
        if frame_size is not None and shape != frame_size:
            return FrameOutcome(name, shape), None
        return FrameOutcome(name, shape, analyse_frame(view, objects, search.fine, settings), search="roi"), None
    frame.start(data, label, size, mirrored, partial)
    half = settings.crop_size // 2 + 2               # a crop around any centre in the box (rounding included)
    window = search_window(track.corners, roi_box, search.margin) if search.tracked and track is not None \
        and track.age + 1 < search.reanchor_every else None
    if window is not None and (window[0] >= window[2] or window[1] >= window[3]):
        window = None
    if window is None and search.tracked:
        # a frame after one without a tag seldom shows one (16% on the default twin): its ROI
        # alone, and the crop and every row below only where a tag is found
        frame.ensure(roi_box, to_bottom=False)
    else:
        # the ROI and a crop around any tag in it, in one decode: a window grown by half a crop
        # is nearly as tall (every row below is decoded anyway), and a window that finds nothing
        # would have the ROI decoded again (15% of the default twin's frames)
        frame.ensure(_grown(roi_box, half))
    tags: list[TagDetection] | None = None
    where = "roi"
    if window is not None:
        tags = search.window(frame.view, window, roi_box)
        where = "window" if tags is not None else "window+roi"
    age = track.age + 1 if tags is not None else 0
    if tags is None:
        tags = search.roi(frame.view, settings, roi_box)
    if len(tags) == 1:                               # the crop the chain takes, and every row below
        frame.ensure(crop_box(tags[0].centre, settings.crop_size))
    analysis = analyse_frame(frame.view, objects, search.fine, settings, tags=tags)
    new_track = TagTrack(tags[0].corners, age) if search.tracked and len(tags) == 1 else None
    return FrameOutcome(name, size, analysis, search=where), new_track
