"""A session recorded as a ROS bag: ROS 1 (``.bag``) or ROS 2 (a folder with ``metadata.yaml``),
read with the pure-Python ``rosbags`` library (no ROS installation).

The colour frames are the messages of one image topic: the one ``session.yaml`` names
(``colour_topic``), else the only topic of type ``sensor_msgs/msg/CompressedImage`` or
``sensor_msgs/msg/Image``. A frame is named by its message's timestamp (nanoseconds since the
epoch, 19 digits, so names sort in recording order). Compressed messages (JPEG, PNG) are decoded
like files (:func:`~handoverlib.imageio.decode_image`); raw ones are taken in their encoding
(``bgr8``, ``rgb8``, ``mono8``, ``bgra8``, ``rgba8``). Frames are returned as the camera gave them:
mirroring is the caller's (:func:`~handoverlib.study.sources.read_frames`).
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

from handoverlib.config import read_yaml_mapping
from handoverlib.errors import HandoverError, UnreadableImageError
from handoverlib.imageio import decode_image, image_size

COMPRESSED = "sensor_msgs/msg/CompressedImage"
RAW = "sensor_msgs/msg/Image"
IMAGE_TYPES = (COMPRESSED, RAW)

#: Raw image encodings read, and how each becomes BGR.
ENCODINGS = {"bgr8": (3, None), "rgb8": (3, cv2.COLOR_RGB2BGR), "bgra8": (4, cv2.COLOR_BGRA2BGR),
             "rgba8": (4, cv2.COLOR_RGBA2BGR), "mono8": (1, cv2.COLOR_GRAY2BGR)}


class BagError(HandoverError):
    """A bag that cannot be read as a session: not a bag, no image topic, or an ambiguous one."""


def is_bag(path: Path) -> bool:
    """A ROS 1 bag file, or a ROS 2 bag folder (``metadata.yaml`` inside)."""
    path = Path(path)
    return (path.suffix == ".bag" and path.is_file()) or (path.is_dir() and (path / "metadata.yaml").is_file())


def find_bag(folder: Path) -> Path | None:
    """The bag of a session folder: a ``*.bag`` file or a ROS 2 bag folder in it; None if none."""
    folder = Path(folder)
    if not folder.is_dir():
        return None
    found = sorted(p for p in folder.iterdir() if p.name != "rgb" and is_bag(p))
    return found[0] if found else None


def _named_topic(bag: Path) -> str | None:
    """The ``colour_topic`` of the session's ``session.yaml`` (beside the bag), if it names one."""
    path = bag.parent / "session.yaml"
    if not path.is_file():
        return None
    topic = read_yaml_mapping(path, error=BagError).get("colour_topic")
    if topic is not None and not isinstance(topic, str):
        raise BagError(f"{path}: colour_topic must be a topic name (a string), not {topic!r}")
    return topic


def _reader(bag: Path):
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([Path(bag)])
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own errors of many kinds for a bad bag
        raise BagError(f"{bag}: not a readable ROS bag ({type(exc).__name__}: {exc})") from exc
    return reader


def _colour_connections(reader, bag: Path) -> list:
    topic = _named_topic(bag)
    images = {c.topic: c.msgtype for c in reader.connections if c.msgtype in IMAGE_TYPES}
    if topic is not None:
        chosen = [c for c in reader.connections if c.topic == topic]
        if not chosen:
            raise BagError(f"{bag}: no topic {topic!r} (session.yaml's colour_topic); image topics: "
                           f"{', '.join(sorted(images)) or 'none'}")
        if chosen[0].msgtype not in IMAGE_TYPES:
            raise BagError(f"{bag}: topic {topic!r} is {chosen[0].msgtype}, not an image ({' or '.join(IMAGE_TYPES)})")
        return chosen
    if len(images) != 1:
        found = "no image topic" if not images else "several image topics: " + ", ".join(sorted(images))
        raise BagError(f"{bag}: {found}; name the colour one in session.yaml (colour_topic: /camera/color/image_raw)")
    return [c for c in reader.connections if c.topic in images]


def frame_name(timestamp: int) -> str:
    """A frame's name: its timestamp, ns, 19 digits."""
    return f"{int(timestamp):019d}"


def bag_frame_names(bag: Path) -> list[str]:
    """Every colour frame's name (its timestamp), in recording order."""
    reader = _reader(bag)
    try:
        connections = _colour_connections(reader, bag)
        return sorted(frame_name(t) for _, t, _ in reader.messages(connections))
    finally:
        reader.close()


def bag_frame_sizes(bag: Path) -> dict[str, tuple[int, int]]:
    """Each colour frame's (width, height), from its message (a raw image's fields, a compressed
    one's header) without decoding it; a frame whose size cannot be read is left out."""
    reader = _reader(bag)
    sizes = {}
    try:
        for connection, timestamp, data in reader.messages(_colour_connections(reader, bag)):
            try:
                message = reader.deserialize(data, connection.msgtype)
                size = (image_size(bytes(message.data)) if connection.msgtype == COMPRESSED
                        else (int(message.width), int(message.height)))
            except Exception:  # noqa: BLE001 - a message that cannot be read is a rejection when it is read
                continue
            if size is not None:
                sizes[frame_name(timestamp)] = size
    finally:
        reader.close()
    return sizes


def _image(reader, connection, data: bytes, where: str) -> np.ndarray:
    message = reader.deserialize(data, connection.msgtype)
    if connection.msgtype == COMPRESSED:
        return decode_image(bytes(message.data), name=where)
    if message.encoding not in ENCODINGS:
        raise UnreadableImageError(f"{where}: raw image encoding {message.encoding!r} not read "
                                   f"(read: {', '.join(ENCODINGS)})")
    channels, conversion = ENCODINGS[message.encoding]
    rows, cols, step = int(message.height), int(message.width), int(message.step)
    pixels = np.frombuffer(bytes(message.data), np.uint8)
    if rows * step > pixels.size or step < cols * channels:
        raise UnreadableImageError(f"{where}: {pixels.size} bytes for a {cols}x{rows} {message.encoding} image")
    image = pixels[:rows * step].reshape(rows, step)[:, :cols * channels].reshape(rows, cols, channels)
    return np.ascontiguousarray(image) if conversion is None else cv2.cvtColor(image, conversion)


def read_bag_frames(bag: Path, names: Sequence[str] | None = None
                    ) -> Iterator[tuple[str, np.ndarray | UnreadableImageError]]:
    """Yield ``(name, BGR frame)``, or ``(name, error)`` for a message that cannot be decoded,
    in recording order; ``names`` selects frames (None: every one), a name not in the bag is an
    error item."""
    reader = _reader(bag)
    try:
        connections = _colour_connections(reader, bag)
        wanted = None if names is None else set(names)
        window = {}
        if wanted:
            stamps = [int(n) for n in wanted if n.isdigit()]
            window = {"start": min(stamps), "stop": max(stamps) + 1} if stamps else {}
        seen = set()
        for connection, timestamp, data in reader.messages(connections, **window):
            name = frame_name(timestamp)
            if wanted is not None and name not in wanted:
                continue
            seen.add(name)
            try:
                yield name, _image(reader, connection, data, f"{bag} frame {name}")
            except UnreadableImageError as exc:
                yield name, exc
            except Exception as exc:  # noqa: BLE001 - a message rosbags cannot deserialise
                yield name, UnreadableImageError(f"{bag} frame {name}: cannot read the message ({exc})")
        for name in sorted((wanted or set()) - seen):
            yield name, UnreadableImageError(f"{bag}: no frame {name!r}")
    finally:
        reader.close()
