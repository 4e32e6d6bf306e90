"""The study extraction's cache: each session's cached tables and the first pass's object images.

A session's cache is data, never code: under ``<out>/cache/``, a parquet table of its frames and an
.npz of its occluder pixels (no pickles; written atomically), named ``<session>.<key>.parquet`` by a
key over the settings and the content of every frame and reference file (:func:`file_digest`), so
an interrupted run continues where it stopped, a changed setting or file recomputes what it
affects, and a damaged cache is recomputed. Beside a first-pass session's cache,
``<session>.<key>.objects-<chunk>.npz`` keeps every located object of a chunk of its frames as
seen in reference pose (:func:`kept_object`, :func:`restore_object`; written by the worker that
located them, so the images never travel through the engine) for the calibrated pass; the
extraction removes them when the run ends.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import stat
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from handoverlib.frames.extract import FrameAnalysis
from handoverlib.frames.grasp import SkinRange
from handoverlib.frames.objects import ObjectLibrary, ReferenceObject
from handoverlib.frames.tags import TagDetection
from handoverlib.files import atomic_write
from handoverlib.imageio import MAX_FILE_BYTES
from handoverlib.study.layout import Session, Study
from handoverlib.study.rosbag import is_bag
from handoverlib.study.settings import StudyExtractionConfig
from handoverlib.study.sources import VIDEO_SUFFIXES

log = logging.getLogger(__name__)

CACHE_VERSION = 4


# ----------------------------------------------------------------------------- caching
# A session's cache is data, never code: a parquet table and an .npz of pixels (no pickles), named
# by a key over the settings and the *content* of every frame and reference file, so a frame
# replaced by another of the same size, or an edited mask, recomputes. A cache that cannot be read
# is recomputed (with a log line), never trusted or executed.
def _digest(*parts) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def file_digest(path: Path) -> str:
    """A content hash of a regular file (BLAKE2b, 128 bits); a short reason for anything else
    (a FIFO or device is not read, nor a file above the image size limit: the frame is rejected
    later, by name)."""
    try:
        info = os.stat(path)
    except OSError as exc:
        return f"unreadable:{exc.errno}"
    if not stat.S_ISREG(info.st_mode):
        return "not-a-regular-file"
    if info.st_size > MAX_FILE_BYTES and path.suffix.lower() not in VIDEO_SUFFIXES:
        return f"too-large:{info.st_size}:{info.st_mtime_ns}"
    digest = hashlib.blake2b(digest_size=16)
    try:
        with open(path, "rb") as f:
            while chunk := f.read(1 << 20):
                digest.update(chunk)
    except OSError as exc:
        return f"unreadable:{exc.errno}"
    return digest.hexdigest()


def _source_listing(source: Path) -> list:
    """Every file of a session's source with its content hash (a folder's frames, the video, or
    the bag with its session.yaml, which names the colour topic)."""
    if is_bag(source):
        files = sorted(source.iterdir()) if source.is_dir() else [source]
        meta = source.parent / "session.yaml"
        return [(p.name, file_digest(p)) for p in files + ([meta] if meta.is_file() else [])]
    if source.is_dir():
        return [(p.name, file_digest(p)) for p in sorted(source.iterdir())]
    return [source.name, file_digest(source)] if source.exists() else []


def _session_key(session: Session, listing: list, skin: SkinRange, settings: StudyExtractionConfig,
                 objects_key: str, mirrored: bool) -> str:
    frame = asdict(replace(settings.frame, skin=skin))
    return _digest(CACHE_VERSION, session.name, listing, frame, mirrored, objects_key)


def _objects_key(study: Study) -> str:
    """Content of every file of the objects folder (the db, each reference image and mask) and
    the object names of ``study.yaml`` (the rows carry them)."""
    folder = study.root / "objects"
    files = sorted(p for p in folder.iterdir()) if folder.is_dir() else []
    return _digest([(p.name, file_digest(p)) for p in files], study.object_names)


def _write_atomically(path: Path, frame: pd.DataFrame, pixels: np.ndarray) -> None:
    with atomic_write(path.with_suffix(".npz")) as f:
        np.savez(f, pixels=pixels)
    with atomic_write(path) as f:          # the table last: its presence means the pair is complete
        frame.to_parquet(f, index=False)


def _read_cache(path: Path) -> tuple[pd.DataFrame, np.ndarray] | None:
    """A session's cached table and pixels, or None (absent, or unreadable: then recomputed)."""
    pixels_path = path.with_suffix(".npz")
    if not path.is_file() or not pixels_path.is_file():
        return None
    try:
        table = pd.read_parquet(path)
        with np.load(pixels_path, allow_pickle=False) as archive:
            pixels = archive["pixels"]
        if pixels.dtype != np.uint8 or pixels.ndim != 2 or pixels.shape[1] != 3 or not {"frame", "status"} <= set(table):
            raise ValueError("unexpected contents")
    except Exception as exc:           # any damage: recompute the session, never trust the file
        log.warning("cache %s is unreadable (%s: %s); recomputing its session", path.name, type(exc).__name__, exc)
        return None
    return table, pixels


