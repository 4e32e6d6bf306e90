"""Extraction at study scale: every frame of every session -> a samples table and a rejections table.

The thesis flagged every frame with a tag in the ROI and then removed the wrong ones by hand.
Here that is automatic and measurable:

* **Skin calibration per giver** (``calibration="per-giver"``, default): a first pass collects the
  colours that cover each object (see :mod:`handoverlib.study.skin`), each giver gets their own YCrCb
  range, and a second pass measures the grasps with it. ``"fixed"`` keeps the thesis's range.
* **Handover-moment filter** (``filter="auto"``, default): a flagged frame is a handover moment
  when the object is held still (its tag moved at most ``max_still_px`` to its stiller
  neighbour frame), one hand is on it (no second skin region of at least ``two_hands_ratio`` of
  the first), and the object has not yet changed hands (no two-hands frame earlier in the run
  of frames showing that tag: later ones show the receiver's grasp, Fig 3.7). ``"thesis"``
  keeps every flagged frame, like the thesis before its manual pass.

Each frame is decoded, and searched for its tag, once: the first pass keeps every located object
as seen in reference pose (its non-black box and its pose, ``<session>.<key>.objects.npz`` beside
the session's cache, removed when the run ends), and the calibrated pass measures the grasps on
those. A worker that cannot read that file (another machine's disk, a damaged file) decodes the
frames again, with a log line; the tables are the same either way.

Work runs on an :class:`~handoverlib.engine.Engine` (one for both passes) over chunks of frames
with a progress bar. Each session's result is cached
under ``<out>/cache/`` as data (parquet + npz, never pickles; written atomically; keyed by the
settings and the content of every frame and reference file), so an interrupted run continues
where it stopped, a changed setting or file recomputes what it affects, and a damaged cache is
recomputed.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import stat
import uuid
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from handoverlib.errors import HandoverError
from handoverlib.frames.extract import (Detector, ExtractionSettings, FrameAnalysis, FrameResult, GraspMeasurement,
                                        RejectionReason, analyse_frame, extract_frame, measure_grasp)
from handoverlib.frames.features import RAW_FEATURES, handover_features
from handoverlib.frames.grasp import Grasp, SkinRange, mask_regions, segment_skin
from handoverlib.frames.objects import ObjectLibrary, ReferenceObject
from handoverlib.engine import Engine
from handoverlib.study.skin import calibrate_skin, occluder_pixels
from handoverlib.imageio import MAX_FILE_BYTES, check_output_folder
from handoverlib.study.sources import VIDEO_SUFFIXES, frame_names, read_frame, read_frames, session_source
from handoverlib.study.layout import Session, Study, StudyError
from handoverlib.frames.tags import TagDetection, TagDetector

log = logging.getLogger(__name__)

CACHE_VERSION = 4


@dataclass(frozen=True)
class StudyExtractionSettings:
    """Settings of :func:`extract_study` (per-frame ones in ``frame``)."""

    frame: ExtractionSettings = field(default_factory=ExtractionSettings)
    filter: Literal["auto", "thesis"] = "auto"
    calibration: Literal["per-giver", "fixed"] = "per-giver"
    max_still_px: float = 8.0
    two_hands_ratio: float = 0.3
    mirrored: bool = True
    chunk_size: int = 48


# ----------------------------------------------------------------------------- one frame
def frame_row(analysis: FrameAnalysis, settings: ExtractionSettings, rng: np.random.Generator,
              receiver_skin: SkinRange | None = None) -> tuple[dict, np.ndarray]:
    """A frame's row (observation or rejection, plus the filter's cues) and its occluder colours.

    Parameters
    ----------
    analysis : FrameAnalysis
        :func:`~handoverlib.frames.extract.analyse_frame` of the frame with ``settings``.
    settings : ExtractionSettings
        The settings of the analysis; ``settings.skin`` is the giver's skin range.
    rng : numpy.random.Generator
        Samples the occluder pixels (the skin calibration's input).
    receiver_skin : SkinRange, optional
        The receiver's skin range: the two-hands cue counts regions of the giver's or the
        receiver's skin, since after calibration one person's range may not see the other's hand.
    """
    result, pose, obj = analysis.result, analysis.pose, analysis.reference
    if pose is None:
        row = {"status": "rejected", "reason": result.reason.value}
        if result.tag is not None:
            row.update(tag_id=result.tag.tag_id, tag_cx=result.tag.centre[0], tag_cy=result.tag.centre[1])
        return row, np.zeros((0, 3), np.uint8)
    pixels = occluder_pixels(analysis.object_image, obj.image, obj.mask, rng)
    measured = GraspMeasurement(analysis.skin_regions, getattr(result, "grasp", None), getattr(result, "features", None))
    return located_row(pose.tag, obj, pose.rotation, analysis.object_image, settings, receiver_skin, measured), pixels


def located_row(tag: TagDetection, obj: ReferenceObject, rotation: float, object_image: np.ndarray,
                settings: ExtractionSettings, receiver_skin: SkinRange | None = None,
                measured: GraspMeasurement | None = None) -> dict:
    """The row of a frame whose object was located: its pose, then its grasp (or ``no-skin``).

    ``measured`` is :func:`~handoverlib.frames.extract.measure_grasp` of ``object_image`` with
    ``settings``, computed here when not given (the second pass, on a first pass's object image).
    """
    measured = measured or measure_grasp(object_image, obj, rotation, settings)
    row = {"tag_id": obj.tag_id, "object": obj.name, "tag_cx": tag.centre[0], "tag_cy": tag.centre[1],
           "rotation_deg": float(np.degrees(rotation)),
           **{f"tag_{a}{i}": float(tag.corners[i, j]) for i in range(4) for j, a in enumerate("xy")}}
    if measured.grasp is None:
        row.update(status="rejected", reason=RejectionReason.NO_SKIN.value)
        return row
    areas = [cv2.contourArea(c) for c in _hand_regions(object_image, measured.regions, settings, receiver_skin)]
    grasp, features = measured.grasp, measured.features
    row.update(status="observation", reason="", grasp_cx=grasp.centre[0], grasp_cy=grasp.centre[1],
               skin_regions=len(areas), second_region_ratio=float(areas[1] / areas[0]) if len(areas) > 1 else 0.0,
               **{n: getattr(features, n) for n in RAW_FEATURES if n != "tag_id"})
    return row


def _hand_regions(object_image: np.ndarray, regions: tuple[np.ndarray, ...], settings: ExtractionSettings,
                  receiver_skin: SkinRange | None) -> list[np.ndarray]:
    """The skin regions on the object of the giver's or the receiver's skin, largest first
    (``regions``: the giver's)."""
    if receiver_skin is None or receiver_skin == settings.skin:
        return list(regions)
    both = cv2.bitwise_or(segment_skin(object_image, settings.skin, settings.convention),
                          segment_skin(object_image, receiver_skin, settings.convention))
    return mask_regions(both, settings.min_grasp_area)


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
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    arrays = {}
    for name, (vector, box) in kept.items():
        arrays[f"pose:{name}"], arrays[f"box:{name}"] = vector, box
    with tmp.open("wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)


def _read_kept_objects(path: str, names: tuple[str, ...], objects: ObjectLibrary) -> dict:
    """The kept objects of ``names`` found in the file (restored); {} when it cannot be read."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            present = set(archive.files)
            return {name: restore_object(archive[f"pose:{name}"], archive[f"box:{name}"], objects)
                    for name in names if f"pose:{name}" in present and f"box:{name}" in present}
    except Exception as exc:      # absent here (another machine's disk) or damaged: decode the frames again
        log.warning("kept objects %s unusable (%s: %s); decoding those frames again", path, type(exc).__name__, exc)
        return {}


# ----------------------------------------------------------------------------- workers
@dataclass(frozen=True)
class Chunk:
    """Frames of one session for one task.

    ``keep_objects``: the first pass, which returns the located objects for the second;
    ``kept_objects``: the second pass's file of them (frames not in it are decoded again).
    """

    session: str
    source: str
    names: tuple[str, ...] | None       # None: every frame of a video
    skin: SkinRange
    index: int
    receiver_skin: SkinRange | None = None
    keep_objects: bool = False
    kept_objects: str | None = None


class _Worker:
    objects: ObjectLibrary
    detector: TagDetector
    settings: StudyExtractionSettings


_W = _Worker()


def _init(objects_dir: str, names: dict, settings: StudyExtractionSettings) -> None:
    from handoverlib.frames.objects import load_objects
    cv2.setNumThreads(1)
    _W.objects, _W.detector, _W.settings = load_objects(objects_dir, names), TagDetector(), settings


def _run_chunk(chunk: Chunk) -> tuple[Chunk, list[dict], np.ndarray, dict]:
    settings = replace(_W.settings.frame, skin=chunk.skin)
    rng = np.random.default_rng([zlib.crc32(chunk.session.encode()), chunk.index])   # same in every process
    rows, pools, kept = {}, [], {}
    restored = _read_kept_objects(chunk.kept_objects, chunk.names, _W.objects) if chunk.kept_objects else {}
    for name, (tag, obj, rotation, image) in restored.items():
        rows[name] = {"session": chunk.session, "frame": name,
                      **located_row(tag, obj, rotation, image, settings, chunk.receiver_skin)}
    todo = None if chunk.names is None else [n for n in chunk.names if n not in restored]
    frames = (read_frames(Path(chunk.source), todo, mirrored=_W.settings.mirrored, flip_view=True)
              if todo != [] else iter(()))
    extra = []
    try:
        for name, frame in frames:
            if isinstance(frame, Exception):
                row, pixels = {"status": "rejected", "reason": RejectionReason.UNREADABLE_IMAGE.value, "detail": str(frame)}, None
            else:
                analysis = analyse_frame(frame, _W.objects, _W.detector, settings)
                row, pixels = frame_row(analysis, settings, rng, chunk.receiver_skin)
                if chunk.keep_objects and analysis.pose is not None:
                    kept[name] = kept_object(analysis)
            rows[name] = {"session": chunk.session, "frame": name, **row}
            if pixels is not None and len(pixels):
                pools.append(pixels)
    except HandoverError as exc:       # a video OpenCV cannot open: the session's one row says so
        extra.append({"session": chunk.session, "frame": "", "status": "rejected",
                      "reason": RejectionReason.UNREADABLE_IMAGE.value, "detail": str(exc)})
    ordered = [rows[n] for n in chunk.names if n in rows] if chunk.names is not None else list(rows.values())
    return chunk, ordered + extra, np.concatenate(pools) if pools else np.zeros((0, 3), np.uint8), kept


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
    """Every file of a session's source with its content hash (a folder's frames, or the video)."""
    if source.is_dir():
        return [(p.name, file_digest(p)) for p in sorted(source.iterdir())]
    return [source.name, file_digest(source)] if source.exists() else []


def _session_key(session: Session, listing: list, skin: SkinRange, settings: StudyExtractionSettings,
                 objects_key: str) -> str:
    frame = asdict(replace(settings.frame, skin=skin))
    return _digest(CACHE_VERSION, session.name, listing, frame, settings.mirrored, objects_key)


def _objects_key(study: Study) -> str:
    """Content of every file of the objects folder (the db, each reference image and mask) and
    the object names of ``study.yaml`` (the rows carry them)."""
    folder = study.root / "objects"
    files = sorted(p for p in folder.iterdir()) if folder.is_dir() else []
    return _digest([(p.name, file_digest(p)) for p in files], study.object_names)


def _write_atomically(path: Path, frame: pd.DataFrame, pixels: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    unique = f".{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp"      # concurrent runs never share a temporary file
    tmp, tmp_pixels = path.with_suffix(".parquet" + unique), path.with_suffix(".npz" + unique)
    frame.to_parquet(tmp, index=False)
    with tmp_pixels.open("wb") as f:
        np.savez(f, pixels=pixels)
    os.replace(tmp_pixels, path.with_suffix(".npz"))
    os.replace(tmp, path)          # the table last: its presence means the pair is complete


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


# ----------------------------------------------------------------------------- passes
def _pass(sessions: list[Session], skins: dict[str, tuple[SkinRange, SkinRange]], study: Study, out: Path,
          settings: StudyExtractionSettings, engine: Engine, label: str, progress: bool,
          only: dict[str, list[str]] | None = None,
          listings: dict[str, list] | None = None, keep_objects: bool = False,
          kept: dict[str, Path] | None = None) -> dict[str, tuple[pd.DataFrame, np.ndarray]]:
    """Analyse the sessions' frames (``only``: just these frames of a session) with each
    session's skin range; cached per session. ``listings`` keeps each session's hashed file
    listing between the passes (each frame is hashed once a run).

    ``keep_objects`` (the first pass): each computed session's located objects are written next
    to its cache and their files put in ``kept`` (session -> path; a cached session's file too,
    when it is still there); the second pass, given ``kept``, measures those frames from them.
    """
    listings = {} if listings is None else listings
    objects_key = _objects_key(study)
    results, chunks, keys = {}, [], {}
    for s in sessions:
        source = session_source(s.folder)
        if s.name not in listings:
            listings[s.name] = _source_listing(source)
        key = _session_key(s, listings[s.name], skins[s.name][0], settings, objects_key)
        if skins[s.name][1] != skins[s.name][0]:
            key = _digest(key, asdict(skins[s.name][1]))
        if only is not None:
            key = _digest(key, only.get(s.name, []))
        keys[s.name] = out / "cache" / f"{s.name}.{key}.parquet"
        cached = _read_cache(keys[s.name])
        if keep_objects and kept is not None and _kept_path(keys[s.name]).is_file():
            kept[s.name] = _kept_path(keys[s.name])
        if cached is not None:
            results[s.name] = cached
            continue
        names = frame_names(source) if source.is_dir() or not source.exists() else None
        if only is not None and names is not None:
            names = [n for n in names if n in set(only.get(s.name, []))]
        kept_file = str(kept[s.name]) if not keep_objects and kept and s.name in kept else None
        if names is None:
            chunks.append(Chunk(s.name, str(source), None, skins[s.name][0], 0, skins[s.name][1], keep_objects))
        else:
            for i in range(0, max(len(names), 1), settings.chunk_size):
                chunks.append(Chunk(s.name, str(source), tuple(names[i:i + settings.chunk_size]),
                                    skins[s.name][0], i, skins[s.name][1], keep_objects, kept_file))
    expected = {s.name: sum(c.session == s.name for c in chunks) for s in sessions}
    pending: dict[str, list] = {name: [] for name in expected}
    total = sum(len(c.names) if c.names is not None else 1 for c in chunks)
    bar = tqdm(total=total, desc=label, unit="frame", disable=not progress or not chunks)
    args = (str(study.root / "objects"), {o.tag_id: o.name for o in study.objects.values()}, settings)

    def collect(chunk, rows, pixels, objects):
        pending[chunk.session].append((chunk.index, rows, pixels, objects))
        bar.update(len(rows) if chunk.names is not None else 1)
        if len(pending[chunk.session]) == expected[chunk.session]:
            parts = sorted(pending.pop(chunk.session), key=lambda p: p[0])
            table = pd.DataFrame([r for part in parts for r in part[1]])
            pool = np.concatenate([part[2] for part in parts]) if parts else np.zeros((0, 3), np.uint8)
            if keep_objects and kept is not None:
                kept[chunk.session] = _kept_path(keys[chunk.session])
                _write_kept_objects(kept[chunk.session], {n: o for part in parts for n, o in part[3].items()})
            _write_atomically(keys[chunk.session], table, pool)
            results[chunk.session] = (table, pool)

    for result in engine.map(_run_chunk, chunks, _init, args):
        collect(*result)
    bar.close()
    for s in sessions:            # sessions without frames
        results.setdefault(s.name, (pd.DataFrame(), np.zeros((0, 3), np.uint8)))
    return results


def _kept_path(cache: Path) -> Path:
    """The located objects a first-pass session cache keeps for the second pass."""
    return cache.with_suffix(".objects.npz")


def _calibrated_pass(first: dict, sessions: list[Session], study: Study, out: Path, settings: StudyExtractionSettings,
                     engine: Engine, progress: bool, listings: dict, kept: dict[str, Path]) -> tuple[dict, list[dict]]:
    """Each giver's skin range from the first pass's occluder pixels, and the located frames
    measured again with it (from the kept objects): the sessions' tables and the skin rows."""
    fixed = settings.frame.skin
    person_skin, skin_rows = {}, []
    for giver in sorted({s.giver for s in sessions}):
        own = [s for s in sessions if s.giver == giver]
        pixels = np.concatenate([first[s.name][1] for s in own]) if own else np.zeros((0, 3))
        skin, calibrated = calibrate_skin(pixels, fixed)
        skin_rows.append({"giver": giver, "calibrated": calibrated, "pixels": len(pixels),
                          "ycrcb_min": list(skin.ycrcb_min), "ycrcb_max": list(skin.ycrcb_max)})
        person_skin[giver] = skin
    skins = {s.name: (person_skin[s.giver], person_skin.get(s.receiver, fixed)) for s in sessions}
    # only frames whose object was located can change with the skin range
    located = {s.name: first[s.name][0].loc[first[s.name][0]["rotation_deg"].notna(), "frame"].tolist()
               if "rotation_deg" in first[s.name][0] else [] for s in sessions}
    again = _pass(sessions, skins, study, out, settings, engine, "frames (calibrated skin)", progress,
                  only=located, listings=listings, kept=kept)
    for path in kept.values():                  # the second pass is cached now
        path.unlink(missing_ok=True)
    second = {}
    for s in sessions:
        table = first[s.name][0]
        if len(again[s.name][0]):
            redone = again[s.name][0].set_index("frame")
            table = pd.concat([table[~table["frame"].isin(redone.index)], redone.reset_index()])
            table = table.sort_values("frame", kind="stable").reset_index(drop=True)
        second[s.name] = (table, first[s.name][1])
    return second, skin_rows


# ----------------------------------------------------------------------------- the filter
def handover_moments(frames: pd.DataFrame, settings: StudyExtractionSettings) -> pd.Series:
    """Why each observation is not a handover moment ("" when it is), by the filter's cues."""
    reason = pd.Series("", index=frames.index, dtype=object)
    observed = frames["status"] == "observation"
    if settings.filter == "thesis" or not observed.any():
        return reason
    for _, group in frames.groupby("session", sort=False):
        g = group.sort_values("frame")
        same_prev = g["tag_id"].eq(g["tag_id"].shift(1))
        same_next = g["tag_id"].eq(g["tag_id"].shift(-1))
        step_prev = np.hypot(g["tag_cx"].diff(), g["tag_cy"].diff()).where(same_prev, np.inf)
        step_next = np.hypot(g["tag_cx"].diff(-1), g["tag_cy"].diff(-1)).where(same_next, np.inf)
        still = np.minimum(step_prev.fillna(np.inf), step_next.fillna(np.inf)) <= settings.max_still_px
        two_hands = (g["second_region_ratio"].fillna(0) >= settings.two_hands_ratio) & observed.loc[g.index]
        # the object changes hands once per handover: within a run of frames showing the same
        # tag, every frame after the first two-hands frame shows the receiver's grasp
        run = (~same_prev).cumsum()
        receiver = two_hands.groupby(run).cummax() & ~two_hands
        r = pd.Series("", index=g.index, dtype=object)
        r[~still] = "object-moving"
        r[still & two_hands] = "two-hands"
        r[still & ~two_hands & receiver] = "receiver-grasp"
        reason.loc[g.index] = r.where(observed.loc[g.index], "")
    return reason


def first_sample_centres(frames: pd.DataFrame, objects: ObjectLibrary) -> pd.DataFrame:
    """The author's first-sample centre rule on a frames table in (session, frame) order.

    The first observation of each object measures from the ``objects.db`` centre, every later
    one from the mask's (see :func:`handoverlib.frames.features.object_centre`): this recomputes
    the features of those first rows, in the order the author's data file lists the frames.
    Returns a new table.
    """
    frames = frames.copy()
    observed = frames[frames["status"] == "observation"]
    for index in observed.drop_duplicates("tag_id").index:
        row = frames.loc[index]
        grasp = Grasp(centre=np.array([row["grasp_cx"], row["grasp_cy"]]), width=row["grasp_width"],
                      height=row["grasp_height"], angle=row["grasp_angle"], contour=np.zeros((0, 1, 2), np.int32))
        features = handover_features(objects[int(row["tag_id"])], grasp, np.radians(row["rotation_deg"]),
                                     "thesis-code", first_of_object=True)
        for name in RAW_FEATURES[1:]:
            frames.at[index, name] = getattr(features, name)
    return frames


# ----------------------------------------------------------------------------- the study
@dataclass
class StudyExtraction:
    """What :func:`extract_study` produced: every frame's row, the samples, the rejections, the skin ranges."""

    frames: pd.DataFrame
    samples: pd.DataFrame
    rejections: pd.DataFrame
    skin: pd.DataFrame


def extract_study(study: Study | str | Path, out: str | Path,
                  settings: StudyExtractionSettings = StudyExtractionSettings(), *,
                  workers: int | None = None, progress: bool = True, scheduler: str | None = None) -> StudyExtraction:
    """Extract every session of ``study`` into ``out``: ``samples.parquet``, ``rejections.parquet``,
    ``frames.parquet`` (every frame with the filter's cues) and ``skin.csv`` (each giver's range).

    The chunks of frames run on :func:`~handoverlib.engine.map_tasks`'s engine: ``workers``
    local processes (default: every core), or the workers of the Dask cluster at ``scheduler``
    (``"tcp://HOST:PORT"``, or ``"local"`` for a ``LocalCluster`` of ``workers`` processes); the
    tables are the same whatever the engine and the number of workers.
    """
    study = study if isinstance(study, Study) else Study.open(study)
    out = check_output_folder(out, HandoverError)
    study.objects                                   # noqa: B018 - a bad objects folder is named before any work
    workers = workers or os.cpu_count() or 1
    sessions = study.sessions
    fixed = settings.frame.skin
    listings: dict[str, list] = {}
    kept: dict[str, Path] = {}
    per_giver = settings.calibration == "per-giver"
    with Engine(workers, scheduler) as engine:
        first = _pass(sessions, {s.name: (fixed, fixed) for s in sessions}, study, out, settings, engine,
                      "frames (fixed skin range)", progress, listings=listings, keep_objects=per_giver, kept=kept)
        second, skin_rows = (_calibrated_pass(first, sessions, study, out, settings, engine, progress, listings, kept)
                             if per_giver else (first, []))
    tables = [second[s.name][0].assign(giver=s.giver, receiver=s.receiver) for s in sessions if len(second[s.name][0])]
    frames = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(
        columns=["session", "frame", "status", "reason", "giver", "receiver"])
    frames.insert(0, "study", study.name)
    for column in ("second_region_ratio", "tag_id", "tag_cx", "tag_cy"):
        if column not in frames:
            frames[column] = np.nan
    if settings.frame.convention == "thesis-code":
        frames = first_sample_centres(frames, study.objects)
    frames["filter_reason"] = handover_moments(frames, settings)
    is_sample = (frames["status"] == "observation") & (frames["filter_reason"] == "")
    samples = frames[is_sample].drop(columns=["status", "reason", "filter_reason"]).reset_index(drop=True)
    rejections = frames[~is_sample].assign(reason=lambda f: f["reason"].where(f["reason"] != "", f["filter_reason"]))
    rejections = rejections[["study", "session", "frame", "reason"] + (["detail"] if "detail" in rejections else [])]
    empty = [s.name for s in sessions if not len(second[s.name][0])]
    if empty:
        rejections = pd.concat([rejections, pd.DataFrame({"study": study.name, "session": empty, "frame": "",
                                                          "reason": "empty-recording"})], ignore_index=True)
    skin = pd.DataFrame(skin_rows)
    out.mkdir(parents=True, exist_ok=True)
    frames.to_parquet(out / "frames.parquet", index=False)
    samples.to_parquet(out / "samples.parquet", index=False)
    rejections.reset_index(drop=True).to_parquet(out / "rejections.parquet", index=False)
    skin.to_csv(out / "skin.csv", index=False)
    log.info("%s: %d samples, %d rejections", study.name, len(samples), len(rejections))
    return StudyExtraction(frames, samples, rejections.reset_index(drop=True), skin)


def observe_frame(study: Study, session: str, frame: str, detector: Detector, skin: SkinRange | None = None,
                  settings: ExtractionSettings = ExtractionSettings(), *,
                  mirrored: bool = True) -> tuple[np.ndarray, FrameResult]:
    """One frame of a study through the per-frame chain again (to draw a sample): ``(frame, result)``.

    Parameters
    ----------
    study : Study
    session, frame : str
        The sample's ``session`` and ``frame`` (a file name, or a video frame's ``"%05d"`` index).
    detector : TagDetector
        The caller's detector (one per process).
    skin : SkinRange, optional
        The giver's skin range (None: ``settings.skin``).
    settings : ExtractionSettings
    mirrored : bool
        The recordings are mirrored (:attr:`StudyExtractionSettings.mirrored`).

    Raises
    ------
    StudyError
        The study has no such session.
    UnreadableImageError
        The session has no readable frame of that name.
    """
    image = read_study_frame(study, session, frame, mirrored=mirrored)
    return image, extract_frame(image, study.objects, detector, replace(settings, skin=skin or settings.skin))


def read_study_frame(study: Study, session: str, frame: str, *, mirrored: bool = True) -> np.ndarray:
    """One frame of a study's session, read through its source (JPEG folder or video), flipped
    when ``mirrored``.

    Raises
    ------
    StudyError
        The study has no such session.
    UnreadableImageError
        The session has no readable frame of that name.
    """
    found = [s for s in study.sessions if s.name == session]
    if not found:
        raise StudyError(f"{study.root}: no session {session!r}")
    return read_frame(session_source(found[0].folder), frame, mirrored=mirrored)


def skin_ranges(skin: pd.DataFrame) -> dict[str, SkinRange]:
    """Giver -> skin range from :attr:`StudyExtraction.skin`."""
    return {row.giver: SkinRange(tuple(row.ycrcb_min), tuple(row.ycrcb_max)) for row in skin.itertuples()}


def dropped_by_filter(filtered: StudyExtraction, unfiltered: StudyExtraction) -> pd.DataFrame:
    """Samples of an unfiltered (thesis-style) run that the filter rejected, with its reason."""
    keys = ["session", "frame"]
    merged = unfiltered.samples.merge(filtered.samples[keys].assign(_kept=True), on=keys, how="left")
    dropped = merged[merged["_kept"].isna()].drop(columns="_kept")
    reasons = filtered.frames[keys + ["filter_reason"]]
    return dropped.merge(reasons, on=keys, how="left")
