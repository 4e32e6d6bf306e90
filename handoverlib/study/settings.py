"""The study extraction's settings (:func:`~handoverlib.study.extraction.extract_study`'s ``settings``).

One frozen dataclass below the extraction and its cache, so the cache's keys can name the
settings they cover without importing the extraction.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from handoverlib.config import Validated, bounded
from handoverlib.frames.extract import ExtractionConfig


@dataclass(frozen=True)
class StudyExtractionConfig(Validated):
    """Settings of :func:`extract_study` (per-frame ones in ``frame``)."""

    frame: ExtractionConfig = field(default_factory=ExtractionConfig)
    filter: Literal["auto", "thesis"] = "auto"
    calibration: Literal["per-giver", "fixed"] = "per-giver"
    max_still_px: float = bounded(8.0, min=0, max=1000)
    two_hands_ratio: float = bounded(0.3, min=0, max=1)
    mirrored: bool = True
    chunk_size: int = bounded(48, min=1, max=100_000)
