"""The twin's capture rig: captures shot like the thesis's (glass, backgrounds, tags, truth, JPEG)."""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from handoverlib.classification.augment import AugmentConfig, augment
from handoverlib.errors import ProfileError
from handoverlib.synth.captures import render_capture
from handoverlib.synth.catalogue import CATALOGUE
from handoverlib.synth.drawing import render_object
from handoverlib.synth.rig import CaptureRigConfig
from handoverlib.synth.study import SynthConfig


@pytest.fixture(scope="module")
def objects():
    # hammer, scalpel, glass, beer glass, knife, spatula
    return {tag: render_object(CATALOGUE[tag]) for tag in (2, 4, 20, 100, 106, 108)}


def test_rig_ranges_and_names_are_checked():
    with pytest.raises(ValueError, match="runs backwards"):
        CaptureRigConfig(paper_tone=(220.0, 180.0))
    with pytest.raises(ValueError, match="backgrounds"):
        CaptureRigConfig(backgrounds=(("carpet", 1.0),))
    with pytest.raises(ValueError, match="unknown randomisations"):
        CaptureRigConfig().without("weather")
    with pytest.raises(ProfileError, match="capture_fixed"):
        SynthConfig.from_dict({"capture_fixed": ["weather"]})
    assert SynthConfig.from_dict({"capture_rig": "dark-mat"}).rig() == CaptureRigConfig.dark_mat()
    assert CaptureRigConfig().without("camera").camera_height_mm == (670.0, 670.0)


def test_registered_colour_is_black_where_depth_has_no_reading(objects):
    for k in range(3):
        cap = render_capture(objects[20], np.random.default_rng([3, k]))
        holes = cap.depth <= 0
        assert holes.any() and (cap.colour[holes] == 0).all()
    off = render_capture(objects[20], np.random.default_rng([3, 0]), CaptureRigConfig().without("registration"))
    assert (off.colour[(off.depth <= 0) & off.mask].max(axis=1) > 0).mean() > 0.5


