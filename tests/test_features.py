import math

import numpy as np
import pytest

from handoverlib.frames.features import (CLUSTERED_FEATURES, RAW_FEATURES, direction_angle,
                                  handover_features, object_centre, rotation_feature)
from handoverlib.frames.grasp import Grasp


def grasp_at(x, y, w=20.0, h=10.0):
    return Grasp(centre=np.array([x, y], float), width=w, height=h, angle=90.0, contour=np.zeros((0, 1, 2)))


def test_feature_orders_match_the_thesis_code():
    assert len(RAW_FEATURES) == 13 and RAW_FEATURES[0] == "tag_id"
    assert [RAW_FEATURES.index(n) for n in CLUSTERED_FEATURES] == [1, 4, 7, 11, 12]


@pytest.mark.parametrize("deg, corrected, code", [(0, 0.0, 0.0), (90, 0.25, 0.5), (180, 0.5, 1.0),
                                                  (-90, -0.25, -0.5), (-5, -5 / 360, -5 / 180),
                                                  (270, -0.25, 1.5)])
def test_rotation_scaling(deg, corrected, code):
    assert rotation_feature(math.radians(deg)) == pytest.approx(corrected)
    assert rotation_feature(math.radians(deg), "thesis-code") == pytest.approx(code)


def test_direction_angle_conventions():
    assert direction_angle(1, 1) == pytest.approx(45)
    assert direction_angle(1, -1) == pytest.approx(135)
    assert direction_angle(1, -1, "thesis-code") == pytest.approx(-1 / 8)   # turns; atan loses the quadrant
    assert direction_angle(3, 0, "thesis-code") == 0.25 and direction_angle(-3, 0, "thesis-code") == -0.25
    assert direction_angle(0, 0) == 0 == direction_angle(0, 0, "thesis-code")


def test_features_of_a_known_grasp(synthetic_objects):
    obj = synthetic_objects[2]
    cx, cy = obj.centre
    f = handover_features(obj, grasp_at(cx + 30, cy + 40), math.radians(90))
    assert f.tag_id == 2 and f.distance == pytest.approx(50)
    assert f.distance_ratio == pytest.approx(50 / obj.shape.diagonal)
    assert (f.direction_x, f.direction_y) == pytest.approx((0.6, 0.8))
    assert f.area_ratio == pytest.approx(200 / obj.shape.contour_area)
    assert f.rotation_z == pytest.approx(0.25)
    np.testing.assert_allclose(obj.db_centre, np.round(obj.centre))    # the twin's db is not mirrored
    code = handover_features(obj, grasp_at(cx + 30, cy + 40), math.radians(90), "thesis-code")
    assert code.area_ratio == pytest.approx(200 / obj.author_shape.bbox_area) and code.rotation_z == pytest.approx(0.5)
    assert code.distance_ratio == pytest.approx(code.distance / obj.author_shape.diagonal)
    assert f.raw().shape == (13,) and f.clustered().tolist() == [getattr(f, n) for n in CLUSTERED_FEATURES]


@pytest.mark.parametrize("convention", ["corrected", "thesis-code"])
def test_grasp_on_the_centre_gives_no_nan(synthetic_objects, convention):
    obj = synthetic_objects[2]
    centre = object_centre(obj, convention)
    f = handover_features(obj, grasp_at(*centre), 0.0, convention)
    assert np.all(np.isfinite(f.raw())) and f.distance == 0 and f.direction_x == f.direction_y == 0


def test_the_author_measures_the_unthresholded_mask(synthetic_objects_dir):
    """The author's Python: bounding box and truncated centroid of every grey level above 0 (JPEG
    ringing around the mask included), not of the mask thresholded at 155."""
    from handoverlib.frames.objects import author_mask_properties, load_objects
    from handoverlib.imageio import read_image

    obj = load_objects(synthetic_objects_dir)[2]
    stored = read_image(synthetic_objects_dir / "2_mask.jpg")
    author = author_mask_properties(stored)
    assert author.bbox_area >= obj.shape.bbox_area and author.diagonal >= obj.shape.diagonal
    assert np.array_equal(author.centre, np.trunc(author.centre))
    assert np.array_equal(obj.author_shape.centre, author.centre)


def test_the_thesis_code_centre_is_the_db_one_only_for_the_first_sample(synthetic_objects):
    obj = synthetic_objects[2]
    np.testing.assert_array_equal(object_centre(obj, "thesis-code", first_of_object=True), obj.db_centre)
    np.testing.assert_array_equal(object_centre(obj, "thesis-code"), obj.author_shape.centre)
    np.testing.assert_array_equal(object_centre(obj, "corrected", first_of_object=True), obj.centre)
    first = handover_features(obj, grasp_at(100, 100), 0.0, "thesis-code", first_of_object=True)
    later = handover_features(obj, grasp_at(100, 100), 0.0, "thesis-code")
    assert first.distance == pytest.approx(float(np.hypot(*(np.array([100, 100]) - obj.db_centre))))
    assert later.distance == pytest.approx(float(np.hypot(*(np.array([100, 100]) - obj.author_shape.centre))))


def test_the_study_extraction_gives_the_db_centre_to_the_first_observation_only(synthetic_objects):
    import pandas as pd

    from handoverlib.study.extraction import first_sample_centres

    rows = []
    for session, frame, tag, status in [("s0", "0.jpg", 2, "rejected"), ("s0", "1.jpg", 2, "observation"),
                                        ("s0", "2.jpg", 3, "observation"), ("s1", "0.jpg", 2, "observation")]:
        f = handover_features(synthetic_objects[tag], grasp_at(120, 150), 0.3, "thesis-code")
        rows.append({"session": session, "frame": frame, "status": status, "tag_id": tag, "grasp_cx": 120.0,
                     "grasp_cy": 150.0, "rotation_deg": math.degrees(0.3), **f.to_dict()})
    before = pd.DataFrame(rows)
    after = first_sample_centres(before, synthetic_objects)
    for i, tag in ((1, 2), (2, 3)):
        db = synthetic_objects[tag].db_centre
        assert after.at[i, "distance"] == pytest.approx(float(np.hypot(120 - db[0], 150 - db[1])))
    assert after.loc[[0, 3], "distance"].tolist() == before.loc[[0, 3], "distance"].tolist()
