import numpy as np
import pytest

from handoverlib.errors import ObjectsDatabaseError
from handoverlib.frames.objects import (binarize_mask, format_objects_line, load_objects,
                                 mask_properties, mirrored_centre, parse_objects_line,
                                 thesis_db_centre, read_objects_db, write_objects_db)
from handoverlib.imageio import read_image

LINE = "data/objects/12.jpg:12:(222.378,251.841)(287.878,252.941)(291.007,190.235)(225.819,189.097):(256.786,220.954):(247,244)"


def test_parse_line_reads_every_field():
    r = parse_objects_line(LINE)
    assert r.tag_id == 12 and r.path == "data/objects/12.jpg"
    assert r.tag_corners.shape == (4, 2)
    np.testing.assert_allclose(r.tag_corners[2], [291.007, 190.235])
    np.testing.assert_allclose(r.tag_centre, [256.786, 220.954])
    np.testing.assert_allclose(r.centre, [247, 244])


def test_format_round_trips_the_thesis_line():
    assert format_objects_line(parse_objects_line(LINE)) == LINE


def test_malformed_line_names_file_and_line(tmp_path):
    db = tmp_path / "objects.db"
    db.write_text(LINE + "\n12.jpg:x:(1,2):(3,4)\n")
    with pytest.raises(ObjectsDatabaseError, match=r"objects.db:2"):
        read_objects_db(db)


def test_duplicate_tag_is_an_error(tmp_path):
    db = tmp_path / "objects.db"
    db.write_text(LINE + "\n" + LINE + "\n")
    with pytest.raises(ObjectsDatabaseError, match="twice"):
        read_objects_db(db)


def test_missing_db_and_missing_mask_are_named(tmp_path):
    with pytest.raises(ObjectsDatabaseError, match="objects.db"):
        read_objects_db(tmp_path / "objects.db")
    write_objects_db([parse_objects_line(LINE)], tmp_path / "objects.db")
    with pytest.raises(ObjectsDatabaseError, match="object 12"):
        load_objects(tmp_path)


def test_mask_threshold_is_strictly_above_155():
    grey = np.array([[0, 155, 156, 255]], np.uint8)
    assert binarize_mask(grey).tolist() == [[0, 0, 255, 255]]


def test_mask_properties_of_a_rectangle():
    mask = np.zeros((100, 200), np.uint8)
    mask[10:51, 20:121] = 255          # 101 x 41 px, contour 100 x 40
    p = mask_properties(mask)
    np.testing.assert_allclose(p.centre, [70, 30], atol=1e-6)
    assert p.area("contour") == 4000 and p.area("bounding-box") == 101 * 41
    assert p.diagonal == pytest.approx(np.hypot(101, 41))
    with pytest.raises(ValueError, match="area method"):
        p.area("pixels")


def test_empty_mask_is_an_error():
    with pytest.raises(ObjectsDatabaseError, match="empty"):
        mask_properties(np.zeros((10, 10), np.uint8))


def test_synthetic_library_round_trips(synthetic_objects, synthetic_objects_dir):
    assert set(synthetic_objects) == {2, 3}
    records = {r.tag_id: r for r in read_objects_db(synthetic_objects_dir / "objects.db")}
    np.testing.assert_allclose(synthetic_objects[2].tag_corners, records[2].tag_corners)
    # images are stored mirrored: the raw file is the flip of what the library holds
    raw = read_image(synthetic_objects_dir / "3_mask.jpg", grayscale=True)
    assert binarize_mask(raw[:, ::-1]).sum() == synthetic_objects[3].mask.sum()


@pytest.mark.thesis_data
def test_real_db_corners_and_centres_are_reproduced(thesis_objects, thesis_data, detector):
    assert len(thesis_objects) == 15
    offsets = {}
    for tag_id, obj in thesis_objects.items():
        found = [d for d in detector.detect(obj.image) if d.tag_id == tag_id]
        assert len(found) == 1, f"tag {tag_id} not re-detected on its reference image"
        assert np.abs(found[0].corners - obj.tag_corners).max() < 0.1, tag_id
        assert np.abs(found[0].centre - obj.tag_centre).max() < 0.1, tag_id
        # the db's centres: moments of the mask as stored (mirrored, unthresholded), truncated
        raw = read_image(thesis_data / "objects" / f"{tag_id}_mask.jpg", grayscale=True)
        assert np.hypot(*(thesis_db_centre(raw) - obj.db_centre)) < 2.0, tag_id
        offsets[obj.name] = np.hypot(*(obj.centre - mirrored_centre(obj.db_centre, obj.size[0])))
        assert obj.image.shape == (500, 500, 3)
    print("flipped, thresholded centre vs the stored one (mirrored back), px:",
          {k: round(float(v), 1) for k, v in offsets.items()})
    assert max(offsets.values()) < 6.0
