"""A study checked the way extraction will read it, every problem at once.

:func:`check_study` reads ``study.yaml``, the reference objects, every session and every capture
as the pipeline does, and returns one :class:`StudyProblem` per thing wrong: the file (and the
line, frame or key), what is wrong and how to fix it. ``handover study check`` prints them;
:func:`~handoverlib.study.extraction.extract_study` runs the same checks first and stops on any,
so a hand-made study's mistake is named before a long run, not deep inside it. Frame contents
are checked by their headers (size, type) and, with ``sample_frames``, a few frames of each
session are searched for tags no object carries.
"""
from __future__ import annotations

import stat
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handoverlib import config
from handoverlib.errors import HandoverError
from handoverlib.frames.objects import parse_objects_line
from handoverlib.imageio import decode_image, image_size, read_bounded
from handoverlib.study.layout import depth_of, same_person
from handoverlib.study.rosbag import bag_frame_names, find_bag
from handoverlib.study.sources import IMAGE_SUFFIXES, VIDEO_SUFFIXES, read_frames

DEPTH_BYTES = 424 * 512 * 4            # a raw Kinect v2 depth frame: 512x424 float32
REGISTERED_SIZE = (512, 424)           # width, height of a registered colour capture
HEADER_BYTES = 1 << 20                 # enough of an image file to read its size (an EXIF block included)


@dataclass(frozen=True)
class StudyProblem:
    """One thing wrong with a study.

    Attributes
    ----------
    path : str
        The file or folder, relative to the study's root.
    where : str
        The line, key, frame or object within it ("" for the whole file).
    what : str
        What is wrong.
    fix : str
        How to fix it.
    blocking : bool
        Extraction cannot run right with it (a study-wide fault); the others (a frame that is not
        an image, a session without frames, a capture's fault) become the named rejections of
        those frames, or do not concern extraction.
    """

    path: str
    where: str
    what: str
    fix: str
    blocking: bool = True

    def __str__(self) -> str:
        where = f" ({self.where})" if self.where else ""
        return f"{self.path}{where}: {self.what}. Fix: {self.fix}"


class _Found:
    """The problems of one check, with the study's root to name files relative to."""

    def __init__(self, root: Path):
        self.root, self.problems = root, []

    def add(self, path: Path, where: str, what: str, fix: str, blocking: bool = True) -> None:
        try:
            shown = str(Path(path).relative_to(self.root)) or "."
        except ValueError:
            shown = str(path)
        self.problems.append(StudyProblem(shown, where, what, fix, blocking))


def check_study(root: str | Path, *, sample_frames: int = 3, detector=None, captures: bool = True
                ) -> list[StudyProblem]:
    """Every problem of the study at ``root``, in the order extraction meets them (empty: none).

    Parameters
    ----------
    root : path-like
        The study folder.
    sample_frames : int
        Frames of each session searched for tags no object carries (0: none; a frame with such a
        tag is an ``unknown-tag`` rejection in extraction anyway).
    detector : TagDetector, optional
        The caller's detector for those frames (one is made when needed).
    captures : bool
        Check the RGB-D captures too (the classification's input; extraction leaves them out).
    """
    root = Path(root)
    found = _Found(root)
    if not root.is_dir():
        found.add(root, "", "not a folder", "give the study's folder (handover study init DIR makes one)")
        return found.problems
    description = _check_description(root, found)
    names = _object_names(description, root, found)
    tags = _check_objects(root, names, found)
    sessions = _check_sessions(root, found)
    if sample_frames and sessions and tags:
        _check_frame_tags(root, sessions, tags, sample_frames, detector, found)
    tests = _test_object_names(description, root, found)
    if captures:
        _check_captures(root, "captures", set(names.values()), found)
        _check_captures(root, "test-captures", tests, found)
    return found.problems


# ----------------------------------------------------------------------------- study.yaml
def _check_description(root: Path, found: _Found) -> dict:
    path = root / "study.yaml"
    if not path.exists():
        found.add(path, "", "missing", "write study.yaml with the study's objects (handover study init writes one)")
        return {}
    try:
        return config.read_yaml_mapping(path, HandoverError)
    except HandoverError as exc:
        found.add(path, "", str(exc).replace(f"{path}: ", ""), "make it a YAML mapping (keys: name, objects, "
                  "test_objects)")
        return {}


