"""The study extraction's settings (:func:`~handoverlib.study.extraction.extract_study`'s ``settings``).

One frozen dataclass below the extraction and its cache, so the cache's keys can name the
settings they cover without importing the extraction.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from handoverlib.config import Validated, bounded
from handoverlib.errors import SettingsError
from handoverlib.frames.extract import ExtractionConfig
from handoverlib.frames.tagless import TaglessConfig


@dataclass(frozen=True)
class StudyExtractionConfig(Validated):
    """Settings of :func:`extract_study` (per-frame ones in ``frame``).

    Attributes
    ----------
    frame : ExtractionConfig
        The per-frame settings.
    filter : {"auto", "thesis"}
        The handover-moment filter, or every flagged frame as the thesis kept them.
    calibration : {"per-giver", "fixed"}
        Skin range calibrated per giver, or the thesis's.
    max_still_px : float
        Most a held-still tag moves to its stiller neighbour frame, px.
    two_hands_ratio : float
        Smallest second skin region, as a share of the first, taken as a second hand.
    merged_hands_ratio : float
        ``observation="tagless"``: a grasp region larger than this many times the median of the
        object's in its session is two hands touching (default 1.5; 0: off). With a tag the two
        hands of an exchange are held apart by it and its label; without one they often touch
        and form one skin region, which the second-region cue cannot see (on the default tag-free
        twin the exchanges it let through had a median grasp region of 1.8 times the session's,
        the moments' 90th percentile 1.04).
    mirrored : bool
        The frames are stored mirrored (sessions that do not say).
    chunk_size : int
        Frames of one session per task.
    decode : {"full", "partial"}
        ``"full"`` (default) decodes every frame whole; ``"partial"`` decodes only the rows and
        columns the extraction reads (the ROI, or the tracked window, and the crop around the
        tag), :func:`~handoverlib.imageio.decode_region`: the same pixels, so the same tables.
        JPEG folders only; videos and ROS bags are decoded whole.
    tag_search : {"roi", "tracked", "coarse"}
        ``"roi"`` (default) searches the whole ROI of every frame; ``"tracked"`` first searches a
        window around the tag's corners in the frame before (:mod:`handoverlib.frames.tracking`),
        the whole ROI when that finds nothing, on a chunk's first frame and every
        ``reanchor_every`` frames. It can differ from ``"roi"`` where a second tag enters the
        ROI outside the window (seen at the next whole-ROI search). ``"coarse"`` tracks so and
        searches the whole ROI at half resolution first, at full resolution only around what it
        found (:func:`~handoverlib.frames.tags.detect_coarse_then_fine`); a tag under ~16 px a
        side may be missed.
    track_margin : int
        Px the window reaches beyond the tag's corners of the frame before, each side.
    reanchor_every : int
        Frames between whole-ROI searches while the tag is tracked (1: every frame).

    observation : {"tag", "tagless"}
        How each frame's object is found: by its AprilTag (default, the thesis's way), or without
        a tag, from the reference objects' photographs (:mod:`handoverlib.frames.tagless`; whole
        frames decoded, the pose tracked from frame to frame within a chunk; a frame where no
        known object is found is a ``no-object-found`` or ``ambiguous-pose`` rejection).
    tagless : TaglessConfig
        The tag-free observation's settings (``observation="tagless"``).

    ``decode`` and ``tag_search`` other than the defaults need the ``"corrected"`` convention:
    ``"thesis-code"`` keeps the author's detection exactly. ``observation="tagless"`` needs the
    ``"corrected"`` convention and the defaults of ``decode`` and ``tag_search`` (it reads no tag).
    """

    frame: ExtractionConfig = field(default_factory=ExtractionConfig)
    filter: Literal["auto", "thesis"] = "auto"
    calibration: Literal["per-giver", "fixed"] = "per-giver"
    max_still_px: float = bounded(8.0, min=0, max=1000)
    two_hands_ratio: float = bounded(0.3, min=0, max=1)
    merged_hands_ratio: float = bounded(1.5, min=0, max=100)
    mirrored: bool = True
    chunk_size: int = bounded(48, min=1, max=100_000)
    decode: Literal["full", "partial"] = "full"
    tag_search: Literal["roi", "tracked", "coarse"] = "roi"
    track_margin: int = bounded(48, min=8, max=4096)
    reanchor_every: int = bounded(10, min=1, max=100_000)
    observation: Literal["tag", "tagless"] = "tag"
    tagless: TaglessConfig = field(default_factory=TaglessConfig)

    def check(self):
        if self.frame.convention == "thesis-code" and (self.decode, self.tag_search) != ("full", "roi"):
            raise SettingsError(f"extraction.decode={self.decode!r} / tag_search={self.tag_search!r}: the "
                                "thesis-code convention keeps the author's detection exactly; use decode='full' "
                                "and tag_search='roi' with it, or the corrected convention")
        if self.observation == "tagless" and (self.frame.convention, self.decode, self.tag_search) != (
                "corrected", "full", "roi"):
            raise SettingsError(f"extraction.observation='tagless' finds the object without a tag: it takes the "
                                f"corrected convention, decode='full' and tag_search='roi', not "
                                f"{self.frame.convention!r}, {self.decode!r}, {self.tag_search!r}")
