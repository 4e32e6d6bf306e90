import csv

import numpy as np
import pytest

from handoverlib.imageio import read_image
from handoverlib.synth.render import paste_warped, similarity_homography
from handoverlib.frames.tags import Roi, TagDetection, detect_in_roi, detect_masked_full_frame


def frame_with(obj, centre, theta=0.3, scale=0.6):
    frame = np.full((1080, 1920, 3), 110, np.uint8)
    H = similarity_homography(theta, scale, obj.tag_centre, centre)
    return paste_warped(frame, obj.image, obj.mask, H)


def test_roi_bounds_follow_the_thesis_code():
    assert Roi().bounds((1080, 1920, 3)) == (785, 440, 1135, 840)
    with pytest.raises(ValueError, match="does not fit"):
        Roi().bounds((300, 300))


def test_detection_shift_moves_corners_and_centre():
    d = TagDetection(5, np.zeros((4, 2)), np.zeros(2)).shifted(3, -2)
    assert d.corners[0].tolist() == [3, -2] and d.centre.tolist() == [3, -2]


def test_roi_crop_finds_what_masked_full_frame_finds(synthetic_objects, detector):
    frame = frame_with(synthetic_objects[2], (960, 640))
    crop, full = detect_in_roi(detector, frame), detect_masked_full_frame(detector, frame)
    assert [d.tag_id for d in crop] == [d.tag_id for d in full] == [2]
    assert np.abs(crop[0].corners - full[0].corners).max() < 0.05


def test_tag_outside_the_roi_is_not_seen(synthetic_objects, detector):
    frame = frame_with(synthetic_objects[2], (300, 300))
    assert detector.detect(frame) and not detect_in_roi(detector, frame)


@pytest.mark.thesis_data
def test_every_real_capture_shows_its_tag(thesis_data, detector):
    rows = list(csv.DictReader((thesis_data / "captures" / "captures.csv").open()))
    assert len(rows) == 27
    for row in rows:
        frame = read_image(thesis_data / "captures" / "rgb" / f"{row['capture']}.jpg", mirrored=True)
        ids = {d.tag_id for d in detector.detect(frame)}
        assert int(row["tag_id"]) in ids, row
