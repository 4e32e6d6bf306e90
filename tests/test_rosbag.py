"""A session recorded as a ROS bag (ROS 1 or ROS 2, compressed or raw images) is read like a folder
of JPEG frames: the same frames, named by their timestamps, and the same extraction."""
from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml

from bags import write_bag
from handoverlib.study.extraction import extract_study
from handoverlib.study.rosbag import BagError, bag_frame_names, frame_name, read_bag_frames
from handoverlib.study.sources import read_frames, session_source

START = 1_700_000_000_000_000_000          # ns
PERIOD = 33_333_333                        # 30 frames/s


def _study_with(ci_study, root: Path, bag: int | None, raw: bool = False) -> Path:
    """Two sessions of the ci twin; the first one's frames named by timestamps, as JPEG files
    (``bag=None``) or as a ROS ``bag`` (1 or 2) of their JPEG bytes, stored mirrored as the twin's
    (``session.yaml`` says so), or with ``raw`` of the decoded frames as a camera gives them
    (unmirrored, ``bgr8``: a bag's default)."""
    root.mkdir(parents=True)
    shutil.copy(ci_study.root / "study.yaml", root / "study.yaml")
    shutil.copytree(ci_study.root / "objects", root / "objects")
    first, second = ci_study.sessions[:2]
    shutil.copytree(second.folder, root / "recordings" / second.name)
    target = root / "recordings" / first.name
    target.mkdir(parents=True)
    meta = yaml.safe_load((first.folder / "session.yaml").read_text())
    meta.pop("mirrored", None)
    if bag is not None and not raw:
        meta["mirrored"] = True                      # the twin's JPEG bytes, as the Kinect stored them
    (target / "session.yaml").write_text(yaml.safe_dump(meta))
    frames = [(START + i * PERIOD, p.read_bytes()) for i, p in enumerate(sorted((first.folder / "rgb").glob("*.jpg")))]
    if raw:
        frames = [(stamp, cv2.flip(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), 1))
                  for stamp, data in frames]
    if bag is None:
        (target / "rgb").mkdir()
        for stamp, data in frames:
            (target / "rgb" / f"{frame_name(stamp)}.jpg").write_bytes(data)
    else:
        write_bag(target / ("recording.bag" if bag == 1 else "recording"), frames, ros=bag)
    return root


def _tables(result) -> tuple[pd.DataFrame, pd.DataFrame]:
    def named(table):
        return table.assign(frame=table["frame"].astype(str).str.removesuffix(".jpg")).reset_index(drop=True)
    return named(result.samples), named(result.rejections)


@pytest.fixture(scope="module")
def jpeg_extraction(ci_study, tmp_path_factory):
    root = _study_with(ci_study, tmp_path_factory.mktemp("jpeg") / "study", None)
    return _tables(extract_study(root, root.parent / "out", workers=2, progress=False))


@pytest.mark.parametrize("ros, raw", [(1, False), (2, False), (2, True)])
def test_a_bag_session_and_its_jpeg_twin_give_equal_samples_and_rejections(ci_study, tmp_path, jpeg_extraction,
                                                                           ros, raw):
    root = _study_with(ci_study, tmp_path / "study", ros, raw)
    samples, rejections = _tables(extract_study(root, tmp_path / "out", workers=2, progress=False))
    assert len(jpeg_extraction[0]) > 0
    bag_session = ci_study.sessions[0].name
    assert (samples["session"] == bag_session).any()
    pd.testing.assert_frame_equal(samples, jpeg_extraction[0])
    pd.testing.assert_frame_equal(rejections, jpeg_extraction[1])


def test_frames_come_in_recording_order_named_by_their_timestamps(ci_study, tmp_path):
    root = _study_with(ci_study, tmp_path / "study", 2)
    source = session_source(root / "recordings" / ci_study.sessions[0].name)
    names = bag_frame_names(source)
    assert names == sorted(names) and names[0] == frame_name(START) and len(names[0]) == 19
    first = sorted((ci_study.sessions[0].folder / "rgb").glob("*.jpg"))[0]
    (name, frame), = read_frames(source, [names[0]])
    np.testing.assert_array_equal(frame, cv2.flip(cv2.imread(str(first)), 1))     # mirrored, as a file is


