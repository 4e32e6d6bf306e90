"""The object of a prepared RG-D image and its shape descriptors (handoverlib.rgbd.mask, .shape)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from handoverlib.rgbd.shape import shape_descriptors
from handoverlib.rgbd.mask import faint_lines, fragment_cloud, object_mask

from rgd_images import bar_image


def test_shape_descriptors_measure_a_bar():
    d = shape_descriptors(bar_image())
    assert abs(d["length"] - 120) < 6 and abs(d["width"] - 14) < 4 and 7 < d["elongation"] < 10
    assert d["solidity"] > 0.9 and d["holes"] < 0.05 and d["height_mean"] > 5 and d["contrast"] > 100
    assert shape_descriptors(bar_image(holes=True))["holes"] > 0.2
    blank = np.full((227, 227, 3), 180, np.uint8)
    assert not object_mask(blank).any() and set(shape_descriptors(blank).values()) == {0.0}


def test_a_noisy_depth_channel_does_not_flood_the_descriptors_mask():
    # a thin dark bar 10 levels nearer, on a table whose depth readings scatter by 3 levels (a
    # depth channel stretched over a shallower range than the twin's)
    image = np.full((227, 227, 3), 180, np.uint8)
    noise = np.random.default_rng(5).normal(0, 3, (227, 227))
    image[..., 0] = np.clip(180 + noise, 1, 255).astype(np.uint8)
    image[60:170, 105:120] = (170, 60, 60)
    image[60:170, 105:120, 0] = np.clip(170 + noise[60:170, 105:120], 1, 255).astype(np.uint8)
    bar = np.zeros((227, 227), bool)
    bar[55:175, 100:125] = True
    mask = object_mask(image) > 0
    assert mask[65:165, 108:117].all() and not (mask & ~bar).any()
    # a fixed 3 levels floods, unless the depth test's opening takes out its lone pixels
    assert (object_mask(image, noise_sigmas=0, depth_opening=1) > 0).sum() > 3 * bar.sum()
    assert not ((object_mask(image, noise_sigmas=0) > 0) & ~bar).any()


def test_lone_nearer_pixels_around_a_thin_object_do_not_join_its_mask():
    # a thin dark bar, flat in depth, with JPEG's ringing from its colour edges into the depth
    # channel: a quarter of the pixels within 5 px of it read 12 levels nearer, one by one
    image = np.full((227, 227, 3), 200, np.uint8)
    image[..., 0] = 150
    image[60:170, 108:116, 1:] = 60
    bar = np.zeros((227, 227), np.uint8)
    bar[60:170, 108:116] = 1
    halo = (cv2.dilate(bar, np.ones((11, 11), np.uint8)) > 0) & (bar == 0)
    image[halo & (np.random.default_rng(1).random((227, 227)) < 0.25), 0] = 138
    mask = object_mask(image) > 0
    assert mask[bar > 0].all() and not (mask & (cv2.dilate(bar, np.ones((3, 3), np.uint8)) == 0)).any()
    assert (object_mask(image, depth_opening=1) > 0).sum() > 2 * bar.sum()      # each dot counted: a blob
    assert shape_descriptors(image)["elongation"] > 10
    for bad in (0, 2, -1, True, 3.0):
        with pytest.raises(ValueError, match="depth_opening must be"):
            object_mask(image, depth_opening=bad)


def test_a_faint_glass_outline_joins_its_glint_in_the_descriptors_mask():
    # a glass seen through to the table: only a faint outline (16 levels) with one glint (60);
    # a faint line elsewhere without a glint is paper, not object
    rng = np.random.default_rng(3)
    image = np.clip(180 + rng.normal(0, 1.5, (227, 227, 3)), 0, 255).astype(np.uint8)
    image[..., 0] = 180
    outline = np.zeros((227, 227), np.uint8)
    cv2.rectangle(outline, (74, 93), (154, 133), 1, 2)
    image[outline > 0, 1:] = 164
    image[91:97, 72:78, 1:] = 240
    image[200:202, 30:200, 1:] = 164
    glass = np.zeros((227, 227), bool)
    glass[91:136, 72:157] = True
    mask = object_mask(image) > 0
    assert mask[100:127, 85:145].all() and not (mask & ~glass).any()
    assert (object_mask(image, weak_threshold=None) > 0).sum() < 0.1 * glass.sum()     # the glint alone


def _broken_outline_image(gap=6):
    """A glass's outline seen in pieces: a box 43 px high drawn as two brackets, [ and ],
    3 px strokes with ``gap`` px gaps in the middle of its long sides (85 px wide at 6), and a
    paper crease 40 px below."""
    image = np.full((227, 227, 3), 180, np.uint8)
    for x0, x1, side in ((72, 110, 72), (111 + gap, 150 + gap, 148 + gap)):
        image[92:95, x0:x1 + 1, 1:] = 120
        image[132:135, x0:x1 + 1, 1:] = 120
        image[92:135, side:side + 3, 1:] = 120
    image[174:177, 40:190, 1:] = 120
    glass = np.zeros((227, 227), bool)
    glass[91:136, 71:152 + gap] = True
    return image, glass


def test_the_fragment_cloud_spans_a_glass_seen_in_pieces():
    image, glass = _broken_outline_image()
    piece, cloud = object_mask(image) > 0, fragment_cloud(image) > 0
    assert piece.sum() < 0.1 * glass.sum()                  # one bracket of the outline
    # the faint-line response runs on up to half its length beyond a stroke's end: a 5 px halo
    halo = cv2.dilate(glass.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0
    assert cloud[100:126, 85:145].all() and not (cloud & ~halo).any() and cloud.sum() < 1.5 * glass.sum()
    # a gap wider than gap_px and the lines' reach (half their length from each end) stays open
    assert not (fragment_cloud(_broken_outline_image(gap=16)[0], gap_px=4) > 0)[100:126, 85:145].any()
    d = shape_descriptors(image)
    assert d["cloud_area"] > 8 * d["area"] and d["solidity"] < 0.3 < 0.8 < d["cloud_solidity"]
    assert 1.7 < d["cloud_elongation"] < 2.3 and d["cloud_contrast"] < 0.5 * d["contrast"]   # the box, mostly paper
    with pytest.raises(ValueError, match="gap_px"):
        fragment_cloud(image, gap_px=0)
    bar = bar_image()                      # one region: itself, and the lines' halo at its ends
    bar_mask, bar_cloud = object_mask(bar) > 0, fragment_cloud(bar) > 0
    assert not (bar_mask & ~bar_cloud).any() and bar_cloud.sum() < 1.2 * bar_mask.sum()
    assert not (bar_cloud & ~(cv2.dilate(bar_mask.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0)).any()
    bar_d = shape_descriptors(bar)
    assert bar_d["cloud_area"] == bar_cloud.sum() and 0.8 * bar_d["contrast"] < bar_d["cloud_contrast"] < bar_d["contrast"]


def _faint_outline_image():
    """A glass seen edge-on only: a 1 px outline of an 81 x 41 px box, 9 levels darker than the
    paper (noise 3 levels), a glint at one corner, and a soft paper wrinkle (10 levels, 4 px
    sigma) far to the right."""
    rng = np.random.default_rng(4)
    image = np.clip(180 + rng.normal(0, 3, (227, 227, 3)), 0, 255).astype(np.uint8)
    image[..., 0] = 180
    outline = np.zeros((227, 227), np.uint8)
    cv2.rectangle(outline, (74, 93), (154, 133), 1, 1)
    image[outline > 0, 1:] -= 9
    image[91:97, 72:78, 1:] = 240
    wrinkle = np.zeros((227, 227), np.float32)
    wrinkle[:, 200] = 1
    wrinkle = cv2.GaussianBlur(wrinkle, (0, 0), 4)
    image[..., 1:] = np.clip(image[..., 1:] + (10 / wrinkle.max() * wrinkle)[..., None], 0, 255).astype(np.uint8)
    glass = np.zeros((227, 227), bool)
    glass[91:136, 72:157] = True
    return image, outline > 0, glass


def test_faint_lines_find_a_glass_outline_the_mask_cannot_and_the_cloud_spans_it():
    image, outline, glass = _faint_outline_image()
    lines = faint_lines(image) > 0
    assert (cv2.dilate(lines.astype(np.uint8), np.ones((3, 3), np.uint8))[outline] > 0).all()
    near_glass = cv2.dilate(glass.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0
    assert not (lines & ~near_glass).any()                                   # not the wrinkle, not the noise
    assert (object_mask(image) > 0).sum() < 0.02 * glass.sum()              # the glint alone
    cloud = fragment_cloud(image) > 0
    assert cloud[100:126, 85:145].all() and not (cloud & ~near_glass).any()
    d = shape_descriptors(image)
    assert d["cloud_area"] > 50 * d["area"] and 1.6 < d["cloud_elongation"] < 2.2
    assert not faint_lines(np.full((227, 227, 3), 180, np.uint8)).any()    # a noiseless blank image
    with pytest.raises(ValueError, match="length_px"):
        faint_lines(image, length_px=2)


def test_the_clouds_coverage_tells_a_glass_seen_through_from_a_faint_opaque_object():
    glass = shape_descriptors(_faint_outline_image()[0])
    bar = shape_descriptors(bar_image())
    dark = bar_image()                          # a black bar on the dark mat: 12 levels off it
    dark[..., 1:] = np.where(dark[..., 1:] == 200, 40, 28)
    dark[..., 1:] = np.clip(dark[..., 1:] + np.random.default_rng(2).normal(0, 1.5, (227, 227, 2)), 0, 255)
    faint = shape_descriptors(dark)
    assert glass["cloud_coverage"] < 0.2 and bar["cloud_coverage"] > 0.85           # its halo uncovered
    assert faint["contrast"] < 0.2 * bar["contrast"] and faint["cloud_coverage"] > 0.8
    noisy = dark.copy()                          # noise as large as the bar's contrast: not covered
    noisy[..., 1:] = np.clip(dark[..., 1:] + np.random.default_rng(3).normal(0, 6, (227, 227, 2)), 0, 255)
    assert shape_descriptors(noisy)["cloud_coverage"] < faint["cloud_coverage"]


def test_faint_lines_name_a_bad_image_or_setting():
    image = _faint_outline_image()[0]
    for bad in (image[..., 1], image.astype(np.float64), image[..., :2]):
        with pytest.raises(ValueError, match="uint8 RG-D image"):
            faint_lines(bad)
    for kwargs in ({"sigmas": -1.0}, {"sigmas": 0}, {"sigmas": float("nan")}, {"min_px": 0}, {"min_px": 2.5}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            faint_lines(image, **kwargs)