def _object_names(description: dict, root: Path, found: _Found) -> dict[int, str]:
    path, listed = root / "study.yaml", description.get("objects")
    if listed is None:
        if description:
            found.add(path, "objects", "no objects listed", "add objects: {<tag id>: <name>} for every tagged object")
        return {}
    if not isinstance(listed, dict) or not listed:
        found.add(path, "objects", f"must map tag ids to names, not {type(listed).__name__}",
                  "write objects: {2: hammer, 3: pen}")
        return {}
    names = {}
    for key, name in listed.items():
        tag = key if isinstance(key, int) and not isinstance(key, bool) else \
            int(key) if isinstance(key, str) and key.strip().isdigit() else None
        if tag is None or tag < 0:
            found.add(path, f"objects: {config.excerpt(key)}", "a tag id must be a whole number >= 0",
                      "use the tag36h11 id printed on the object's tag")
        elif name is None or not str(name).strip():
            found.add(path, f"objects: {key}", "the object has no name", "name the object")
        else:
            names[tag] = str(name)
    duplicates = sorted({n for n in names.values() if list(names.values()).count(n) > 1})
    for name in duplicates:
        found.add(path, "objects", f"the name {config.excerpt(name)} is given to two tags", "give each object its own name")
    return names


def _test_object_names(description: dict, root: Path, found: _Found) -> set[str]:
    """The test objects' names (the classification's, not extraction's: their problems do not block it)."""
    path, listed = root / "study.yaml", description.get("test_objects") or {}
    if not isinstance(listed, dict):
        found.add(path, "test_objects", "must map ids to [name, class]", "write test_objects: {100: [spoon, A]}",
                  blocking=False)
        return set()
    names = set()
    for key, entry in listed.items():
        if not (isinstance(entry, (list, tuple)) and len(entry) == 2
                and all(isinstance(v, (str, int)) and not isinstance(v, bool) for v in entry)):
            found.add(path, f"test_objects: {config.excerpt(key)}", f"must be [name, class], not {config.excerpt(entry)}",
                      "write the object's name and its class label, e.g. [spoon, A]", blocking=False)
        else:
            names.add(str(entry[0]))
    return names


# ----------------------------------------------------------------------------- reference objects
def _check_objects(root: Path, names: dict[int, str], found: _Found) -> set[int]:
    db = root / "objects" / "objects.db"
    if not db.is_file():
        found.add(db, "", "missing", "make the reference objects (an image, a mask and an objects.db line each)")
        return set()
    try:
        lines = read_bounded(db, 1 << 20, error=HandoverError).decode("utf-8-sig").splitlines()
    except (HandoverError, UnicodeDecodeError) as exc:
        found.add(db, "", f"not readable as text ({exc})", "write it as UTF-8 text, one object a line")
        return set()
    tags = set()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = parse_objects_line(line, where=f"line {number}")
        except HandoverError as exc:
            found.add(db, f"line {number}", str(exc).replace(f"line {number}: ", ""),
                      "write: <image> <tag id> <4 corners (x,y)> <tag centre (x,y)> <object centre (x,y)>")
            continue
        if record.tag_id in tags:
            found.add(db, f"line {number}", f"tag {record.tag_id} is listed twice", "keep one line per tag")
        tags.add(record.tag_id)
        _check_reference_images(db, number, record, found)
    for tag in sorted(set(names) - tags):
        found.add(db, f"tag {tag}", f"study.yaml lists object {config.excerpt(names[tag])} but objects.db has no line for it",
                  "add its reference object, or remove it from study.yaml")
    for tag in sorted(tags - set(names)):
        if names:
            found.add(root / "study.yaml", f"objects: {tag}", "objects.db has this tag but study.yaml does not name it",
                      f"add {tag}: <name> to study.yaml's objects", blocking=False)
    return tags