def test_raw_images_in_their_encodings(tmp_path):
    image = np.random.default_rng(0).integers(0, 255, (20, 30, 3), dtype=np.uint8)
    for ros in (1, 2):
        folder = tmp_path / f"raw{ros}"
        folder.mkdir()
        bag = write_bag(folder / ("raw.bag" if ros == 1 else "raw"), [(5, image), (6, image)], ros=ros,
                        topic="/camera/color/image_raw")
        frames = list(read_bag_frames(bag))
        assert [n for n, _ in frames] == [frame_name(5), frame_name(6)]
        np.testing.assert_array_equal(frames[0][1], image)


def test_the_colour_topic_is_named_or_found_by_type(tmp_path):
    data = cv2.imencode(".jpg", np.full((8, 8, 3), 128, np.uint8))[1].tobytes()
    folder = tmp_path / "session"
    folder.mkdir()
    bag = write_bag(folder / "rec", [(1, data)], extra_topics=("/camera/depth/compressed",))
    with pytest.raises(BagError, match="several image topics.*colour_topic"):
        bag_frame_names(bag)
    (folder / "session.yaml").write_text(yaml.safe_dump({"giver": "a", "receiver": "b",
                                                         "colour_topic": "/camera/color/image_raw/compressed"}))
    assert bag_frame_names(bag) == [frame_name(1)]
    (folder / "session.yaml").write_text(yaml.safe_dump({"colour_topic": "/nothing"}))
    with pytest.raises(BagError, match="no topic '/nothing'"):
        bag_frame_names(bag)


def test_a_damaged_bag_is_a_named_error_and_a_bad_message_a_rejection(tmp_path):
    folder = tmp_path / "session"
    folder.mkdir()
    (folder / "broken.bag").write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 50)
    with pytest.raises(BagError, match="not a readable ROS bag"):
        bag_frame_names(folder / "broken.bag")
    bag = write_bag(tmp_path / "bad", [(1, b"\xff\xd8 not a jpeg"), (2, cv2.imencode(".jpg", np.zeros((8, 8, 3),
                                                                                               np.uint8))[1].tobytes())])
    frames = dict(read_bag_frames(bag))
    assert isinstance(frames[frame_name(1)], Exception) and frames[frame_name(2)].shape == (8, 8, 3)


@pytest.mark.parametrize("ros, raw", [(1, False), (2, True)])
def test_a_bag_of_mixed_frame_sizes_names_the_size_most_frames_have(tmp_path, ros, raw):
    from handoverlib.study.sources import session_frame_size

    def frame(rows, cols):
        image = np.zeros((rows, cols, 3), np.uint8)
        return image if raw else cv2.imencode(".jpg", image)[1].tobytes()
    frames = [(START + i * PERIOD, frame(12, 16) if i != 2 else frame(16, 12)) for i in range(4)]
    bag = write_bag(tmp_path / ("mixed.bag" if ros == 1 else "mixed"), frames, ros=ros)
    assert session_frame_size(bag, bag_frame_names(bag)) == (16, 12)
    same = write_bag(tmp_path / ("same.bag" if ros == 1 else "same"), frames[:2], ros=ros)
    assert session_frame_size(same, bag_frame_names(same)) is None


def test_a_bag_frame_of_another_size_is_a_rejection_naming_it(ci_study, tmp_path):
    root = _study_with(ci_study, tmp_path / "study", 2)
    bag = root / "recordings" / ci_study.sessions[0].name / "recording"
    frames = [(int(name), cv2.imencode(".jpg", image if i != 3 else image[::2, ::2])[1].tobytes())
              for i, (name, image) in enumerate(read_bag_frames(bag))]
    shutil.rmtree(bag)
    write_bag(bag, frames, ros=2)
    samples, rejections = _tables(extract_study(root, root.parent / "out", workers=1, progress=False))
    odd = rejections[rejections["reason"] == "frame-size-differs"]
    assert odd["frame"].tolist() == [frame_name(frames[3][0])] and "px among the session's frames" in odd["detail"].iloc[0]
    assert frame_name(frames[3][0]) not in set(samples["frame"])
