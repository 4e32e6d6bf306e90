"""Augmentation: counts, determinism, real flips and rotations, and never an empty corner."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from handoverlib.classification.augment import (
    AugmentConfig,
    AugmentParams,
    apply,
    augment,
    sample_params,
    warp_matrix,
    window_centre,
)

SIZE = 227


@pytest.fixture(scope="module")
def capture_like():
    """A 424x512 RG-D-like image without zeros, with an off-centre asymmetric object."""
    rng = np.random.default_rng(3)
    image = rng.integers(20, 235, (424, 512, 3), dtype=np.uint8)
    image = cv2.GaussianBlur(image, (0, 0), 3)
    cv2.rectangle(image, (240, 200), (300, 215), (250, 250, 250), cv2.FILLED)   # a bar to the right
    return np.maximum(image, 1)


def corner_patches(images: np.ndarray, k: int = 6) -> np.ndarray:
    """The four k x k corner patches of every image, shape (n, 4, k, k, channels)."""
    return np.stack([images[:, :k, :k], images[:, :k, -k:], images[:, -k:, :k], images[:, -k:, -k:]], axis=1)


def assert_no_empty_corner(images: np.ndarray) -> None:
    patches = corner_patches(images)
    # no corner patch is all black, and no corner pixel has all channels zero
    assert (patches.reshape(len(images), 4, -1).max(axis=2) > 0).all()
    assert (patches[:, :, 0, 0].max(axis=-1) > 0).all() and (patches[:, :, -1, -1].max(axis=-1) > 0).all()


def test_count_shape_and_plain_first_copy(capture_like):
    out = augment(capture_like, 7, rng=1, centre=(260, 210))
    assert out.shape == (7, SIZE, SIZE, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[0], capture_like[210 - 113:210 + 114, 260 - 113:260 + 114])
    assert augment(capture_like, rng=1, config=AugmentConfig(copies=4)).shape[0] == 4


def test_same_seed_same_images_other_seed_other_images(capture_like):
    a = augment(capture_like, 5, rng=np.random.default_rng(42), centre=(260, 210))
    b = augment(capture_like, 5, rng=np.random.default_rng(42), centre=(260, 210))
    c = augment(capture_like, 5, rng=np.random.default_rng(43), centre=(260, 210))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[1:], c[1:])


@pytest.mark.parametrize("flip, code", [("horizontal", 1), ("vertical", 0), ("both", -1)])
def test_flips_actually_flip(capture_like, flip, code):
    plain = apply(capture_like, (260, 210), AugmentParams())
    flipped = apply(capture_like, (260, 210), AugmentParams(flip=flip))
    np.testing.assert_array_equal(flipped, cv2.flip(plain, code))
    assert not np.array_equal(flipped, plain)


def test_rotation_turns_the_content_clockwise(capture_like):
    # the bar lies to the right of the crop centre; turned by +90 deg (clockwise as shown) it lies below
    out = apply(capture_like, (250, 207), AugmentParams(angle_deg=90.0))
    plain = apply(capture_like, (250, 207), AugmentParams())
    np.testing.assert_allclose(out.astype(int), np.rot90(plain, k=-1).astype(int), atol=1)


def test_flips_are_shared_equally():
    params = sample_params(9, np.random.default_rng(0), AugmentConfig(include_original=False))
    assert sorted(p.flip for p in params) == sorted(["none", "vertical", "horizontal"] * 3)
    assert all(-40 <= p.dx <= 40 and -40 <= p.dy <= 40 and -180 <= p.angle_deg <= 180 for p in params)


@pytest.mark.parametrize("centre", [(256, 212), (120, 100), (480, 400), (5, 5)])
def test_no_empty_corner_from_a_capture(capture_like, centre):
    config = AugmentConfig(copies=40, crop_jitter_px=60)
    assert_no_empty_corner(augment(capture_like, rng=0, config=config, centre=centre))


def test_rotated_crop_stays_inside_the_capture(capture_like):
    # border="shift": the rotated window is moved inside the capture, so warping with a zero
    # border instead of the reflection gives the same image: no pixel came from outside
    params = sample_params(40, np.random.default_rng(5), AugmentConfig(crop_jitter_px=40))
    for centre in ((130, 120), (500, 420)):
        for p in params:
            M = warp_matrix(window_centre(capture_like.shape, centre, p, SIZE), p, SIZE)
            zero_border = cv2.warpAffine(capture_like, M, (SIZE, SIZE), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            assert zero_border.min() > 0, p


def test_no_empty_corner_from_a_prepared_image(capture_like):
    # a 227 px source has no room to rotate: the corners are filled by reflection, not zeros
    small = capture_like[100:327, 150:377]
    for border in ("shift", "reflect"):
        out = augment(small, 30, rng=2, config=AugmentConfig(border=border))
        assert_no_empty_corner(out)
        assert out.min() > 0


def test_config_is_checked():
    with pytest.raises(ValueError, match="flips"):
        AugmentConfig(flips=("sideways",))
    with pytest.raises(ValueError, match="copies"):
        AugmentConfig(copies=0)
    assert AugmentConfig.thesis().copies == 93
