import cv2
import numpy as np
import pytest

from handoverlib.errors import DegenerateHomographyError
from handoverlib.frames.geometry import (centred_homography, crop_around, fit_homography, object_rotation,
                                  rotation_matrix_from_homography, z_rotation)
from handoverlib.synth.render import similarity_homography

SQUARE = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)


@pytest.mark.parametrize("deg", range(-165, 181, 15))
def test_pure_rotation_is_recovered_exactly(deg):
    H = similarity_homography(np.radians(deg), 0.7, (5, 5), (5, 5))
    assert np.degrees(z_rotation(H)) == pytest.approx(deg, abs=1e-9)
    R = rotation_matrix_from_homography(H)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_fit_homography_recovers_a_known_transform():
    H = similarity_homography(0.4, 1.3, (5, 5), (100, 60), perspective=(1e-3, -2e-3))
    dst = (H @ np.c_[SQUARE, np.ones(4)].T).T
    dst = dst[:, :2] / dst[:, 2:]
    np.testing.assert_allclose(fit_homography(SQUARE, dst), H, atol=1e-4)   # OpenCV solves in float32


@pytest.mark.parametrize("dst", [np.array([[0, 0], [5, 5], [10, 10], [20, 20]], float),
                                 np.zeros((4, 2))])
def test_degenerate_corners_raise(dst):
    with pytest.raises(DegenerateHomographyError):
        fit_homography(SQUARE, dst)


def test_corrected_rotation_ignores_perspective_times_translation():
    src_c, dst_c = np.array([250.0, 250.0]), np.array([250.0, 250.0])
    H = similarity_homography(np.radians(30), 0.5, src_c, dst_c, perspective=(4e-4, -3e-4))
    Hc = centred_homography(H, src_c, dst_c)
    assert np.degrees(object_rotation(H, src_c, dst_c)) == pytest.approx(np.degrees(z_rotation(Hc)))
    thesis = np.degrees(object_rotation(H, src_c, dst_c, "thesis-code"))
    corrected = np.degrees(object_rotation(H, src_c, dst_c, "corrected"))
    assert abs(corrected - 30) < abs(thesis - 30)
    assert abs(corrected - 30) < 0.5
    with pytest.raises(ValueError, match="convention"):
        object_rotation(H, src_c, dst_c, "text")


def test_crop_around_pads_outside_the_image():
    image = np.arange(100, dtype=np.uint8).reshape(10, 10)
    crop, origin = crop_around(image, (1, 1), 4)
    assert origin == (-1, -1)
    assert crop[0].tolist() == [0, 0, 0, 0] and crop[1].tolist() == [0, 0, 1, 2]
    inside, origin = crop_around(image, (5, 5), 4)
    assert origin == (3, 3) and inside[0, 0] == 33


def test_the_fixed_point_warp_is_exact_on_whole_pixel_shifts_and_close_to_opencv():
    from handoverlib.frames.geometry import translation, warp_perspective_fixed_point

    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    shifted = warp_perspective_fixed_point(image, translation(5, 3), (80, 60))
    np.testing.assert_array_equal(shifted[3:, 5:], image[:-3, :-5])
    assert not shifted[:3].any() and not shifted[:, :5].any()          # black border
    H = np.array([[0.96, -0.28, 14.0], [0.28, 0.96, -6.0], [2e-4, -1e-4, 1.0]])
    ours = warp_perspective_fixed_point(image, H, (80, 60)).astype(int)
    opencv = cv2.warpPerspective(image, H, (80, 60)).astype(int)
    assert np.abs(ours - opencv)[5:-5, 5:-5].max() <= 8                # the same warp up to rounding


@pytest.mark.parametrize("rect, expected", [((10, 20, 30), (10, 20, 30)), ((10, 20, 90), (10, 20, 90)),
                                            ((10, 20, 0), (20, 10, 90)), ((10, 20, -0.0), (20, 10, 90)),
                                            ((10, 20, -30), (20, 10, 60)), ((10, 20, -90), (10, 20, 90))])
def test_rectangles_are_normalised_to_one_angle_range(rect, expected):
    from handoverlib.frames.grasp import normalise_rectangle

    assert normalise_rectangle(*rect) == pytest.approx(expected)
    # the same rectangle: its corners do not move
    (w, h, a), (w2, h2, a2) = rect, normalise_rectangle(*rect)
    corners = np.array(sorted(map(tuple, cv2.boxPoints(((0, 0), (w, h), a)).round(2))))
    np.testing.assert_allclose(sorted(map(tuple, cv2.boxPoints(((0, 0), (w2, h2), a2)).round(2))), corners, atol=0.02)
