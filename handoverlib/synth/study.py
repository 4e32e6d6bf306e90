"""Generate a whole synthetic study on disk, in the package's study layout, with its truth.

``generate_study(config, out)`` (and ``handover synth --profile P --out DIR``) writes::

    study.yaml                       name, seed, camera, tag family, objects, test objects + classes
    objects/objects.db, <tag>.jpg, <tag>_mask.jpg      mirrored, db made by the tag detector
    recordings/<session>/rgb/00000.jpg ...             mirrored 1080p JPEG frames
    recordings/<session>/session.yaml                  giver, receiver, frame rate
    captures/<object>/registered/<n>.jpg, depth/<n>    training objects, RGB-D (mirrored)
    test-captures/<object>/...                         the 12 objects never recorded
    test-captures-tagged/<object>/...                  the same scenes with the objects' tags on
    test-objects/objects.db, <tag>.jpg, <tag>_mask.jpg the 12 new objects' references (tagged)
    reference-shots/<object>/rgb/0.jpg, registered/0.jpg, depth/0
                                                       each training object shot with its tag for
                                                       its reference (1080p colour too)
    truth/objects.csv participants.csv handovers.csv frames.csv captures.csv

Everything is drawn from ``config.seed`` through per-task seeds, so the same config gives the
same bytes whatever the number of worker processes.

The truth tables' rows are computed by :mod:`handoverlib.synth.truth`; this module holds the
settings (:class:`SynthConfig`) and renders and writes the study folder.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
import yaml
from tqdm.auto import tqdm

from handoverlib import thesis
from handoverlib.config import MAX_SEED, Validated, from_mapping, read_yaml_mapping
from handoverlib.engine import map_tasks
from handoverlib.errors import HandoverError, ProfileError, SettingsError
from handoverlib.files import check_writable, output_lock
from handoverlib.frames.objects import load_objects, write_object_library
from handoverlib.synth.render import encode_jpeg
from handoverlib.frames.tags import Roi, TagDetector
from handoverlib.study.layout import CAPTURE_FOLDERS, TEST_OBJECTS
from handoverlib.synth.behaviour import BEHAVIOURS, Participant, make_participants, sample_handover
from handoverlib.synth.captures import render_capture, shot_height_mm
from handoverlib.synth.catalogue import CATALOGUE, TEST, TRAINING
from handoverlib.synth.drawing import RenderedObject, from_reference, render_object
from handoverlib.synth.rig import CaptureRigConfig
from handoverlib.synth.scene import PHASES, FramePose, SessionScene, render_frame, session_scene
from handoverlib.synth.truth import (_grasp_truth, _silhouette_truth, _tag_corners, _write_csv, capture_setting_truth,
                                    object_geometry)

log = logging.getLogger(__name__)


#: The most colour frames a twin is made of (the default profile's has a few thousand).
MAX_TWIN_FRAMES = 1_000_000


@dataclass(frozen=True)
class SynthConfig(Validated):
    """Scale knobs and seed of a synthetic study (the ``study:`` block of a profile).

    Attributes
    ----------
    seed : int
    participants : int
        Volunteers (the thesis had 11); every one gives ``sessions_per_giver`` sessions.
    sessions_per_giver : int
        Sessions each participant gives, each to another receiver.
    frames_per_phase : dict
        Frames of each phase of one handover (fetching, approach, moment, exchange, after).
    handovers_per_object : int
        Times each object is handed over in a session.
    captures_per_object, test_captures_per_object : int
        RGB-D captures of each training / test object.
    frame_size : list
        (width, height) of the colour frames, px.
    tag_px : list
        Range of the tag's side in frames, px (the real frames show about 33).
    jpeg_quality : int
    objects_source : str
        "modelled" (drawn from primitives) or "real" (the thesis's reference photographs where
        they exist, modelled otherwise).
    capture_rig : str
        "thesis" (top-down on white paper, randomised: :class:`~handoverlib.synth.rig.CaptureRigConfig`)
        or "dark-mat" (the author's published setting only, fixed: the twin's first rig, kept to measure what the thesis rig changes).
    capture_fixed : list of str
        Randomisations of the thesis rig held fixed (ablations): background, light, camera,
        depth, glass, colour, registration, jpeg (:meth:`~handoverlib.synth.rig.CaptureRigConfig.without`).
    tagged_objects : bool
        The objects carry their tags in the recordings (the thesis's study); false renders the
        tag-free twin: the same sessions with no label on a modelled object and the hands free of
        the label's pull (the thesis's Fig 5.1: people held the objects off the tag). The truth
        keeps the tag's place (``tag_x``, ``tag_y``: where it would be) and the grasps as held.
        The RGB-D captures are those of the tagged twin.
    """

    seed: int = field(default=0, metadata={"min": 0, "max": MAX_SEED, "doc": "seed of the twin (default: the profile's)"})
    participants: int = field(default=11, metadata={"min": 2, "max": 100, "doc": "volunteers (the thesis had 11), each gives sessions"})
    sessions_per_giver: int = field(default=1, metadata={"min": 1, "max": 20, "doc": "sessions each participant gives, each to another receiver"})
    frames_per_phase: dict[str, int] = field(
        default_factory=lambda: {"fetching": 2, "approach": 3, "moment": 4, "exchange": 2, "after": 3},
        metadata={"min": 1, "max": 100,
                  "doc": "frames of each phase of one handover: fetching, approach, moment, exchange, after"})
    handovers_per_object: int = field(default=1, metadata={"min": 1, "max": 20, "doc": "times each object is handed over in a session"})
    captures_per_object: int = field(default=6, metadata={"min": 1, "max": 200, "doc": "RGB-D captures of each training object"})
    test_captures_per_object: int = field(default=6, metadata={"min": 1, "max": 200, "doc": "RGB-D captures of each test object"})
    frame_size: list[int] = field(default_factory=lambda: [1920, 1080],
                                  metadata={"min": 600, "max": 4096, "doc": "[width, height] of the colour frames, px"})
    tag_px: list[int] = field(default_factory=lambda: [31, 38],
                              metadata={"min": 8, "max": 256, "doc": "[smallest, largest] side of the tag in frames, px (real: about 33)"})
    jpeg_quality: int = field(default=90, metadata={"min": 1, "max": 100, "doc": "JPEG quality of the frames"})
    objects_source: Literal["modelled", "real"] = field(default="modelled", metadata={
        "doc": "modelled (drawn from primitives) or real (the thesis's reference photographs for the 15 objects)"})
    capture_rig: Literal["thesis", "dark-mat"] = field(default="thesis", metadata={
        "doc": "RGB-D captures: thesis (top-down on white paper, randomised) or dark-mat (the author's published shots)"})
    capture_fixed: list[str] = field(default_factory=list, metadata={
        "doc": "randomisations of the thesis rig held fixed: background, light, camera, depth, glass, colour, registration, jpeg"})
    tagged_objects: bool = field(default=True, metadata={
        "doc": "the objects carry their tags in the recordings; false: the tag-free twin (no label on a modelled "
               "object, the hands free of its pull; the same truth, the tag's place kept as where it would be)"})

    SECTION = "study"

    def check(self):
        if set(self.frames_per_phase) != set(PHASES) or min(self.frames_per_phase.values()) < 1:
            raise SettingsError(f"study.frames_per_phase needs each of {PHASES} at least once")
        if self.participants < 2:
            raise SettingsError("study.participants must be at least 2 (a giver and a receiver)")
        if self.sessions_per_giver >= self.participants:
            raise SettingsError(f"study.sessions_per_giver must be below study.participants ({self.participants}): "
                                "each of a giver's sessions is with another receiver")
        if len(self.frame_size) != 2 or len(self.tag_px) != 2 or self.tag_px[0] > self.tag_px[1]:
            raise SettingsError("study.frame_size and study.tag_px are [width, height] and [smallest, largest]")
        if self.frame_count() > MAX_TWIN_FRAMES:
            raise SettingsError(f"study: {self.frame_count()} frames (participants x sessions_per_giver x "
                                f"{len(TRAINING)} objects x handovers_per_object x frames_per_phase), more than "
                                f"{MAX_TWIN_FRAMES}; make the twin smaller")
        try:
            self.rig()
        except ValueError as exc:
            raise SettingsError(f"study.capture_fixed: {exc}") from None

    def rig(self) -> CaptureRigConfig:
        """The capture rig these settings describe."""
        if self.capture_rig == "dark-mat":
            return CaptureRigConfig.dark_mat()
        return CaptureRigConfig().without(*self.capture_fixed)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None, where: str = "study") -> "SynthConfig":
        """Build from a profile's mapping; unknown keys and wrong types are :class:`ProfileError`."""
        return from_mapping(cls, data, where)

    def frame_count(self) -> int:
        """The colour frames of the twin's recordings."""
        return (self.participants * self.sessions_per_giver * len(TRAINING) * self.handovers_per_object
                * sum(self.frames_per_phase.values()))

    def estimated_bytes(self) -> int:
        """About the twin's size on disk: its JPEG frames (a tenth of a byte a pixel: the twin's 1080p
        frames take about 0.2 MB) and its RGB-D captures (the raw depth and the colour, about 1 MB each)."""
        frames = self.frame_count() * self.frame_size[0] * self.frame_size[1] // 10
        tests = self.test_captures_per_object * len(TEST) * (2 if self.rig().tagged_test_captures else 1)
        captures = (self.captures_per_object * len(TRAINING) + tests) * 10 ** 6
        return frames + captures

    def fingerprint(self) -> str:
        """A short hash of the settings (and the generator's version): a changed setting regenerates."""
        text = json.dumps({"config": asdict(self), "generator": GENERATOR_VERSION}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


GENERATOR_VERSION = 13          # 13: test-captures-tagged/, test-objects/, tagged_objects (everything of 12 unchanged)


# ----------------------------------------------------------------------------- objects
def reference_objects(config: SynthConfig, real_objects: Path | None = None) -> dict[int, RenderedObject]:
    """Every object of the catalogue in reference pose.

    With ``config.objects_source == "real"``, the 15 training objects are the thesis's reference
    photographs read from ``real_objects`` (an objects folder: ``objects.db`` and its images).
    """
    objects = {spec.tag_id: render_object(spec, seed=config.seed) for spec in TRAINING + TEST}
    if config.objects_source == "real":
        folder = Path(real_objects) if real_objects is not None else None
        if folder is None or not (folder / "objects.db").is_file():
            raise ProfileError(f"study.objects_source: 'real' needs the thesis's objects folder (got {folder})")
        for tag_id, obj in load_objects(folder).items():
            if tag_id in CATALOGUE:
                objects[tag_id] = from_reference(CATALOGUE[tag_id], obj.image, obj.mask, obj.tag_corners)
    return objects


# ----------------------------------------------------------------------------- trajectories
def phase_poses(rng: np.random.Generator, config: SynthConfig, rotation: float, tag_scale: float,
                ) -> list[tuple[str, FramePose]]:
    """The object's path through one handover: (phase, pose) for every frame."""
    w, h = config.frame_size
    roi_x0, roi_y0, roi_x1, roi_y1 = Roi().bounds((h, w))
    target = np.array([rng.uniform(roi_x0 + 110, roi_x1 - 110), rng.uniform(roi_y0 + 110, roi_y1 - 110)])
    tilt = tuple(rng.uniform(-3e-5, 3e-5, 2))
    fetch_rotation = rotation + rng.uniform(-60, 60)
    start = np.array([rng.uniform(0.12, 0.25) * w, rng.uniform(0.62, 0.72) * h])
    poses: list[tuple[str, FramePose]] = []
    n = config.frames_per_phase

    def pose(xy, rot, giver, receiver, motion=0.0):
        return FramePose((float(xy[0]), float(xy[1])), float(rot), tag_scale, tilt, giver, receiver, motion)

    for k in range(n["fetching"]):
        poses.append(("fetching", pose(start + (k * 8, -k * 4), fetch_rotation, True, False, 3)))
    approach_end = target - (rng.uniform(60, 110), rng.uniform(-20, 20))
    for k in range(n["approach"]):
        f = (k + 1) / n["approach"]
        xy = start + (approach_end - start) * f
        poses.append(("approach", pose(xy, fetch_rotation + (rotation - fetch_rotation) * f, True, False, 9 * (1 - f) + 3)))
    for _ in range(n["moment"]):
        poses.append(("moment", pose(target + rng.normal(0, 1.0, 2), rotation + rng.normal(0, 0.4), True, False)))
    for k in range(n["exchange"]):
        poses.append(("exchange", pose(target + (4 + 3 * k, rng.normal(0, 1)), rotation + rng.normal(0, 0.6), True, True, 1)))
    for k in range(n["after"]):
        poses.append(("after", pose(target + (40 + 150 * k, -10 * k), rotation + 8 * k, False, True, 6)))
    return poses


# ----------------------------------------------------------------------------- sessions
def session_name(index: int, giver: int, receiver: int) -> str:
    return f"s{index:02d}_p{giver:02d}-p{receiver:02d}"


def make_sessions(n_participants: int, sessions_per_giver: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """(giver, receiver) pairs: each participant gives ``sessions_per_giver`` times to different
    receivers, the pairs permuted so everyone also receives from several givers."""
    shifts = rng.permutation(np.arange(1, n_participants))
    pairs = [(g, int((g + shifts[r % len(shifts)]) % n_participants))
             for r in range(sessions_per_giver) for g in range(n_participants)]
    order = rng.permutation(len(pairs))
    return [pairs[i] for i in order]


@dataclass(frozen=True)
class SessionTask:
    index: int
    giver: int
    receiver: int


class _Context:
    """What every worker needs: set once per process by the pool initializer."""

    config: SynthConfig
    objects: dict[int, RenderedObject]
    participants: list[Participant]
    out: Path


_CTX = _Context()


def _init_worker(config, objects, participants, out):
    cv2.setNumThreads(1)
    _CTX.config, _CTX.objects, _CTX.participants, _CTX.out = config, objects, participants, out


def render_session(task: SessionTask) -> tuple[list[dict], list[dict]]:
    """Render and write every frame of one session; returns its truth rows (frames, handovers)."""
    config, objects, people = _CTX.config, _CTX.objects, _CTX.participants
    rng = np.random.default_rng([config.seed, 1, task.index])
    giver, receiver = people[task.giver], people[task.receiver]
    name = session_name(task.index, task.giver, task.receiver)
    folder = _CTX.out / "recordings" / name
    (folder / "rgb").mkdir(parents=True, exist_ok=True)
    scene: SessionScene = session_scene(giver, receiver, tuple(config.frame_size), rng)
    order = [t for t in rng.permutation([s.tag_id for s in TRAINING]) for _ in range(config.handovers_per_object)]
    frames, handovers = [], []
    frame_no = 0
    roi = Roi()
    geometries = {tag: object_geometry(o) for tag, o in objects.items()}
    for h_index, tag_id in enumerate(order):
        obj = objects[int(tag_id)]
        truth = sample_handover(BEHAVIOURS[obj.spec.behaviour], giver, rng, geometries[int(tag_id)])
        tag_scale = float(rng.uniform(*config.tag_px)) / obj.tag_side_px
        handovers.append({"session": name, "handover": h_index, "giver": f"p{task.giver:02d}",
                          "receiver": f"p{task.receiver:02d}", "tag_id": int(tag_id), "object": obj.spec.name,
                          "style": truth.style, "rotation_deg": round(truth.rotation, 3),
                          **{f"giver_{k}": round(v, 4) for k, v in asdict(truth.giver_grasp).items()}})
        tagged = config.tagged_objects or obj.untagged is None         # a real reference photograph keeps its tag
        giver_truth = _grasp_truth(obj, truth.giver_grasp, tagged=tagged)
        receiver_truth = _grasp_truth(obj, truth.receiver_grasp, tagged=tagged)
        for phase, pose in phase_poses(rng, config, truth.rotation, tag_scale):
            frame, H = render_frame(scene, obj, pose, giver, receiver, truth.giver_grasp, truth.receiver_grasp, rng,
                                    tagged=tagged)
            file = f"{frame_no:05d}.jpg"
            (folder / "rgb" / file).write_bytes(encode_jpeg(cv2.flip(frame, 1), config.jpeg_quality))
            corners = cv2.perspectiveTransform(_tag_corners(obj)[None], H)[0]
            x0, y0, x1, y1 = roi.bounds(frame.shape)
            in_roi = bool((corners[:, 0] >= x0).all() and (corners[:, 0] < x1).all()
                          and (corners[:, 1] >= y0).all() and (corners[:, 1] < y1).all())
            hands = "both" if pose.giver_holds and pose.receiver_holds else ("giver" if pose.giver_holds else "receiver")
            grasp = receiver_truth if hands == "receiver" else giver_truth
            frames.append({"session": name, "frame": file, "handover": h_index, "giver": f"p{task.giver:02d}",
                           "receiver": f"p{task.receiver:02d}", "tag_id": int(tag_id), "object": obj.spec.name,
                           "phase": phase, "hands": hands, "grasp_of": "receiver" if hands == "receiver" else "giver",
                           "rotation_deg": round((pose.rotation + 180) % 360 - 180, 3),
                           "tag_x": round(pose.tag_xy[0], 2), "tag_y": round(pose.tag_xy[1], 2),
                           "tag_px": round(tag_scale * obj.tag_side_px, 2), "tag_in_roi": in_roi,
                           "homography": " ".join(f"{v:.9g}" for v in (H / H[2, 2]).ravel()), **grasp})
            frame_no += 1
    (folder / "session.yaml").write_text(yaml.safe_dump(
        {"session": name, "giver": f"p{task.giver:02d}", "receiver": f"p{task.receiver:02d}",
         "fps": 30, "frames": frame_no, "mirrored": True, "skin_calibration": None}, sort_keys=False))
    return frames, handovers


# ----------------------------------------------------------------------------- captures
def write_captures(out: Path, objects: dict[int, RenderedObject], config: SynthConfig) -> list[dict]:
    """Every object's RGB-D captures (``captures/``, ``test-captures/``) and the training
    objects' reference shots (:func:`write_reference_shots`); their ``truth/captures.csv`` rows."""
    rows = []
    rig = config.rig()
    for spec in TRAINING + TEST:
        split, n = ("captures", config.captures_per_object) if spec.training else ("test-captures", config.test_captures_per_object)
        folder = out / split / spec.name.replace(" ", "-")
        for k in range(n):
            cap = render_capture(objects[spec.tag_id], np.random.default_rng([config.seed, 2, spec.tag_id, k]), rig)
            _write_capture(folder, k, cap)
            rows.append(_capture_row("train" if spec.training else "test", spec, k, cap, objects[spec.tag_id]))
            if not spec.training and rig.tagged_test_captures:
                tagged = render_capture(objects[spec.tag_id], np.random.default_rng([config.seed, 2, spec.tag_id, k]),
                                        rig, tagged=True)
                _write_capture(out / TAGGED_TEST_CAPTURES / spec.name.replace(" ", "-"), k, tagged)
                rows.append(_capture_row("test-tagged", spec, k, tagged, objects[spec.tag_id]))
    return rows + write_reference_shots(out, objects, config)


#: The twin's test captures shot again with the new objects' tags on (and :data:`TEST_OBJECTS`, their references).
TAGGED_TEST_CAPTURES = CAPTURE_FOLDERS["test-tagged"]


#: The folder of the twin's reference shots: ``reference-shots/<object>/{rgb,registered,depth}/0``.
REFERENCE_SHOTS = "reference-shots"


def write_reference_shots(out: Path, objects: dict[int, RenderedObject], config: SynthConfig) -> list[dict]:
    """Shoot every training object once with its tag, as a lab shoots the photograph it cuts the
    object's reference from (the thesis's Kinect shots): colour ``rgb/0.jpg`` (1920x1080),
    ``registered/0.jpg`` and ``depth/0``, all mirrored, in ``reference-shots/<object>/``.

    A shot is a capture (:func:`~handoverlib.synth.captures.render_capture`) under the study's rig
    with the tag always on, the camera at :func:`~handoverlib.synth.captures.shot_height_mm` (the
    colour view at the reference's own scale, registered as the real Kinect registers), the object
    laid in its reference pose (rotation 0: a reference's pose is the zero of every rotation
    measured against it, so a reference made from the shot measures the twin's rotations) and in
    its reference colours (no recolouring, metal at its own brightness: the reference is cut from
    this photograph). Drawn from seeds of their own, so the frames and the training and test
    captures are those of a study without shots. Returns their ``truth/captures.csv`` rows,
    ``split`` "shot".
    """
    rows, rig = [], config.rig()
    for spec in TRAINING:
        obj = objects[spec.tag_id]
        cap = render_capture(obj, np.random.default_rng([config.seed, 4, spec.tag_id]),
                             rig.for_reference_shot(shot_height_mm(obj)), tagged=True, rgb=True, rotation=0.0)
        folder = out / REFERENCE_SHOTS / spec.name.replace(" ", "-")
        _write_capture(folder, 0, cap)
        rows.append(_capture_row("shot", spec, 0, cap, obj))
    return rows


def _write_capture(folder: Path, k: int, cap) -> None:
    """A capture's files, mirrored as the Kinect stores them: ``registered/<k>.jpg``, ``depth/<k>``
    (little-endian float32 mm) and, when rendered, ``rgb/<k>.jpg``."""
    (folder / "registered").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(parents=True, exist_ok=True)
    (folder / "registered" / f"{k}.jpg").write_bytes(encode_jpeg(cv2.flip(cap.colour, 1), cap.jpeg_quality))
    np.ascontiguousarray(cv2.flip(cap.depth, 1)).astype("<f4").tofile(folder / "depth" / str(k))
    if cap.rgb is not None:
        (folder / "rgb").mkdir(parents=True, exist_ok=True)
        (folder / "rgb" / f"{k}.jpg").write_bytes(encode_jpeg(cv2.flip(cap.rgb, 1), cap.jpeg_quality))


def _matrix(H) -> str:
    return "" if H is None else " ".join(f"{v:.9g}" for v in (H / H[2, 2]).ravel())


def _capture_row(split: str, spec, k: int, cap, obj: RenderedObject) -> dict:
    """A capture's ``truth/captures.csv`` row. The colour view's columns (reference shots only;
    empty elsewhere), unmirrored px: ``rgb_homography`` reference px -> colour px,
    ``rgb_to_registered`` colour px -> registered px (3x3, row by row), ``rgb_inside`` the whole
    object in the colour view."""
    return {"split": split, "object": spec.name, "tag_id": spec.tag_id,
            "capture": k, "centre_x": round(cap.centre[0], 2), "centre_y": round(cap.centre[1], 2),
            "rotation_deg": round(cap.rotation, 3), "class": spec.handover_class,
            **_silhouette_truth(cap.mask), "background": cap.background, "tagged": cap.tagged,
            "jpeg_quality": cap.jpeg_quality,
            **capture_setting_truth(obj, cap.homography, cap.rotation, tagged=cap.tagged),
            "rgb_homography": _matrix(cap.rgb_homography), "rgb_to_registered": _matrix(cap.rgb_to_registered),
            "rgb_inside": "" if cap.rgb_inside is None else cap.rgb_inside}


# ----------------------------------------------------------------------------- the study
def study_description(config: SynthConfig, name: str, sessions: list[str]) -> dict:
    return {
        "name": name, "kind": "synthetic", "seed": config.seed, "fingerprint": config.fingerprint(),
        "camera": {"model": "synthetic Kinect v2", "colour": list(config.frame_size), "depth": [512, 424],
                   "mirrored": True, "fps": 30},
        "tag_family": thesis.TAG_FAMILY,
        "objects": {s.tag_id: s.name for s in TRAINING},
        "test_objects": {s.tag_id: [s.name, s.handover_class] for s in TEST},
        "sessions": sessions,
        "generator": asdict(config),
    }


def generate_study(config: SynthConfig, out: str | Path, *, name: str = "synthetic",
                   workers: int | None = None, progress: bool = True, real_objects: Path | None = None,
                   scheduler: str | None = None) -> Path:
    """Write a complete synthetic study into ``out``; returns ``out``.

    ``out`` must be new, empty, or a twin this function wrote before (it holds the
    :data:`TWIN_MARKER` file), which is replaced: a folder of anything else is never deleted.
    Sessions are rendered in ``workers`` processes (default: every core), or on the workers of
    the Dask cluster at ``scheduler`` (:func:`~handoverlib.engine.map_tasks`; they must
    see ``out``); the files do not depend on either. ``real_objects`` is the objects folder ``objects_source: real`` reads. Logs the
    time and size on disk.

    The twin is written into a new folder beside ``out`` and put in its place only once it is
    whole: an interrupted or failed run (Ctrl-C, a full disk) leaves the previous twin as it was
    and no half-built one. ``out``'s folder is checked for room (:meth:`SynthConfig.estimated_bytes`)
    before any work, and one run at a time writes a twin (a lock beside it). A link to a folder
    is that folder.

    Raises
    ------
    HandoverError
        ``out`` is a file, or a non-empty folder this package did not generate.
    OutputError
        ``out``'s folder cannot be written or has no room for the twin.
    BusyError
        Another run is writing this twin.
    """
    final = twin_target(Path(out))
    check_writable(final.parent, config.estimated_bytes())
    with output_lock(final.parent / f".{final.name}.lock", f"the synthetic study {final}"):
        staged = final.parent / f".{final.name}.{os.getpid()}.new"
        shutil.rmtree(staged, ignore_errors=True)
        try:
            _write_twin(config, staged, name=name, workers=workers, progress=progress, real_objects=real_objects,
                        scheduler=scheduler)
            _replace_folder(staged, final)
        finally:
            shutil.rmtree(staged, ignore_errors=True)
    return final


def twin_target(out: Path) -> Path:
    """Where a twin goes: ``out``, or the folder a link at ``out`` points to; checked to be new,
    empty or a twin (:func:`clear_twin_folder`'s rule) without deleting anything.

    Raises
    ------
    HandoverError
        ``out`` is a file, a dangling link, or a folder this package did not generate.
    """
    if out.is_symlink():
        if not out.is_dir():
            raise HandoverError(f"{out}: a link to {os.readlink(out)}, which is no folder; give a new or empty "
                                "folder for the synthetic study")
        out = out.resolve()
    if out.exists() and not out.is_dir():
        raise HandoverError(f"{out}: a file, not a folder; a synthetic study is written into a new or empty folder")
    if out.is_dir() and not ((out / TWIN_MARKER).is_file() or _is_legacy_twin(out)) and any(out.iterdir()):
        raise HandoverError(f"{out}: refusing to replace a folder handoverlib did not generate (no {TWIN_MARKER}); "
                            "give a new or empty folder")
    return out


def _replace_folder(new: Path, old: Path) -> None:
    """Put folder ``new`` where ``old`` is (renames, the old one removed after)."""
    retired = old.parent / f".{old.name}.{os.getpid()}.old"
    if old.exists():
        os.replace(old, retired)
    os.replace(new, old)
    shutil.rmtree(retired, ignore_errors=True)


def _write_twin(config: SynthConfig, out: Path, *, name: str, workers: int | None, progress: bool,
                real_objects: Path | None, scheduler: str | None) -> Path:
    """:func:`generate_study`'s work: the twin written into the new folder ``out``."""
    start = time.perf_counter()
    clear_twin_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / TWIN_MARKER).write_text("a synthetic study written by handoverlib.synth.generate_study; "
                                   "regenerating replaces this folder\n")
    objects = reference_objects(config, real_objects)
    with TagDetector() as detector:
        write_object_library(out / "objects", {s.tag_id: (objects[s.tag_id].image, objects[s.tag_id].mask)
                                               for s in TRAINING}, detector)
        if config.rig().tagged_test_captures:
            write_object_library(out / TEST_OBJECTS, {s.tag_id: (objects[s.tag_id].image, objects[s.tag_id].mask)
                                                      for s in TEST}, detector)
    rng = np.random.default_rng([config.seed, 0])
    participants = make_participants(config.participants, rng)
    pairs = make_sessions(config.participants, config.sessions_per_giver, rng)
    tasks = [SessionTask(i, g, r) for i, (g, r) in enumerate(pairs)]
    workers = workers or os.cpu_count() or 1
    frames, handovers = [], []
    args = (config, objects, participants, out)
    bar = tqdm(total=len(tasks), desc="synth sessions", unit="session", disable=not progress)
    for f, h in map_tasks(render_session, tasks, _init_worker, args, workers=workers, scheduler=scheduler,
                          ordered=True):
        frames += f
        handovers += h
        bar.update()
    bar.close()
    capture_rows = write_captures(out, objects, config)
    _write_csv(out / "truth" / "frames.csv", frames)
    _write_csv(out / "truth" / "handovers.csv", handovers)
    _write_csv(out / "truth" / "captures.csv", capture_rows)
    _write_csv(out / "truth" / "objects.csv", [
        {"tag_id": s.tag_id, "object": s.name, "class": s.handover_class, "behaviour": s.behaviour,
         "training": s.training, "glass": any(p.material == "glass" for p in s.parts),
         "source": "real" if config.objects_source == "real" and s.training else "modelled"} for s in TRAINING + TEST])
    _write_csv(out / "truth" / "participants.csv", [
        {"participant": f"p{p.pid:02d}", "skin_y": p.skin_ycrcb[0], "skin_cr": p.skin_ycrcb[1], "skin_cb": p.skin_ycrcb[2],
         "in_thesis_skin_range": p.in_thesis_skin_range, "hand_scale": round(p.hand_scale, 3),
         "left_handed": p.left_handed, "rotation_bias_deg": round(p.rotation_bias, 3)} for p in participants])
    (out / "study.yaml").write_text(yaml.safe_dump(
        study_description(config, name, [session_name(t.index, t.giver, t.receiver) for t in tasks]), sort_keys=False))
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    elapsed = time.perf_counter() - start
    log.info("synthetic study %s: %d frames in %d sessions, %d RGB-D captures, %.1f MB, %.1f s on %d process(es)",
             out, len(frames), len(tasks), len(capture_rows), size / 1e6, elapsed, workers)
    return out


#: The file that marks a folder as a generated twin (the only kind of folder generate_study replaces).
TWIN_MARKER = ".handoverlib-twin"


def clear_twin_folder(out: Path) -> None:
    """Empty ``out`` for a new twin: only a folder holding :data:`TWIN_MARKER`, or an empty one."""
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir() or out.is_symlink():
        raise HandoverError(f"{out}: not a folder; a synthetic study is written into a new or empty folder")
    if (out / TWIN_MARKER).is_file() or _is_legacy_twin(out):
        shutil.rmtree(out)
    elif any(out.iterdir()):
        raise HandoverError(f"{out}: refusing to replace a folder handoverlib did not generate (no {TWIN_MARKER}); "
                            "give a new or empty folder")


def _is_legacy_twin(out: Path) -> bool:
    """A twin written before the marker existed: its ``study.yaml`` says so (kind, generator settings)."""
    try:
        description = read_yaml_mapping(out / "study.yaml", HandoverError)
    except HandoverError:
        return False
    return description.get("kind") == "synthetic" and "generator" in description


def ensure_study(config: SynthConfig, out: str | Path, **kwargs) -> Path:
    """The study at ``out``, generated when it is missing or was made with other settings."""
    out = Path(out)
    description = out / "study.yaml"
    if description.is_file():
        try:
            existing = read_yaml_mapping(description, HandoverError)
        except HandoverError as exc:
            log.warning("%s; regenerating the twin", exc)
            existing = {}
        if existing.get("fingerprint") == config.fingerprint():
            log.info("synthetic study %s is up to date", out)
            return out
        log.info("synthetic study %s was made with other settings: regenerating", out)
    return generate_study(config, out, **kwargs)