# ----------------------------------------------------------------------------- the first pass's object images
# The second pass (calibrated skin) needs of a located frame only its pose and the object seen in
# reference pose: the first pass keeps those, so no frame is decoded or searched for its tag twice.
# Kept as the non-black bounding box of the object image with a pose vector, one pair of arrays per
# frame in one .npz per session (read lazily, a chunk's frames at a time).
_POSE_FIELDS = 14          # rotation (rad), box x0, y0, tag centre x, y, 4 corners x, y, tag id


def kept_object(analysis: FrameAnalysis) -> tuple[np.ndarray, np.ndarray]:
    """``(pose vector, box of the object image)`` of a located frame, for :func:`restore_object`."""
    image, tag = analysis.object_image, analysis.pose.tag
    rows, cols = image.shape[:2]
    # the box of the non-zero bytes with the 3 channels side by side, then in whole pixels
    x3, y, w3, h = cv2.boundingRect(image.reshape(rows, cols * 3))
    x, w = x3 // 3, (-(-(x3 + w3) // 3) - x3 // 3) if w3 else 0
    vector = np.array([analysis.pose.rotation, x, y, *tag.centre, *tag.corners.ravel(), tag.tag_id], np.float64)
    return vector, np.ascontiguousarray(image[y:y + h, x:x + w])


def restore_object(vector: np.ndarray, box: np.ndarray, objects: ObjectLibrary
                   ) -> tuple[TagDetection, ReferenceObject, float, np.ndarray]:
    """The tag, reference object, rotation and full object image that :func:`kept_object` kept.

    Raises
    ------
    ValueError
        The arrays are not what :func:`kept_object` writes (damaged file).
    """
    if vector.shape != (_POSE_FIELDS,) or not np.isfinite(vector).all() or box.dtype != np.uint8 or box.ndim != 3:
        raise ValueError("not a kept object")
    tag_id, (x, y) = int(vector[13]), vector[1:3].astype(int)
    if tag_id not in objects:
        raise ValueError(f"tag {tag_id} is not in the objects db")
    obj = objects[tag_id]
    image = np.zeros(obj.mask.shape[:2] + (3,), np.uint8)
    if x < 0 or y < 0 or image[y:y + box.shape[0], x:x + box.shape[1]].shape != box.shape:
        raise ValueError("the kept box does not fit the reference image")
    image[y:y + box.shape[0], x:x + box.shape[1]] = box
    tag = TagDetection(tag_id, vector[5:13].reshape(4, 2).copy(), vector[3:5].copy())
    return tag, obj, float(vector[0]), image


def _write_kept_objects(path: Path, kept: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    arrays = {}
    for name, (vector, box) in kept.items():
        arrays[f"pose:{name}"], arrays[f"box:{name}"] = vector, box
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        np.savez(f, **arrays)


def _read_kept_objects(paths: tuple[str, ...], names: tuple[str, ...], objects: ObjectLibrary) -> dict:
    """The kept objects of ``names`` found in the files (restored); a file that cannot be read
    gives none (its frames are decoded again)."""
    restored, wanted = {}, set(names)
    for path in paths:
        try:
            with np.load(path, allow_pickle=False) as archive:
                present = set(archive.files)
                restored.update({name: restore_object(archive[f"pose:{name}"], archive[f"box:{name}"], objects)
                                 for name in wanted if f"pose:{name}" in present and f"box:{name}" in present})
        except Exception as exc:      # absent here (another machine's disk) or damaged: decode the frames again
            log.warning("kept objects %s unusable (%s: %s); decoding those frames again", path, type(exc).__name__, exc)
    return restored


def _kept_path(cache: Path, chunk: int) -> Path:
    """The located objects of the chunk of frames from ``chunk`` a first-pass session cache keeps
    for the second pass."""
    return cache.with_suffix(f".objects-{chunk}.npz")


def _kept_paths(cache: Path) -> list[Path]:
    """Every chunk's kept objects of a first-pass session cache found on disk."""
    return sorted(cache.parent.glob(cache.with_suffix("").name + ".objects-*.npz"))
