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

Work runs in processes over chunks of frames with a progress bar. Each session's result is cached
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
from handoverlib.frames.extract import (Detector, ExtractionSettings, FrameAnalysis, FrameResult, Observation,
                                        RejectionReason, analyse_frame, extract_frame)
from handoverlib.frames.features import RAW_FEATURES, handover_features
from handoverlib.frames.grasp import Grasp, SkinRange, mask_regions, segment_skin
from handoverlib.frames.objects import ObjectLibrary
from handoverlib.engine import map_tasks
from handoverlib.study.skin import calibrate_skin, occluder_pixels
from handoverlib.imageio import MAX_FILE_BYTES, check_output_folder
from handoverlib.study.sources import VIDEO_SUFFIXES, frame_names, read_frame, read_frames, session_source
from handoverlib.study.layout import Session, Study, StudyError
from handoverlib.frames.tags import TagDetector

log = logging.getLogger(__name__)

CACHE_VERSION = 3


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
    row = {"tag_id": obj.tag_id, "object": obj.name, "tag_cx": pose.tag.centre[0], "tag_cy": pose.tag.centre[1],
           "rotation_deg": float(np.degrees(pose.rotation)),
           **{f"tag_{a}{i}": float(pose.tag.corners[i, j]) for i in range(4) for j, a in enumerate("xy")}}
    if not isinstance(result, Observation):
        row.update(status="rejected", reason=result.reason.value)
        return row, pixels
    areas = [cv2.contourArea(c) for c in _hand_regions(analysis, settings, receiver_skin)]
    row.update(status="observation", reason="", grasp_cx=result.grasp.centre[0], grasp_cy=result.grasp.centre[1],
               skin_regions=len(areas), second_region_ratio=float(areas[1] / areas[0]) if len(areas) > 1 else 0.0,
               **{n: getattr(result.features, n) for n in RAW_FEATURES if n != "tag_id"})
    return row, pixels


def _hand_regions(analysis: FrameAnalysis, settings: ExtractionSettings,
                  receiver_skin: SkinRange | None) -> list[np.ndarray]:
    """The skin regions on the object of the giver's or the receiver's skin, largest first."""
    if receiver_skin is None or receiver_skin == settings.skin:
        return list(analysis.skin_regions)
    both = cv2.bitwise_or(segment_skin(analysis.object_image, settings.skin, settings.convention),
                          segment_skin(analysis.object_image, receiver_skin, settings.convention))
    return mask_regions(both, settings.min_grasp_area)


# ----------------------------------------------------------------------------- workers
@dataclass(frozen=True)
class Chunk:
    session: str
    source: str
    names: tuple[str, ...] | None       # None: every frame of a video
    skin: SkinRange
    index: int
    receiver_skin: SkinRange | None = None


class _Worker:
    objects: ObjectLibrary
    detector: TagDetector
    settings: StudyExtractionSettings


_W = _Worker()


def _init(objects_dir: str, names: dict, settings: StudyExtractionSettings) -> None:
    from handoverlib.frames.objects import load_objects
    cv2.setNumThreads(1)
    _W.objects, _W.detector, _W.settings = load_objects(objects_dir, names), TagDetector(), settings


