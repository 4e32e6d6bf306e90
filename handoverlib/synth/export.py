"""The twin's study as a lab would have it: the starting point of the user guide's worked example.

:func:`export_as_user` writes what a lab has after recording, before it has made a single
reference object (issue 36, the worked example)::

    study.yaml                              name, objects (tag id -> name), test_objects: {}
    objects/                                empty: `handover objects add` fills it
    recordings/<session>/session.yaml       giver, receiver (a bag's: mirrored: true too)
    recordings/<session>/rgb/*.jpg          every session but one, as JPEG folders
    recordings/<bag session>/<name>.bag     that one as a ROS bag (ROS 1; ROS 2: a folder)
    captures/<object>/registered/<n>.jpg, depth/<n>           the training captures
    reference-shots/<object>/rgb/0.jpg, registered/0.jpg, depth/0   the shot to cut its reference from
    manifest.json                           each object's name, tag id and shot (export_manifest)

and nothing of the twin's truth: no ``truth/``, no reference objects, no test captures, no
fingerprint or generator settings. Every image is the twin's file, byte for byte, so the study
extracts as its twin does once its objects are made.

The bag holds the session's frames as ``sensor_msgs/CompressedImage`` messages on
:data:`BAG_TOPIC`, the JPEG bytes as the Kinect stored them (mirrored): its ``session.yaml`` says
``mirrored: true``, since a bag is otherwise taken as a ROS driver gives it, unmirrored. A frame
is named by its timestamp (:data:`BAG_START_NS` plus the frame's index at :data:`BAG_FPS`); the
manifest's ``bag.frames`` maps each name to the twin's frame file, which is how a test compares
the export's samples with the twin's.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import yaml

from handoverlib.errors import HandoverError
from handoverlib.files import write_bytes_atomically, write_text_atomically
from handoverlib.study.layout import Study
from handoverlib.study.rosbag import frame_name
from handoverlib.synth.study import REFERENCE_SHOTS

log = logging.getLogger(__name__)

#: The bag's colour topic (iai_kinect2's full-resolution colour, JPEG-compressed).
BAG_TOPIC = "/kinect2/hd/image_color/compressed"
#: The first frame's timestamp in the bag, ns since the epoch (2017-07-14 02:40 UTC).
BAG_START_NS = 1_500_000_000 * 10**9
BAG_FPS = 30
#: The export's manifest, in its root.
MANIFEST = "manifest.json"

STUDY_YAML = """\
# {name}: the study as recorded (exported from the twin {twin}).
name: {name}

# Every tagged object handed over in the recordings: its AprilTag id (tag36h11) -> its name.
# Each needs a reference object in objects/ (handover objects add, from reference-shots/).
{objects}

