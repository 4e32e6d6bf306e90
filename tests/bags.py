"""Writing ROS bags of frames for the tests (rosbags' writers: no ROS installation)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def write_bag(path: Path, frames: list[tuple[int, bytes | np.ndarray]], *, ros: int = 2,
              topic: str = "/camera/color/image_raw/compressed", extra_topics: tuple[str, ...] = ()) -> Path:
    """A bag at ``path`` (ROS 1: a ``.bag`` file; ROS 2: a folder) holding ``frames`` as
    ``(timestamp ns, JPEG bytes)`` CompressedImage messages, or ``(timestamp, BGR array)`` raw
    ``bgr8`` Image messages; ``extra_topics`` adds other image topics with the same frames."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros == 2 else Stores.ROS1_NOETIC)
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    raw = isinstance(frames[0][1], np.ndarray)
    msgtype = "sensor_msgs/msg/Image" if raw else "sensor_msgs/msg/CompressedImage"
    Message = store.types[msgtype]

    def message(stamp: int, payload):
        header = (Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="camera")
                  if ros == 2 else Header(seq=0, stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9),
                                          frame_id="camera"))
        if raw:
            rows, cols = payload.shape[:2]
            return Message(header=header, height=rows, width=cols, encoding="bgr8", is_bigendian=0,
                           step=cols * 3, data=np.ascontiguousarray(payload).reshape(-1))
        return Message(header=header, format="jpeg", data=np.frombuffer(payload, np.uint8))

    serialize = store.serialize_cdr if ros == 2 else store.serialize_ros1
    if ros == 2:
        from rosbags.rosbag2 import Writer
        writer = Writer(path, version=8)
    else:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    with writer:
        connections = [writer.add_connection(t, msgtype, typestore=store) for t in (topic, *extra_topics)]
        for stamp, payload in frames:
            for connection in connections:
                writer.write(connection, stamp, serialize(message(stamp, payload), msgtype))
    return Path(path)
