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
  of frames showing that tag: later ones show the receiver's grasp, Fig 3.7). Without a tag
  (``observation="tagless"``) a grasp region larger than ``merged_hands_ratio`` times the
  object's median in the session is two hands too: with no label between them the hands of an
  exchange often touch and form one region. ``"thesis"`` keeps every flagged frame, like the
  thesis before its manual pass.

Each frame is decoded, and searched for its tag, once: the first pass keeps every located object
as seen in reference pose (its non-black box and its pose, ``<session>.<key>.objects.npz`` beside
the session's cache, removed when the run ends), and the calibrated pass measures the grasps on
those. A worker that cannot read that file (another machine's disk, a damaged file) decodes the
frames again, with a log line; the tables are the same either way.

Two options, off by default, make it faster on a JPEG folder
(:mod:`handoverlib.frames.tracking`): ``decode="partial"`` decodes only the rows and columns the
chain reads (the same pixels, so the same tables), ``tag_search="tracked"`` searches a window
around the tag of the frame before first (within a chunk; part of the cache key), and
``tag_search="coarse"`` also searches the whole ROI at half resolution first.
``observation="tagless"`` finds each frame's object without its tag, from the reference objects'
photographs (:func:`~handoverlib.frames.tagless.observe_tagless`, the pose tracked within a chunk);
its calibrated pass searches every frame again, not only the located ones, since the hands' range
also shapes the object's mask (a dark hand outside the thesis's range is taken for the object).

Work runs on an :class:`~handoverlib.engine.Engine` (one for both passes) over chunks of frames
with a progress bar. Each session's result is cached under ``<out>/cache/``
(:mod:`handoverlib.study.cache`: data, never pickles; keyed by the settings and the content of
every frame and reference file), so an interrupted run continues where it stopped, a changed
setting or file recomputes what it affects, and a damaged cache is recomputed. The settings are
:class:`~handoverlib.study.settings.StudyExtractionConfig`; a frame's row is
:mod:`handoverlib.study.observation`'s.
"""
from __future__ import annotations

import logging
import os
import threading
import zlib
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from handoverlib.errors import HandoverError, UnreadableImageError
from handoverlib.frames.extract import ExtractionConfig, FrameAnalysis, RejectionReason, analyse_frame
from handoverlib.frames.features import RAW_FEATURES, handover_features
from handoverlib.frames.grasp import Grasp, SkinRange
from handoverlib.frames.objects import ObjectLibrary
from handoverlib.engine import Engine
from handoverlib.files import LOCK_NAME, atomic_writes, check_writable, output_lock
from handoverlib.study.cache import (_digest, _kept_path, _kept_paths, _objects_key, _read_cache, _read_kept_objects,
                                     _session_key, _source_listing, _write_atomically, _write_kept_objects,
                                     kept_object)
from handoverlib.study.observation import frame_row, located_row
from handoverlib.study.settings import StudyExtractionConfig
from handoverlib.study.skin import calibrate_skin
from handoverlib.imageio import check_output_folder
from handoverlib.study.check import check_study
from handoverlib.study.rosbag import is_bag
from handoverlib.study.sources import frame_names, frames_mirrored, read_frames, session_frame_size, session_source
from handoverlib.study.layout import Session, Study, StudyError
from handoverlib.frames.background import median_background
from handoverlib.frames.tagless import TaglessLocator, observe_tagless
from handoverlib.frames.tags import COARSE_DECIMATE, TagDetector
from handoverlib.frames.tracking import analyse_frame_files

log = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- workers
@dataclass(frozen=True)
class Chunk:
    """Frames of one session for one task.

    ``keep_objects``: the first pass's file to write the chunk's located objects into, for the
    second; ``kept_objects``: the second pass's files of them (frames in none are decoded again).
    """

    session: str
    source: str
    names: tuple[str, ...] | None       # None: every frame of a video
    skin: SkinRange
    index: int
    receiver_skin: SkinRange | None = None
    keep_objects: str | None = None
    kept_objects: tuple[str, ...] = ()
    mirrored: bool = True
    frame_size: tuple[int, int] | None = None     # (width, height) of the session's frames; others are rejected
    background_frames: tuple[str, ...] = ()       # tag-free "segment": the session's frames its background is made of


class _Worker(threading.local):
    """A worker thread's state (:func:`_init`): its own tag detector, whatever the threads of a process."""

    objects: ObjectLibrary
    detector: TagDetector
    coarse: TagDetector | None          # tag_search="coarse"'s decimated detector
    tagless: TaglessLocator | None      # observation="tagless"'s locator
    settings: StudyExtractionConfig
    background: tuple[tuple, np.ndarray | None] = ((), None)     # the last session's (key, background)


_W = _Worker()


def _init(objects_dir: str, names: dict, settings: StudyExtractionConfig) -> None:
    from handoverlib.frames.objects import load_objects
    cv2.setNumThreads(1)
    _W.objects, _W.detector, _W.settings = load_objects(objects_dir, names), TagDetector(), settings
    _W.coarse = TagDetector(quad_decimate=COARSE_DECIMATE) if settings.tag_search == "coarse" else None
    _W.tagless = (TaglessLocator(_W.objects, settings.tagless, settings.frame.roi)
                  if settings.observation == "tagless" else None)


def _run_chunk(chunk: Chunk) -> tuple[Chunk, list[dict], np.ndarray, str | None]:
    settings = replace(_W.settings.frame, skin=chunk.skin)
    rng = np.random.default_rng([zlib.crc32(chunk.session.encode()), chunk.index])   # same in every process
    rows, pools, kept = {}, [], {}
    restored = _read_kept_objects(chunk.kept_objects, chunk.names, _W.objects) if chunk.kept_objects else {}
    for name, (tag, obj, rotation, image) in restored.items():
        rows[name] = {"session": chunk.session, "frame": name,
                      **located_row(tag, obj, rotation, image, settings, chunk.receiver_skin)}
    todo = None if chunk.names is None else [n for n in chunk.names if n not in restored]
    extra = []
    try:
        for name, outcome in _analysed_frames(chunk, todo, settings):
            if isinstance(outcome, Exception):
                row, pixels = {"status": "rejected", "reason": RejectionReason.UNREADABLE_IMAGE.value, "detail": str(outcome)}, None
            elif isinstance(outcome, tuple):
                (w, h), (sw, sh) = outcome, chunk.frame_size
                row, pixels = {"status": "rejected", "reason": RejectionReason.FRAME_SIZE_DIFFERS.value,
                               "detail": f"{w}x{h} px among the session's frames of {sw}x{sh} px: the ROI and "
                                         "every threshold are in px, so a frame of another size measures another "
                                         "thing (record one resolution per session)"}, None
            else:
                analysis = outcome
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
    if kept:
        _write_kept_objects(Path(chunk.keep_objects), kept)
    return chunk, ordered + extra, np.concatenate(pools) if pools else np.zeros((0, 3), np.uint8), \
        chunk.keep_objects if kept else None


def _analysed_frames(chunk: Chunk, todo: list[str] | None, settings: ExtractionConfig
                     ) -> Iterator[tuple[str, FrameAnalysis | UnreadableImageError | tuple[int, int]]]:
    """``(name, outcome)`` of each frame to do, in order: its analysis, the error that kept it
    from being read, or the ``(width, height)`` of a frame of another size than the session's
    (not analysed). A JPEG folder with ``decode="partial"`` or another ``tag_search`` goes
    through :func:`~handoverlib.frames.tracking.analyse_frame_files`; anything else is decoded
    whole and searched in the whole ROI."""
    study = _W.settings
    if todo == []:
        return
    if study.observation == "tagless":
        yield from _observed_without_tags(chunk, todo, settings)
        return
    if (study.decode, study.tag_search) != ("full", "roi") and todo is not None and Path(chunk.source).is_dir():
        for o in analyse_frame_files(Path(chunk.source), todo, _W.objects, _W.detector, settings,
                                     mirrored=chunk.mirrored, decode=study.decode, tag_search=study.tag_search,
                                     track_margin=study.track_margin, reanchor_every=study.reanchor_every,
                                     frame_size=chunk.frame_size, coarse_detector=_W.coarse):
            yield o.name, o.error if o.error is not None else (o.analysis if o.analysis is not None else o.size)
        return
    for name, frame in read_frames(Path(chunk.source), todo, mirrored=chunk.mirrored, flip_view=True):
        if isinstance(frame, Exception):
            yield name, frame
        elif chunk.frame_size is not None and (frame.shape[1], frame.shape[0]) != chunk.frame_size:
            yield name, (frame.shape[1], frame.shape[0])
        else:
            yield name, analyse_frame(frame, _W.objects, _W.detector, settings)


def _observed_without_tags(chunk: Chunk, todo: list[str] | None, settings: ExtractionConfig
                           ) -> Iterator[tuple[str, FrameAnalysis | UnreadableImageError | tuple[int, int]]]:
    """:func:`_analysed_frames` with ``observation="tagless"``: each frame decoded whole, its
    object found from the references (:func:`~handoverlib.frames.tagless.observe_tagless`), the
    pose tracked from the frame before (a frame that cannot be read, or a miss, ends the track)."""
    previous, background = None, _session_background(chunk)
    hands = tuple(r for r in (settings.skin, chunk.receiver_skin) if r is not None)
    for name, frame in read_frames(Path(chunk.source), todo, mirrored=chunk.mirrored, flip_view=True):
        if isinstance(frame, Exception):
            previous = None
            yield name, frame
        elif chunk.frame_size is not None and (frame.shape[1], frame.shape[0]) != chunk.frame_size:
            previous = None
            yield name, (frame.shape[1], frame.shape[0])
        else:
            analysis, previous = observe_tagless(frame, _W.tagless, _W.objects, _W.detector, settings, previous,
                                                 background, hands)
            yield name, analysis


def _session_background(chunk: Chunk) -> np.ndarray | None:
    """The background of the chunk's session over the locator's search window: the median of
    its ``background_frames`` (:func:`~handoverlib.frames.background.median_background`); None
    without them or with fewer than 3 readable of the session's size (each frame's room is then
    estimated from the frame itself).
    Kept for the worker's next chunk of the same session."""
    if not chunk.background_frames:
        return None
    key = (chunk.source, chunk.background_frames)
    if _W.background[0] == key:
        return _W.background[1]
    windows = []
    for _, frame in read_frames(Path(chunk.source), list(chunk.background_frames), mirrored=chunk.mirrored,
                                flip_view=True):
        if isinstance(frame, Exception) or (chunk.frame_size is not None
                                            and (frame.shape[1], frame.shape[0]) != chunk.frame_size):
            continue
        try:
            windows.append(np.array(_W.tagless.search_window(frame)))
        except ValueError:              # too small for the ROI: each frame is a frame-too-small rejection
            continue
    sizes = {w.shape for w in windows}
    background = median_background(windows) if len(windows) >= 3 and len(sizes) == 1 else None
    if background is None:
        log.warning("%s: %d of %d background frames usable; each frame's room is estimated from itself",
                    chunk.session, len(windows), len(chunk.background_frames))
    _W.background = (key, background)
    return background


def _background_names(names: list[str], settings: StudyExtractionConfig) -> tuple[str, ...]:
    """Up to ``segment_background_frames`` of a session's frames, evenly spread (the tag-free
    ``"segment"`` method's background); none for the other observations and methods."""
    tagless = settings.tagless
    if settings.observation != "tagless" or tagless.method != "segment" or not names:
        return ()
    picks = np.linspace(0, len(names) - 1, min(tagless.segment_background_frames, len(names))).round().astype(int)
    return tuple(names[i] for i in sorted(set(picks)))


# ----------------------------------------------------------------------------- passes
def _pass(sessions: list[Session], skins: dict[str, tuple[SkinRange, SkinRange]], study: Study, out: Path,
          settings: StudyExtractionConfig, engine: Engine, label: str, progress: bool,
          only: dict[str, list[str]] | None = None,
          listings: dict[str, tuple] | None = None, keep_objects: bool = False,
          kept: dict[str, list[Path]] | None = None) -> dict[str, tuple[pd.DataFrame, np.ndarray]]:
    """Analyse the sessions' frames (``only``: just these frames of a session) with each
    session's skin range; cached per session. ``listings`` keeps each session's hashed file
    listing and frame size between the passes (each frame is hashed once a run).

    ``keep_objects`` (the first pass): each computed chunk's located objects are written next
    to its session's cache by its worker and the files put in ``kept`` (session -> paths; a cached
    session's files too, when they are still there); the second pass, given ``kept``, measures
    those frames from them.
    """
    listings = {} if listings is None else listings
    objects_key = _objects_key(study)
    results, chunks, keys = {}, [], {}
    for s in sessions:
        source = session_source(s.folder)
        mirrored = frames_mirrored(s.mirrored, source, settings.mirrored)
        if s.name not in listings:               # once a run: the files' content hashes and the frames' size
            listings[s.name] = (_source_listing(source), session_frame_size(source, frame_names(source))
                                if source.is_dir() or is_bag(source) else None)
        listing, size = listings[s.name]
        key = _session_key(s, listing, skins[s.name][0], settings, objects_key, mirrored)
        if size is not None:                     # a session of mixed sizes: the others are rejections
            key = _digest(key, "frame-size", size)
        if skins[s.name][1] != skins[s.name][0]:
            key = _digest(key, asdict(skins[s.name][1]))
        if settings.observation != "tag":        # the tag-free pose is tracked through a chunk's frames too
            key = _digest(key, "observation", settings.observation, asdict(settings.tagless), settings.chunk_size)
        if settings.tag_search != "roi":         # a track runs through a chunk's frames (decode="partial": same pixels)
            key = _digest(key, "tag-search", settings.tag_search, settings.track_margin, settings.reanchor_every,
                          settings.chunk_size)
        if only is not None:
            key = _digest(key, only.get(s.name, []))
        keys[s.name] = out / "cache" / f"{s.name}.{key}.parquet"
        cached = _read_cache(keys[s.name])
        if keep_objects and kept is not None and _kept_paths(keys[s.name]):
            kept[s.name] = _kept_paths(keys[s.name])
        if cached is not None:
            results[s.name] = cached
            continue
        names = frame_names(source) if is_bag(source) or source.is_dir() or not source.exists() else None
        backdrop = _background_names(names, settings) if names is not None else ()
        if only is not None and names is not None:
            names = [n for n in names if n in set(only.get(s.name, []))]
        kept_files = tuple(str(p) for p in kept.get(s.name, ())) if not keep_objects and kept else ()
        if names is None:
            chunks.append(Chunk(s.name, str(source), None, skins[s.name][0], 0, skins[s.name][1],
                                str(_kept_path(keys[s.name], 0)) if keep_objects else None, mirrored=mirrored))
        else:
            for i in range(0, max(len(names), 1), settings.chunk_size):
                chunks.append(Chunk(s.name, str(source), tuple(names[i:i + settings.chunk_size]), skins[s.name][0], i,
                                    skins[s.name][1], str(_kept_path(keys[s.name], i)) if keep_objects else None,
                                    kept_files, mirrored, size, backdrop))
    expected = {s.name: sum(c.session == s.name for c in chunks) for s in sessions}
    pending: dict[str, list] = {name: [] for name in expected}
    total = sum(len(c.names) if c.names is not None else 1 for c in chunks)
    bar = tqdm(total=total, desc=label, unit="frame", disable=not progress or not chunks)
    args = (str(study.root / "objects"), {o.tag_id: o.name for o in study.objects.values()}, settings)

    def collect(chunk, rows, pixels, kept_file):
        pending[chunk.session].append((chunk.index, rows, pixels, kept_file))
        bar.update(len(rows) if chunk.names is not None else 1)
        if len(pending[chunk.session]) == expected[chunk.session]:
            parts = sorted(pending.pop(chunk.session), key=lambda p: p[0])
            table = pd.DataFrame([r for part in parts for r in part[1]])
            pool = np.concatenate([part[2] for part in parts]) if parts else np.zeros((0, 3), np.uint8)
            if keep_objects and kept is not None:
                kept[chunk.session] = [Path(part[3]) for part in parts if part[3] is not None]
            _write_atomically(keys[chunk.session], table, pool)
            results[chunk.session] = (table, pool)

    for result in engine.map(_run_chunk, chunks, _init, args):
        collect(*result)
    bar.close()
    for s in sessions:            # sessions without frames
        results.setdefault(s.name, (pd.DataFrame(), np.zeros((0, 3), np.uint8)))
    return results


def _calibrated_pass(first: dict, sessions: list[Session], study: Study, out: Path, settings: StudyExtractionConfig,
                     engine: Engine, progress: bool, listings: dict, kept: dict[str, list[Path]]) -> tuple[dict, list[dict]]:
    """Each giver's skin range from the first pass's occluder pixels, and the located frames
    (without tags, every frame) measured again with it (from the kept objects): the sessions'
    tables and the skin rows."""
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
    # with a tag, only frames whose object was located can change with the skin range; without
    # one, the hands' range also shapes the object's mask (a dark hand outside the thesis's range
    # is taken for part of the object), so every frame is searched again
    if settings.observation == "tagless":
        redo = {s.name: first[s.name][0]["frame"].tolist() for s in sessions}
    else:
        redo = {s.name: first[s.name][0].loc[first[s.name][0]["rotation_deg"].notna(), "frame"].tolist()
                if "rotation_deg" in first[s.name][0] else [] for s in sessions}
    again = _pass(sessions, skins, study, out, settings, engine, "frames (calibrated skin)", progress,
                  only=redo, listings=listings, kept=kept)
    for path in (p for paths in kept.values() for p in paths):       # the second pass is cached now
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
def handover_moments(frames: pd.DataFrame, settings: StudyExtractionConfig) -> pd.Series:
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
        if settings.observation == "tagless" and settings.merged_hands_ratio > 0 and "grasp_area" in g:
            # no tag between them: the hands of an exchange may touch and form one large region
            typical = g["grasp_area"].groupby(g["tag_id"]).transform("median")
            two_hands |= (g["grasp_area"] > settings.merged_hands_ratio * typical) & observed.loc[g.index]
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
                  settings: StudyExtractionConfig = StudyExtractionConfig(), *,
                  workers: int | None = None, progress: bool = True, scheduler: str | None = None) -> StudyExtraction:
    """Extract every session of ``study`` into ``out``: ``samples.parquet``, ``rejections.parquet``,
    ``frames.parquet`` (every frame with the filter's cues) and ``skin.csv`` (each giver's range).

    The chunks of frames run on :func:`~handoverlib.engine.map_tasks`'s engine: ``workers``
    local processes (default: every core), or the workers of the Dask cluster at ``scheduler``
    (``"tcp://HOST:PORT"``, or ``"local"`` for a ``LocalCluster`` of ``workers`` processes); the
    tables are the same whatever the engine and the number of workers.

    ``out`` is checked writable before any work, and held by one run at a time (its lock file
    :data:`~handoverlib.files.LOCK_NAME`); the four tables are written together or not at all.
    A session whose frames are not all of one size has the others rejected (``frame-size-differs``).

    Raises
    ------
    StudyError
        A study-wide fault (:func:`~handoverlib.study.check.check_study`'s blocking problems).
    OutputError
        ``out`` cannot be written.
    BusyError
        Another run is extracting into ``out``.
    """
    study = study if isinstance(study, Study) else Study.open(study)
    out = check_output_folder(out, HandoverError)
    engine = Engine(workers or os.cpu_count() or 1, scheduler, preload=(__name__,))
    engine.start_processes()                        # a local pool's processes import while the study is checked
    try:
        blocking = [p for p in check_study(study.root, sample_frames=0, captures=False) if p.blocking]
        if blocking:                                # named before any work, every one (handover study check)
            raise StudyError(f"{study.root}: {len(blocking)} problem(s) to fix before extraction (handover study "
                             f"check lists them all): " + "; ".join(str(p) for p in blocking[:5]))
        study.objects                               # noqa: B018 - a bad objects folder is named before any work
        check_writable(out)                         # a read-only or forbidden output, named before any work
        with output_lock(out / LOCK_NAME, f"the extraction {out}"), engine:
            return _extract(study, out, settings, engine, progress)
    finally:
        engine.close()


def _extract(study: Study, out: Path, settings: StudyExtractionConfig, engine: Engine, progress: bool
             ) -> StudyExtraction:
    """:func:`extract_study`'s work, in a checked output folder whose lock it holds, on an entered engine."""
    sessions = study.sessions
    fixed = settings.frame.skin
    listings: dict[str, tuple] = {}
    kept: dict[str, list[Path]] = {}
    per_giver = settings.calibration == "per-giver"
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
    names = ("frames.parquet", "samples.parquet", "rejections.parquet", "skin.csv")
    with atomic_writes([out / name for name in names]) as files:   # all four or none (a full disk keeps the last run's)
        frames.to_parquet(files[0], index=False)
        samples.to_parquet(files[1], index=False)
        rejections.reset_index(drop=True).to_parquet(files[2], index=False)
        files[3].write(skin.to_csv(index=False).encode())
    log.info("%s: %d samples, %d rejections", study.name, len(samples), len(rejections))
    return StudyExtraction(frames, samples, rejections.reset_index(drop=True), skin)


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