def _check_reference_images(db: Path, number: int, record, found: _Found) -> None:
    name = Path(record.path.replace("\\", "/")).name
    image_path = db.parent / name
    mask_path = db.parent / f"{Path(name).stem}_mask{Path(name).suffix}"
    shapes = []
    for path, kind in ((image_path, "reference image"), (mask_path, "mask")):
        if not path.is_file():
            found.add(path, f"objects.db line {number}", f"the {kind} of tag {record.tag_id} is missing",
                      f"put the {kind} there ({name} and its mask {mask_path.name})")
            continue
        try:
            shapes.append(decode_image(read_bounded(path), name=str(path), grayscale=kind == "mask").shape[:2])
        except HandoverError as exc:
            found.add(path, f"objects.db line {number}", f"the {kind} cannot be read ({exc})",
                      f"save the {kind} again as a JPEG or PNG")
    if len(shapes) == 2 and shapes[0] != shapes[1]:
        found.add(mask_path, f"tag {record.tag_id}", f"the mask is {shapes[1][1]}x{shapes[1][0]} px, its image "
                  f"{shapes[0][1]}x{shapes[0][0]}", "make the mask from the reference image itself (same size)")


# ----------------------------------------------------------------------------- sessions
def _session_frames(folder: Path) -> tuple[str, list[Path] | Path | None]:
    """What a session's frames are: ("images", files), ("video", file), ("bag", bag) or ("none", None)."""
    rgb = folder / "rgb"
    if rgb.is_dir():
        return "images", sorted(p for p in rgb.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    bag = find_bag(folder)
    if bag is not None:
        return "bag", bag
    videos = sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES)
    return ("video", videos[0]) if videos else ("none", None)


def _check_sessions(root: Path, found: _Found) -> list[tuple[Path, Path]]:
    recordings = root / "recordings"
    sessions = sorted(p for p in recordings.iterdir() if p.is_dir()) if recordings.is_dir() else []
    if not sessions:
        found.add(recordings, "", "no session", "put each recording in recordings/<session>/ (rgb/*.jpg, a video "
                  "or a ROS bag, and session.yaml)")
    sources = []
    for folder in sessions:
        _check_session_yaml(folder, found)
        kind, frames = _session_frames(folder)
        if kind == "none" or (kind == "images" and not frames):
            found.add(folder, "", "no frames", "put the colour frames in rgb/ (JPEG or PNG), or a video or ROS bag",
                      blocking=False)
        elif kind == "images":
            _check_frame_sizes(frames, found)
            sources.append((folder, folder / "rgb"))
        elif kind == "bag":
            try:
                if not bag_frame_names(frames):
                    found.add(frames, "", "the bag's colour topic has no message", "record the colour topic")
                else:
                    sources.append((folder, frames))
            except HandoverError as exc:
                found.add(frames, "", str(exc).replace(f"{frames}: ", ""),
                          "name the colour topic in session.yaml (colour_topic: ...)")
        else:
            sources.append((folder, frames))
    return sources


def _check_session_yaml(folder: Path, found: _Found) -> None:
    path = folder / "session.yaml"
    if not path.exists():
        found.add(path, "", "missing", "write session.yaml with the session's giver and receiver")
        return
    try:
        meta = config.read_yaml_mapping(path, HandoverError)
    except HandoverError as exc:
        found.add(path, "", str(exc).replace(f"{path}: ", ""), "make it a YAML mapping: giver: p01, receiver: p02")
        return
    for key in ("giver", "receiver"):
        value = meta.get(key)
        if not isinstance(value, (str, int)) or isinstance(value, bool) or not str(value).strip():
            found.add(path, key, f"no {key} named", f"write {key}: <participant id>")
    if "mirrored" in meta and not isinstance(meta["mirrored"], bool):
        found.add(path, "mirrored", f"must be true or false, not {config.excerpt(meta['mirrored'])}",
                  "write mirrored: true for frames stored mirrored (the Kinect's), false for a camera's own")
    if meta.get("giver") is not None and meta.get("receiver") is not None \
            and same_person(meta["giver"], meta["receiver"]):
        found.add(path, "giver, receiver", f"the giver and the receiver are the same person ({config.excerpt(meta['giver'])} and "
                  f"{config.excerpt(meta['receiver'])}): a handover has two people, and the receiver's skin is told from the giver's",
                  "name the two people of the handover")