def _run_chunk(chunk: Chunk) -> tuple[Chunk, list[dict], np.ndarray]:
    settings = replace(_W.settings.frame, skin=chunk.skin)
    rng = np.random.default_rng([zlib.crc32(chunk.session.encode()), chunk.index])   # same in every process
    rows, pools = [], []
    frames = read_frames(Path(chunk.source), list(chunk.names) if chunk.names is not None else None,
                         mirrored=_W.settings.mirrored)
    try:
        for name, frame in frames:
            if isinstance(frame, Exception):
                row, pixels = {"status": "rejected", "reason": RejectionReason.UNREADABLE_IMAGE.value, "detail": str(frame)}, None
            else:
                analysis = analyse_frame(frame, _W.objects, _W.detector, settings)
                row, pixels = frame_row(analysis, settings, rng, chunk.receiver_skin)
            rows.append({"session": chunk.session, "frame": name, **row})
            if pixels is not None and len(pixels):
                pools.append(pixels)
    except HandoverError as exc:       # a video OpenCV cannot open: the session's one row says so
        rows.append({"session": chunk.session, "frame": "", "status": "rejected",
                     "reason": RejectionReason.UNREADABLE_IMAGE.value, "detail": str(exc)})
    return chunk, rows, np.concatenate(pools) if pools else np.zeros((0, 3), np.uint8)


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
          settings: StudyExtractionSettings, workers: int, label: str, progress: bool,
          only: dict[str, list[str]] | None = None, scheduler: str | None = None,
          listings: dict[str, list] | None = None) -> dict[str, tuple[pd.DataFrame, np.ndarray]]:
    """Analyse the sessions' frames (``only``: just these frames of a session) with each
    session's skin range; cached per session. ``listings`` keeps each session's hashed file
    listing between the passes (each frame is hashed once a run)."""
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
        if cached is not None:
            results[s.name] = cached
            continue
        names = frame_names(source) if source.is_dir() or not source.exists() else None
        if only is not None and names is not None:
            names = [n for n in names if n in set(only.get(s.name, []))]
        if names is None:
            chunks.append(Chunk(s.name, str(source), None, skins[s.name][0], 0, skins[s.name][1]))
        else:
            for i in range(0, max(len(names), 1), settings.chunk_size):
                chunks.append(Chunk(s.name, str(source), tuple(names[i:i + settings.chunk_size]),
                                    skins[s.name][0], i, skins[s.name][1]))
    expected = {s.name: sum(c.session == s.name for c in chunks) for s in sessions}
    pending: dict[str, list] = {name: [] for name in expected}
    total = sum(len(c.names) if c.names is not None else 1 for c in chunks)
    bar = tqdm(total=total, desc=label, unit="frame", disable=not progress or not chunks)
    args = (str(study.root / "objects"), {o.tag_id: o.name for o in study.objects.values()}, settings)

    def collect(chunk, rows, pixels):
        pending[chunk.session].append((chunk.index, rows, pixels))
        bar.update(len(rows) if chunk.names is not None else 1)
        if len(pending[chunk.session]) == expected[chunk.session]:
            parts = sorted(pending.pop(chunk.session), key=lambda p: p[0])
            table = pd.DataFrame([r for _, rows_, _ in parts for r in rows_])
            pool = np.concatenate([p for _, _, p in parts]) if parts else np.zeros((0, 3), np.uint8)
            _write_atomically(keys[chunk.session], table, pool)
            results[chunk.session] = (table, pool)

    for result in map_tasks(_run_chunk, chunks, _init, args, workers=workers, scheduler=scheduler):
        collect(*result)
    bar.close()
    for s in sessions:            # sessions without frames
        results.setdefault(s.name, (pd.DataFrame(), np.zeros((0, 3), np.uint8)))
    return results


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
    first = _pass(sessions, {s.name: (fixed, fixed) for s in sessions}, study, out, settings, workers,
                  "frames (fixed skin range)", progress, scheduler=scheduler, listings=listings)
    skin_rows = []
    if settings.calibration == "per-giver":
        person_skin = {}
        for giver in sorted({s.giver for s in sessions}):
            own = [s for s in sessions if s.giver == giver]
            pixels = np.concatenate([first[s.name][1] for s in own]) if own else np.zeros((0, 3))
            skin, calibrated = calibrate_skin(pixels, fixed)
            skin_rows.append({"giver": giver, "calibrated": calibrated, "pixels": len(pixels),
                              "ycrcb_min": list(skin.ycrcb_min), "ycrcb_max": list(skin.ycrcb_max)})
            person_skin[giver] = skin
        skins = {s.name: (person_skin[s.giver], person_skin.get(s.receiver, fixed)) for s in sessions}
        # only frames whose object was located can change with the skin range
        located = {s.name: first[s.name][0].loc[first[s.name][0]["tag_id"].notna() & (first[s.name][0]["reason"] != RejectionReason.UNKNOWN_TAG.value), "frame"].tolist()
                   if len(first[s.name][0]) and "tag_id" in first[s.name][0] else [] for s in sessions}
        again = _pass(sessions, skins, study, out, settings, workers, "frames (calibrated skin)", progress,
                      only=located, scheduler=scheduler, listings=listings)
        second = {}
        for s in sessions:
            table = first[s.name][0]
            if len(again[s.name][0]):
                redone = again[s.name][0].set_index("frame")
                table = pd.concat([table[~table["frame"].isin(redone.index)], redone.reset_index()])
                table = table.sort_values("frame", kind="stable").reset_index(drop=True)
            second[s.name] = (table, first[s.name][1])
    else:
        second = first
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