def test_glass_reads_the_table_behind_it_and_opaque_objects_stand_out(objects):
    rig = CaptureRigConfig().without("camera")
    glass = render_capture(objects[100], np.random.default_rng(5), rig)
    hammer = render_capture(objects[2], np.random.default_rng(5), rig)
    table = np.median(glass.depth[~glass.mask & (glass.depth > 0)])
    inside = glass.depth[glass.mask]
    assert 0.003 <= (inside == 0).mean() <= 0.2                         # a few holes
    read = inside[inside > 0]
    assert abs(np.median(read) - table) < 25                          # the table seen through it
    solid = hammer.depth[cv2.erode(hammer.mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0]
    assert np.median(solid[solid > 0]) < np.median(hammer.depth[~hammer.mask & (hammer.depth > 0)]) - 15


def test_a_glass_edge_reads_the_table_and_its_outline_is_broken(objects):
    from handoverlib.synth.captures import _broken

    def mixed_share(rig):
        cap = render_capture(objects[100], np.random.default_rng(5), rig)
        edge = cv2.morphologyEx(cap.mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
        table = np.median(cap.depth[~cap.mask & (cap.depth > 0)])
        read = cap.depth[edge & (cap.depth > 0)]
        return float((np.abs(read - table) > 15).mean())

    rig = CaptureRigConfig().without("camera")
    assert not rig.glass_edge_flies                                    # the default, as the real images
    assert mixed_share(rig) < 0.08                                     # the table, a few multipath readings
    assert mixed_share(replace(rig, glass_edge_flies=True)) > 0.12     # flying pixels, as opaque
    outline = np.zeros((424, 512), bool)
    cv2.rectangle(outline.view(np.uint8), (100, 100), (300, 250), 1, 1)
    kept = _broken(outline, 0.5, np.random.default_rng(0))
    assert not (kept & ~outline).any() and 0.4 < kept.sum() / outline.sum() < 0.6
    assert _broken(outline, 0.0, np.random.default_rng(0)) is outline


def test_new_objects_carry_no_tag_and_training_objects_may(objects, detector):
    from handoverlib.rgbd.locate import detect_tags
    rig = CaptureRigConfig().without("camera")
    untagged = render_capture(objects[108], np.random.default_rng(1), rig)
    assert not untagged.tagged and not detect_tags(detector, untagged.colour, (1, 2))
    tagged = render_capture(objects[2], np.random.default_rng(1), rig, tagged=True)
    assert [d.tag_id for d in detect_tags(detector, tagged.colour, (1, 2))] == [2]
    shares = [render_capture(objects[2], np.random.default_rng([9, k]), rig).tagged for k in range(40)]
    assert 0.25 < np.mean(shares) < 0.75                              # tag_share 0.5


@pytest.mark.parametrize("tag, tagged", [(106, False), (4, False), (2, True)])   # knife, scalpel, hammer
def test_a_captures_true_grasp_is_measured_on_the_object_as_photographed(objects, tag, tagged):
    """A tool's true grasp lies its behaviour's 0.32 of the diagonal from the photographed
    silhouette's centre: an untagged object's truth is its own, not its tagged reference's
    (up to generator 8 a new knife's sat at 0.27, its label's weight counted)."""
    from handoverlib.synth.truth import _silhouette_truth, capture_setting_truth

    rig = CaptureRigConfig().without("camera")
    cap = render_capture(objects[tag], np.random.default_rng([3, tag]), rig, tagged=tagged)
    truth = capture_setting_truth(objects[tag], cap.homography, cap.rotation, tagged=cap.tagged)
    centre = _silhouette_truth(cap.mask)
    box = np.array(truth["grasp_box"].split(), np.float64).reshape(4, 2)
    offset = np.hypot(box[:, 0].mean() - centre["mask_cx"], box[:, 1].mean() - centre["mask_cy"])
    assert offset / truth["diagonal_px"] == pytest.approx(0.32, abs=0.006)
    _, _, w, h = cv2.boundingRect(objects[tag].as_photographed(tagged).mask)
    scale = np.sqrt(abs(np.linalg.det(cap.homography[:2, :2])))
    assert truth["diagonal_px"] == pytest.approx(np.hypot(w, h) * scale, abs=0.01)   # the photographed object's


def test_backgrounds_follow_their_probabilities(objects):
    kinds = [render_capture(objects[108], np.random.default_rng([4, k])).background for k in range(60)]
    assert kinds.count("paper") > 30 and {"mat", "wood"} & set(kinds)
    assert render_capture(objects[108], np.random.default_rng(0), CaptureRigConfig.dark_mat()).background == "mat"


# ----------------------------------------------------------------------------- the colour view (reference shots)
@pytest.mark.parametrize("tag", [2, 20])
def test_the_colour_view_is_the_registered_scene_at_the_reference_scale(objects, detector, tag):
    """A shot's 1080p colour view: the object at its reference's own scale, its tag where the
    truth says, and the registered image the same scene through the Kinect's similarity; the
    registered image and the depth are those of the same seed without the colour view."""
    from handoverlib.synth.captures import (KINECT_RGB_CENTRE_IN_REGISTERED, KINECT_RGB_TO_REGISTERED_SCALE,
                                            shot_height_mm)

    obj = objects[tag]
    height = shot_height_mm(obj)
    assert height == pytest.approx(710.0, abs=0.1)              # 0.5 px/mm at 670 mm, the reference at 1.4
    rig = CaptureRigConfig().for_reference_shot(height)
    cap = render_capture(obj, np.random.default_rng([9, tag]), rig, tagged=True, rgb=True, rotation=0.0)
    plain = render_capture(obj, np.random.default_rng([9, tag]), rig, tagged=True, rotation=0.0)
    assert plain.rgb is None and (plain.colour == cap.colour).all() and (plain.depth == cap.depth).all()
    assert cap.rgb.shape == (1080, 1920, 3) and cap.rgb_inside
    S, H_rgb = cap.rgb_to_registered, cap.rgb_homography
    assert np.linalg.det(H_rgb[:2, :2]) == pytest.approx(1.0, abs=1e-9)             # 1 colour px = 1 reference px
    assert S[0, 0] == S[1, 1] == pytest.approx(KINECT_RGB_TO_REGISTERED_SCALE) and S[0, 1] == S[1, 0] == 0
    np.testing.assert_allclose(S @ [959.5, 539.5, 1], [*KINECT_RGB_CENTRE_IN_REGISTERED, 1])
    np.testing.assert_allclose(S @ H_rgb, cap.homography, atol=1e-9)                # one placement, two cameras
    [seen] = [d for d in detector.detect(cap.rgb) if d.tag_id == tag]
    corners = np.asarray(seen.corners, np.float64)
    side = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1).mean()
    assert side == pytest.approx(obj.tag_side_px, abs=0.3)
    true_centre = cv2.perspectiveTransform(np.array([[obj.tag_centre_px]], np.float64), H_rgb)[0, 0]
    assert np.linalg.norm(corners.mean(axis=0) - true_centre) < 1.0
    # the reference pose brought back from the colour view is the reference (light and noise aside)
    back = cv2.warpPerspective(cap.rgb, np.linalg.inv(H_rgb), (500, 500), flags=cv2.INTER_LINEAR)
    opaque = cv2.erode(obj.alpha, np.ones((5, 5), np.uint8)) > 250
    ratio = back[opaque].astype(float).mean(axis=0) / np.maximum(obj.image[opaque].astype(float).mean(axis=0), 1)
    assert ((ratio > 0.5) & (ratio < 1.5)).all(), ratio
    again = render_capture(obj, np.random.default_rng([9, tag]), rig, tagged=True, rgb=True, rotation=0.0)
    assert (again.rgb == cap.rgb).all()


# ----------------------------------------------------------------------------- prepared images
def test_jpeg_round_trip_is_recorded_and_changes_little():
    rng = np.random.default_rng(0)
    source = cv2.GaussianBlur(rng.integers(0, 255, (300, 300, 3), dtype=np.uint8), (0, 0), 3)
    plain = augment(source, 2, 0, AugmentConfig(copies=2))
    jpeg = augment(source, 2, 0, AugmentConfig(copies=2, jpeg_quality=(90, 90)))
    assert not np.array_equal(plain, jpeg) and np.abs(plain.astype(int) - jpeg.astype(int)).mean() < 3
    with pytest.raises(ValueError, match="jpeg_quality"):
        AugmentConfig(jpeg_quality=(95, 120))