def _check_frame_sizes(frames: list[Path], found: _Found) -> None:
    sizes: dict[tuple[int, int], list[Path]] = {}
    for frame in frames:
        try:
            size = _header_size(frame)
        except OSError as exc:
            found.add(frame, "", f"cannot be read ({exc.strerror or exc})", "replace or remove the frame",
                      blocking=False)
            continue
        if size is None:
            found.add(frame, "", "not an image (no JPEG, PNG or BMP header)", "replace or remove the frame",
                      blocking=False)
            continue
        sizes.setdefault(size, []).append(frame)
    if len(sizes) > 1:
        usual = max(sizes, key=lambda s: len(sizes[s]))
        for size, odd in sizes.items():
            if size != usual:
                found.add(odd[0].parent, f"{len(odd)} frames, first {odd[0].name}",
                          f"frames of {size[0]}x{size[1]} px among {len(sizes[usual])} of {usual[0]}x{usual[1]}",
                          "record a session at one resolution (split it into two sessions)", blocking=False)


def _header_size(path: Path) -> tuple[int, int] | None:
    """``(width, height)`` from an image file's header; only a regular file is opened (a FIFO or a
    device would block or never end: an ``OSError``)."""
    if not stat.S_ISREG(path.stat().st_mode):
        raise OSError(f"not a regular file: {path.name}")
    with path.open("rb") as f:
        return image_size(f.read(HEADER_BYTES))


def _sample(names: list[str], n: int) -> list[str]:
    return [names[i] for i in sorted(set(np.linspace(0, len(names) - 1, min(n, len(names))).astype(int)))]


def _check_frame_tags(root: Path, sessions: list[tuple[Path, Path]], tags: set[int], n: int, detector,
                      found: _Found) -> None:
    from handoverlib.frames.tags import Roi, TagDetector, detect_in_roi

    own = detector is None
    detector = detector or TagDetector()
    try:
        for folder, source in sessions:
            if source.is_dir():
                names = _sample(sorted(p.name for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), n)
            elif source.suffix.lower() in VIDEO_SUFFIXES:
                names = [f"{i:05d}" for i in range(n)]
            else:
                names = _sample(bag_frame_names(source), n)
            for name, frame in _frames(source, names):
                try:
                    detections = [] if isinstance(frame, Exception) else detect_in_roi(detector, frame, Roi())
                except ValueError:          # a frame too small for the ROI: its size is a problem of its own
                    detections = []
                for detection in detections:
                    if detection.tag_id not in tags:
                        found.add(folder, f"frame {name}", f"tag {detection.tag_id} is seen, and no object carries it",
                                  f"add tag {detection.tag_id}'s object to objects.db and study.yaml, or cover the tag",
                                  blocking=False)
    finally:
        if own:
            detector.close()


def _frames(source: Path, names: list[str]) -> Iterator:
    try:
        yield from read_frames(source, names)
    except HandoverError:
        return


# ----------------------------------------------------------------------------- captures
def _check_captures(root: Path, part: str, objects: set[str], found: _Found) -> None:
    folder = root / part
    if not folder.is_dir():
        return

    def add(*problem) -> None:                     # the classification's input: not extraction's
        found.add(*problem, blocking=False)

    for obj in sorted(p for p in folder.iterdir() if p.is_dir()):
        name = obj.name.replace("-", " ")
        if objects and name not in objects:
            listed = "objects" if part == "captures" else "test_objects"
            add(obj, "", f"no object {config.excerpt(name)} in study.yaml's {listed}",
                      f"name the folder after an object of {listed} (spaces as '-')")
        colours = sorted((obj / "registered").glob("*.jpg"))
        if not colours:
            add(obj, "", "no capture (registered/<n>.jpg)", "add the registered colour captures and their depth")
        for colour in colours:
            depth = depth_of(colour)
            if not depth.is_file():
                add(colour, "", f"no depth file depth/{colour.stem}", "copy the capture's raw depth beside it")
            elif depth.stat().st_size != DEPTH_BYTES:
                add(depth, "", f"{depth.stat().st_size} bytes, expected {DEPTH_BYTES} (512x424 float32)",
                          "write the raw Kinect v2 depth frame, little-endian float32, no header")
            try:
                size = _header_size(colour)
            except OSError:
                size = None
            if size != REGISTERED_SIZE:
                add(colour, "", f"{'not an image' if size is None else f'{size[0]}x{size[1]} px'}, expected "
                          "512x424 (colour registered onto the depth frame)", "save the registered colour image")
