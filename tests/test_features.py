import math

import numpy as np
import pytest

from handoverlib.frames.features import (CLUSTERED_FEATURES, RAW_FEATURES, direction_angle,
                                  handover_features, rotation_feature)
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
    assert direction_angle(1, -1, "thesis-code") == pytest.approx(-45)   # atan loses the quadrant
    assert direction_angle(3, 0, "thesis-code") == 90 and direction_angle(-3, 0, "thesis-code") == -90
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
    assert code.area_ratio == pytest.approx(200 / obj.shape.bbox_area) and code.rotation_z == pytest.approx(0.5)
    assert f.raw().shape == (13,) and f.clustered().tolist() == [getattr(f, n) for n in CLUSTERED_FEATURES]


@pytest.mark.parametrize("convention", ["corrected", "thesis-code"])
def test_grasp_on_the_centre_gives_no_nan(synthetic_objects, convention):
    obj = synthetic_objects[2]
    centre = obj.db_centre if convention == "thesis-code" else obj.centre
    f = handover_features(obj, grasp_at(*centre), 0.0, convention)
    assert np.all(np.isfinite(f.raw())) and f.distance == 0 and f.direction_x == f.direction_y == 0