# No test objects photographed.
test_objects: {{}}
"""

SESSION_YAML = """\
# {session}: who gives and who receives.
giver: {giver}
receiver: {receiver}
"""

BAG_SESSION_YAML = SESSION_YAML + """\
# The bag's frames are JPEGs as the Kinect stores them, mirrored (a bag is otherwise read unmirrored).
mirrored: true
"""


@dataclass(frozen=True)
class ExportedObject:
    """A training object of an exported study and the shot its reference is to be cut from.

    Attributes
    ----------
    tag_id : int
    name : str
    capture : str
        The shot as ``handover objects add`` takes it, ``<folder>/<n>`` relative to the export's
        root (``reference-shots/hammer/0``: ``rgb/0.jpg``, ``registered/0.jpg``, ``depth/0``).
    """

    tag_id: int
    name: str
    capture: str


@dataclass(frozen=True)
class ExportedStudy:
    """What :func:`export_as_user` wrote.

    Attributes
    ----------
    root : Path
        The exported study.
    objects : tuple of ExportedObject
        Every training object, by tag id.
    bag : Path
        The bag session's bag (a ``.bag`` file, or a ROS 2 bag folder).
    bag_frames : dict of str to str
        Each bag frame's name (its timestamp) -> the twin's frame file it holds.
    """

    root: Path
    objects: tuple[ExportedObject, ...]
    bag: Path
    bag_frames: dict[str, str] = field(repr=False)

    @property
    def manifest(self) -> Path:
        return self.root / MANIFEST


def export_as_user(study_root: str | Path, dest: str | Path, *, bag_session: int = 0,
                   ros: Literal[1, 2] = 1, name: str | None = None) -> ExportedStudy:
    """Write the twin at ``study_root`` into ``dest`` as a lab would have it (the module's layout).

    Parameters
    ----------
    study_root : path-like
        A twin written by :func:`~handoverlib.synth.study.generate_study` (generator 12 or later:
        it has the reference shots).
    dest : path-like
        A new or empty folder.
    bag_session : int
        The session written as a ROS bag, an index into the twin's sessions in name order; the
        others are JPEG folders.
    ros : {1, 2}
        The bag's ROS version: a ROS 1 ``<session>.bag`` file, or a ROS 2 bag folder
        ``<session>/`` (``metadata.yaml`` and the sqlite3 database).
    name : str, optional
        The exported study's name (default: the twin's, with ``-as-recorded``).

    Returns
    -------
    ExportedStudy

    Raises
    ------
    HandoverError
        ``dest`` holds files; ``study_root`` is not a twin with reference shots; ``bag_session``
        is not one of its sessions.
    """
    twin = Study.open(study_root)
    dest = Path(dest)
    if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
        raise HandoverError(f"{dest}: already exists and is not an empty folder; give a new one")
    names = twin.object_names
    shots = twin.root / REFERENCE_SHOTS
    missing = [n for n in names.values() if not (shots / _folder(n) / "rgb" / "0.jpg").is_file()]
    if missing:
        raise HandoverError(f"{twin.root}: no reference shot of {', '.join(missing)} in {REFERENCE_SHOTS}/ "
                            "(a twin of generator 12 or later has them: regenerate it)")
    sessions = twin.sessions
    if not 0 <= bag_session < len(sessions):
        raise HandoverError(f"bag_session {bag_session}: the twin has sessions 0 to {len(sessions) - 1}")
    if ros not in (1, 2):
        raise HandoverError(f"ros {ros!r}: a bag is ROS 1 or ROS 2")
    name = name or f"{twin.name}-as-recorded"
    (dest / "objects").mkdir(parents=True, exist_ok=True)
    bag, bag_frames = None, {}
    for index, session in enumerate(sessions):
        folder = dest / "recordings" / session.name
        text = dict(session=session.name, giver=session.giver, receiver=session.receiver)
        if index == bag_session:
            folder.mkdir(parents=True, exist_ok=True)
            bag = folder / f"{session.name}.bag" if ros == 1 else folder / session.name
            bag_frames = write_frames_bag(bag, session.frames(), ros=ros)
            write_text_atomically(folder / "session.yaml", BAG_SESSION_YAML.format(**text))
        else:
            for frame in session.frames():
                _copy(frame, folder / "rgb" / frame.name)
            write_text_atomically(folder / "session.yaml", SESSION_YAML.format(**text))
    for obj, pairs in twin.captures("train").items():
        for colour, depth in pairs:
            _copy(colour, dest / "captures" / _folder(obj) / "registered" / colour.name)
            _copy(depth, dest / "captures" / _folder(obj) / "depth" / depth.name)
    objects = []
    for tag_id, obj in sorted(names.items()):
        for part, file in (("rgb", "0.jpg"), ("registered", "0.jpg"), ("depth", "0")):
            _copy(shots / _folder(obj) / part / file, dest / REFERENCE_SHOTS / _folder(obj) / part / file)
        objects.append(ExportedObject(tag_id, obj, f"{REFERENCE_SHOTS}/{_folder(obj)}/0"))
    listed = yaml.safe_dump({"objects": dict(sorted(names.items()))}, sort_keys=False).strip()
    write_text_atomically(dest / "study.yaml", STUDY_YAML.format(name=name, twin=twin.name, objects=listed))
    exported = ExportedStudy(dest, tuple(objects), bag, bag_frames)
    write_text_atomically(exported.manifest, json.dumps(export_manifest(exported, twin, sessions[bag_session].name,
                                                                        ros), indent=1) + "\n")
    log.info("%s: the twin %s as recorded, %d sessions (%s as a ROS %d bag), %d objects to make",
             dest, twin.root, len(sessions), sessions[bag_session].name, ros, len(objects))
    return exported


def export_manifest(exported: ExportedStudy, twin: Study, session: str, ros: int) -> dict:
    """The manifest's content: ``objects`` (tag id, name, the shot ``capture`` as ``handover
    objects add`` takes it, relative to the export), ``bag`` (its session, path, ROS version, topic
    and ``frames``: timestamp name -> the twin's frame file) and ``twin`` (the folder exported)."""
    return {"study": exported.root.name, "twin": str(twin.root.resolve()),
            "objects": [{"tag_id": o.tag_id, "name": o.name, "capture": o.capture} for o in exported.objects],
            "bag": {"session": session, "path": exported.bag.relative_to(exported.root).as_posix(), "ros": ros,
                    "topic": BAG_TOPIC, "frames": exported.bag_frames}}


def write_frames_bag(path: Path, frames: list[Path], *, ros: Literal[1, 2] = 1, topic: str = BAG_TOPIC,
                     start_ns: int = BAG_START_NS, fps: int = BAG_FPS) -> dict[str, str]:
    """A ROS bag at ``path`` (ROS 1: a ``.bag`` file; ROS 2: a folder, which must not exist)
    holding ``frames`` (JPEG files) in order as ``sensor_msgs/msg/CompressedImage`` messages on
    ``topic``, their bytes unchanged, stamped ``start_ns + i * 1e9 / fps``; returns each frame's
    name in the bag (:func:`~handoverlib.study.rosbag.frame_name`) -> its file's name."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros == 2 else Stores.ROS1_NOETIC)
    msgtype = "sensor_msgs/msg/CompressedImage"
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]  # noqa: N806
    Message = store.types[msgtype]                                                                   # noqa: N806
    if ros == 2:
        from rosbags.rosbag2 import Writer
        writer = Writer(path, version=8)
        serialize = store.serialize_cdr
    else:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
        serialize = store.serialize_ros1
    names = {}
    with writer:
        connection = writer.add_connection(topic, msgtype, typestore=store)
        for i, frame in enumerate(frames):
            stamp = start_ns + round(i * 10**9 / fps)
            time = Time(sec=stamp // 10**9, nanosec=stamp % 10**9)
            header = (Header(stamp=time, frame_id="kinect2_rgb_optical_frame") if ros == 2 else
                      Header(seq=i, stamp=time, frame_id="kinect2_rgb_optical_frame"))
            message = Message(header=header, format="jpeg", data=np.frombuffer(frame.read_bytes(), np.uint8))
            writer.write(connection, stamp, serialize(message, msgtype))
            names[frame_name(stamp)] = frame.name
    return names


def _folder(name: str) -> str:
    """An object's folder name: its name, spaces as ``-`` (the study layout's)."""
    return name.replace(" ", "-")


def _copy(source: Path, target: Path) -> None:
    write_bytes_atomically(target, Path(source).read_bytes())
