"""Where a session's frames come from: a folder of images, a video file or a ROS bag.

Each gives ``(frame name, BGR image or a rejection reason)`` in recording order; a frame that
cannot be read is named with its problem instead of stopping the session.
"""
from __future__ import annotations

import os
import stat
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from handoverlib.errors import HandoverError, UnreadableImageError
from handoverlib.imageio import image_size, read_image
from handoverlib.study.rosbag import bag_frame_names, bag_frame_sizes, find_bag, is_bag, read_bag_frames

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")


def session_source(folder: Path) -> Path:
    """A session's frames: ``rgb/`` when present, else its ROS bag (:mod:`~handoverlib.study.rosbag`),
    else the first video file in the folder."""
    if (folder / "rgb").is_dir():
        return folder / "rgb"
    bag = find_bag(folder)
    if bag is not None:
        return bag
    videos = sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES) if folder.is_dir() else []
    if videos:
        return videos[0]
    return folder / "rgb"          # an empty session: no frames


def frames_mirrored(session_mirrored: bool | None, source: Path, default: bool = True) -> bool:
    """Whether a session's frames are stored mirrored: what its ``session.yaml`` says, else False
    for a ROS bag (a ROS camera driver does not mirror), else ``default`` (the Kinect's frames and
    the twin's are mirrored: :attr:`~handoverlib.study.settings.StudyExtractionConfig.mirrored`)."""
    if session_mirrored is not None:
        return session_mirrored
    return False if is_bag(source) else default


def frame_names(source: Path) -> list[str]:
    """The frame names of a folder or bag source, in order (video frames are numbered when read)."""
    if is_bag(source):
        return bag_frame_names(source)
    if source.is_dir():
        return sorted(p.name for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    return []


def session_frame_size(folder: Path, names: list[str]) -> tuple[int, int] | None:
    """The (width, height) of a folder or ROS-bag session's frames when they are not all of one
    size: the size most of them have (the first frame's among equals), read from their headers (a
    bag's messages); None when every readable frame has the same size (or none can be read), so a
    session of one size keeps its cache key. Frames of another size are then rejected by name
    (``frame-size-differs``)."""
    sizes: dict[str, tuple[int, int]] = {}
    if is_bag(folder):
        wanted = set(names)
        sizes = {name: size for name, size in bag_frame_sizes(folder).items() if name in wanted}
    else:
        for name in names:
            size = _header_size(folder / name)
            if size is not None:
                sizes[name] = size
    counts = Counter(sizes.values())
    if len(counts) < 2:
        return None
    most = max(counts.values())
    return next(size for size in sizes.values() if counts[size] == most)


def _header_size(path: Path) -> tuple[int, int] | None:
    """An image file's (width, height) from its header; None for anything not a regular image file."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return None
        with open(path, "rb") as f:
            head = f.read(1 << 16)
            size = image_size(head)
            if size is None and head[:2] == b"\xff\xd8":        # a large EXIF block before the frame header
                size = image_size(head + f.read(1 << 20))
    except OSError:
        return None
    return size


def read_frames(source: Path, names: list[str] | None = None, *, mirrored: bool = True, flip_view: bool = False
                ) -> Iterator[tuple[str, np.ndarray | UnreadableImageError]]:
    """Yield ``(name, flipped BGR frame)``, or ``(name, error)`` for a frame that cannot be read.

    ``names`` selects frames (None: every frame); a video's frames are named ``"%05d"``, their
    index, a bag's its timestamp. ``flip_view``: a mirrored frame comes as a read-only view
    flipped by its strides instead of a flipped copy (the same pixels; the extraction reads a few
    regions of each frame and so skips copying all of it).
    """
    if is_bag(source):
        for name, frame in read_bag_frames(source, names):
            if isinstance(frame, Exception) or not mirrored:
                yield name, frame
            else:
                yield name, _flipped_view(frame) if flip_view else cv2.flip(frame, 1)
        return
    if source.is_dir() or not source.exists():
        for name in names if names is not None else frame_names(source):
            try:
                frame = read_image(source / name, mirrored=mirrored and not flip_view)
            except UnreadableImageError as exc:
                yield name, exc
                continue
            yield name, _flipped_view(frame) if mirrored and flip_view else frame
        return
    capture = cv2.VideoCapture(str(source))
    if not capture.isOpened():
        raise HandoverError(f"{source}: OpenCV cannot open this video")
    try:
        frames = _every_video_frame(capture, source) if names is None else _video_frames(capture, source, names)
        for name, frame in frames:
            yield name, frame if isinstance(frame, Exception) or not mirrored else cv2.flip(frame, 1)
    finally:
        capture.release()


def _flipped_view(image: np.ndarray) -> np.ndarray:
    view = image[:, ::-1]
    view.setflags(write=False)
    return view


def read_frame(source: Path, name: str, *, mirrored: bool = True) -> np.ndarray:
    """One frame of a source (:func:`read_frames` of that name), flipped when ``mirrored``.

    Raises
    ------
    UnreadableImageError
        The source has no readable frame of that name.
    """
    [(_, frame)] = read_frames(source, [name], mirrored=mirrored)
    if isinstance(frame, Exception):
        raise frame
    return frame


def _every_video_frame(capture: cv2.VideoCapture, source: Path
                       ) -> Iterator[tuple[str, np.ndarray | UnreadableImageError]]:
    """Every frame in order; when the video ends before the frame count its header declares (a
    truncated file), one more item names the missing range (``"NNNNN-MMMMM"``) with that problem.
    (Some containers only estimate the count; the row then says so too.)"""
    declared = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    index = 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        yield f"{index:05d}", frame
        index += 1
    if declared > index:
        yield f"{index:05d}-{declared - 1:05d}", UnreadableImageError(
            f"{source}: the video ends after {index} of the {declared} frames its header declares "
            f"({declared - index} missing: truncated, or a container that only estimates its frame count)")


def _video_frames(capture: cv2.VideoCapture, source: Path, names: list[str]
                  ) -> Iterator[tuple[str, np.ndarray | UnreadableImageError]]:
    """The named frames of a video (names ``"%05d"``), each read after a seek."""
    for name in names:
        ok, frame = False, None
        if name.isdigit():
            capture.set(cv2.CAP_PROP_POS_FRAMES, int(name))
            ok, frame = capture.read()
        yield name, frame if ok else UnreadableImageError(f"{source}: no frame {name!r}")
