"""Handover settings for new objects: frames, estimators, placing, the settings file, rejections,
``handover settings`` on a twin test capture and a real capture."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from handoverlib.rgbd.capture import RGBDCapture
from handoverlib.transfer import (NoDepthError, NoObjectError, Setting, SettingsFileError, TwoObjectsError,
                                  align_frame, box_iou, circular_mean, estimate_angle, load_settings, object_mask,
                                  place_setting, principal_frame, reference_frame)
from handoverlib.transfer.estimators import angular_difference
from handoverlib.transfer.frame import frame_template
from handoverlib.transfer.learn import fit_setting, learn_settings, silhouettes


def _shape(angle_deg: float, scale: float = 1.0, size: int = 400) -> np.ndarray:
    """A hammer-like silhouette (a wide head on a long handle), head up, turned ``angle_deg``
    clockwise about the image centre."""
    mask = np.zeros((size, size), np.uint8)
    c = size / 2
    cv2.rectangle(mask, (int(c - 12 * scale), int(c - 80 * scale)), (int(c + 12 * scale), int(c + 90 * scale)), 255, -1)
    cv2.rectangle(mask, (int(c - 50 * scale), int(c - 100 * scale)), (int(c + 50 * scale), int(c - 70 * scale)), 255, -1)
    turn = cv2.getRotationMatrix2D((c, c), -angle_deg, 1.0)     # OpenCV turns counter-clockwise on screen
    return cv2.warpAffine(mask, turn, (size, size), flags=cv2.INTER_NEAREST)


def test_principal_frame_finds_the_axis_length_and_width_of_a_bar():
    mask = np.zeros((300, 300), np.uint8)
    box = cv2.boxPoints(((150, 150), (20, 160), 30.0)).astype(np.int32)
    cv2.fillConvexPoly(mask, box, 255)
    frame = principal_frame(mask)
    assert abs(angular_difference(frame.angle_deg, 30.0)) < 2 or abs(angular_difference(frame.angle_deg, 210.0)) < 2
    assert frame.length == pytest.approx(160, abs=4) and frame.width == pytest.approx(20, abs=4)
    assert frame.width_at(0.0) == pytest.approx(20, abs=4)


def test_reference_frame_is_the_candidate_nearest_the_pose_up():
    assert abs(reference_frame(_shape(0)).angle_deg) < 2
    squat = np.zeros((200, 200), np.uint8)
    cv2.rectangle(squat, (40, 70), (160, 130), 255, -1)       # wider than tall: the axis is across
    assert abs(reference_frame(squat).angle_deg) < 2


@pytest.mark.parametrize("angle", [0.0, 120.0, -75.0, 180.0])
def test_align_frame_tells_the_end_of_a_turned_scaled_shape(angle):
    templates = {"hammer": frame_template(reference_frame(_shape(0)))}
    alignment = align_frame(_shape(angle, scale=0.7), templates)
    assert abs(angular_difference(alignment.frame.angle_deg, angle)) < 4
    assert alignment.match == "hammer" and alignment.confidence > 0.1


def test_align_frame_says_it_cannot_decide_for_a_symmetric_object():
    bar = np.zeros((300, 300), np.uint8)
    cv2.rectangle(bar, (140, 60), (160, 240), 255, -1)
    templates = {"pen": frame_template(reference_frame(bar))}
    alignment = align_frame(bar, templates)
    assert alignment.confidence < 0.05


def _cup(angle_deg: float, size: int = 400) -> np.ndarray:
    """A cup lying on its side, seen from above: a body 95 px along its axis and 85 across, its
    handle a loop on the right side; turned ``angle_deg`` clockwise."""
    mask = np.zeros((size, size), np.uint8)
    cv2.rectangle(mask, (size // 2 - 42, size // 2 - 47), (size // 2 + 42, size // 2 + 47), 255, -1)
    cv2.ellipse(mask, (size // 2 + 50, size // 2), (20, 28), 0, 0, 360, 255, 8)
    turn = cv2.getRotationMatrix2D((size / 2, size / 2), -angle_deg, 1.0)
    return np.where(cv2.warpAffine(mask, turn, (size, size)) > 127, 255, 0).astype(np.uint8)


@pytest.mark.parametrize("angle", [0.0, 35.0, -110.0])
def test_a_cups_axis_is_across_its_handle_not_its_longest_extent(angle):
    from handoverlib.transfer.frame import handle_axis

    cup = _cup(angle)
    longest = principal_frame(cup)
    assert abs(angular_difference(longest.angle_deg % 180, (angle + 90) % 180)) % 180 < 8    # body -> handle
    axis = handle_axis(cup)
    assert axis is not None and abs(np.degrees(np.arcsin(abs(np.cross([*axis, 0], [np.sin(np.radians(angle)),
                                                                             -np.cos(np.radians(angle)), 0])[2])))) < 3
    assert abs(angular_difference(reference_frame(_cup(0)).angle_deg, 0)) < 3
    # without its loop (no hole) the same silhouette is no handled object
    solid = cup.copy()
    cv2.floodFill(solid, None, (0, 0), 128)
    assert handle_axis(np.where(solid == 128, 0, 255).astype(np.uint8)) is None
    assert handle_axis(_shape(angle)) is None                              # nor is a long tool


def test_the_end_threshold_is_where_every_training_object_left_out_is_right():
    from handoverlib.transfer.ends import EndRule, calibrate_ends

    # two objects whose ends are right from 0.3 up, one wrong at 0.6: the threshold lies above it
    confidences = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95] * 2
    right = [False, True, True, True, True, True, True, True, True, True] + \
            [False, False, True, True, True, False, True, True, True, True]
    rules = {"A": EndRule("shape", (0.0,) * 5, {}, tuple(confidences), tuple(right), ("a",) * 10 + ("b",) * 10)}
    calibration = calibrate_ends(rules, precision=0.95, min_said=4)
    assert calibration.threshold == 0.7 and calibration.said_precision == 1.0
    assert calibration.said(0.75) and not calibration.said(0.65)
    assert calibration.probability(0.95) == 1.0 and calibration.probability(0.1) < 0.5
    p = [calibration.probability(c) for c in np.linspace(0, 1, 21)]
    assert all(a <= b for a, b in zip(p, p[1:]))                      # a higher confidence is never less likely right
    # nothing reliable: no end is said
    never = calibrate_ends({"A": EndRule("shape", (0.0,) * 5, {}, (0.9,) * 12, (False,) * 12, ("a",) * 12)})
    assert never.threshold is None and not never.said(1.0) and never.said_precision is None
    assert calibrate_ends({}).threshold is None


def test_a_tag_carries_the_references_frame_into_a_capture():
    from handoverlib.transfer.tagged import carried_frame

    mask = _shape(0)
    frame = reference_frame(mask)
    turn = cv2.getRotationMatrix2D((200.0, 200.0), -40.0, 0.5)          # 40 degrees clockwise, half the size
    carried = carried_frame(frame, turn)
    seen = reference_frame(np.where(cv2.warpAffine(mask, turn, (400, 400)) > 127, 255, 0).astype(np.uint8), up=carried.up)
    assert abs(angular_difference(carried.angle_deg, 40)) < 0.5 and abs(angular_difference(seen.angle_deg, 40)) < 2
    assert abs(carried.length - 0.5 * frame.length) < 1 and np.allclose(carried.centre, seen.centre, atol=1.5)


def _headed(head: tuple[int, int], handle: tuple[int, int], size: int = 400) -> np.ndarray:
    """A head of (width, length) px on top of a handle of (width, length), upright."""
    mask = np.zeros((size, size), np.uint8)
    top = (size - head[1] - handle[1]) // 2
    cv2.rectangle(mask, (size // 2 - head[0] // 2, top), (size // 2 + head[0] // 2, top + head[1]), 255, -1)
    cv2.rectangle(mask, (size // 2 - handle[0] // 2, top + head[1]), (size // 2 + handle[0] // 2,
                  top + head[1] + handle[1]), 255, -1)
    return mask


def test_the_end_model_learns_which_end_is_up_and_is_chosen_when_it_tells_better():
    from handoverlib.transfer.ends import choose_end_rule, fit_end_model

    tools = {"a": _headed((60, 40), (16, 200)), "b": _headed((80, 30), (24, 240)), "c": _headed((50, 60), (12, 160)),
             "d": _headed((70, 50), (20, 220))}
    model = fit_end_model(tools)
    new = _headed((64, 45), (18, 190))
    assert model.p_up(reference_frame(new)) > 0.8 and model.p_up(reference_frame(new).turned(2)) < 0.2
    rule = choose_end_rule(tools)
    assert rule.accuracy["shape"] > 0.9 and rule.rule in ("shape", "evidence")
    assert rule.accuracy[rule.rule] == max(rule.accuracy.values())
    turned = cv2.rotate(new, cv2.ROTATE_180)
    assert abs(angular_difference(align_frame(turned, {"a": frame_template(reference_frame(tools["a"]))},
                                              end_model=model).frame.angle_deg, 180)) < 3


def _label(mask: np.ndarray, centre: tuple[int, int], side: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """``mask`` with a tag's label (its black square of ``side`` px and the quiet zone round it)
    stuck on at ``centre``, and the square's corners."""
    x, y = centre
    corners = np.array([[x + side / 2, y - side / 2], [x - side / 2, y - side / 2], [x - side / 2, y + side / 2],
                        [x + side / 2, y + side / 2]])
    label = side * 1.25 / 2
    tagged = mask.copy()
    cv2.rectangle(tagged, (int(x - label), int(y - label)), (int(x + label), int(y + label)), 255, -1)
    return tagged, corners


def test_the_tag_label_is_taken_off_a_thin_tool_and_its_outline_drawn_again_under_it():
    from handoverlib.transfer.frame import untagged_silhouette

    iou = lambda a, b: ((a > 0) & (b > 0)).sum() / ((a > 0) | (b > 0)).sum()  # noqa: E731
    tool = _headed((60, 40), (14, 220))
    tagged, corners = _label(tool, (200, 260))              # on the handle, four times its width
    assert iou(tagged, tool) < 0.75 and iou(untagged_silhouette(tagged, corners), tool) > 0.99
    # two handles under one label stay two (the gap between them is not filled)
    pliers = np.zeros((400, 400), np.uint8)
    cv2.rectangle(pliers, (170, 80), (186, 320), 255, -1)
    cv2.rectangle(pliers, (214, 80), (230, 320), 255, -1)
    tagged, corners = _label(pliers, (200, 200))
    assert iou(untagged_silhouette(tagged, corners), pliers) > 0.98
    # a label inside a wide object changes nothing; one at a bar's end is cut back to the bar's width
    can = np.zeros((400, 400), np.uint8)
    cv2.rectangle(can, (100, 80), (300, 320), 255, -1)
    tagged, corners = _label(can, (200, 200))
    assert iou(untagged_silhouette(tagged, corners), can) == 1.0
    bar = np.zeros((400, 400), np.uint8)
    cv2.rectangle(bar, (193, 60), (207, 330), 255, -1)
    tagged, corners = _label(bar, (200, 320))
    cleaned = untagged_silhouette(tagged, corners)
    # (the bar keeps its length through the label: where it ended under it cannot be seen)
    assert (cleaned[:, :185] == 0).all() and (cleaned[:, 216:] == 0).all() and iou(cleaned, bar) > 0.9
    assert not (cleaned & ~tagged).any()                     # nothing drawn outside the tagged mask
    with pytest.raises(ValueError, match="four"):
        untagged_silhouette(tagged, corners.T)


@pytest.mark.thesis_data
def test_the_thesis_objects_lose_their_labels_and_keep_their_shape(thesis_data):
    """On the author's reference masks the labels stand out of every thin tool (1.29-1.38 of the
    tag's side across): without them, the object is as wide through the label as just beside it."""
    from handoverlib.frames.objects import load_objects
    from handoverlib.transfer.frame import untagged_silhouette

    thin = 0
    for obj in load_objects(thesis_data / "objects").values():
        cleaned = untagged_silhouette(obj.mask, obj.tag_corners) > 0
        assert (cleaned & (obj.mask == 0)).sum() <= 0.03 * (obj.mask > 0).sum(), obj.name     # little drawn in
        top, bottom = int(obj.tag_corners[:, 1].min()), int(obj.tag_corners[:, 1].max())
        side = np.linalg.norm(obj.tag_corners[0] - obj.tag_corners[1])
        beside = [cleaned[y].sum() for y in (top - int(0.4 * side), bottom + int(0.4 * side))]
        if ((obj.mask > 0) & ~cleaned).sum() > 0.05 * (obj.mask > 0).sum():     # its label stood out of it
            thin += 1
            through = max(cleaned[y].sum() for y in range(top, bottom + 1))
            assert through <= 1.5 * max(beside) + 4, (obj.name, through, beside)
    assert thin >= 6


def test_circular_mean_wraps_and_the_robust_estimator_ignores_outliers(rng):
    assert abs(angular_difference(circular_mean([179.0, -179.0, 177.0]), 179.0)) < 1
    good = rng.normal(-90, 5, 80)
    outliers = rng.normal(-30, 5, 25)            # a second style, 60 degrees off
    angles = np.concatenate([good, outliers])
    robust = estimate_angle(angles, "robust")
    plain = estimate_angle(angles, "circular-mean")
    assert abs(angular_difference(robust.angle, -90)) < 2
    assert abs(angular_difference(plain.angle, -90)) > 10
    assert robust.inliers[:80].mean() > 0.95 and robust.inliers[80:].mean() < 0.1


def test_fit_setting_takes_the_medians_of_the_rotation_inliers(rng):
    n = 60
    table = pd.DataFrame({"object": "x", "rotation_deg": np.r_[rng.normal(0, 4, n), np.full(15, 120.0)],
                          "along": np.r_[rng.normal(-0.3, 0.02, n), np.full(15, 0.4)],
                          "across": np.r_[rng.normal(0.1, 0.02, n), np.full(15, -0.4)],
                          "area_share": 0.1, "across_fill": 0.8})
    robust, plain = fit_setting(table, "robust"), fit_setting(table, "circular-mean")
    assert robust.along == pytest.approx(-0.3, abs=0.02) and robust.n == n
    assert plain.along > -0.2 and plain.n == n + 15


def test_place_setting_puts_the_grasp_where_the_setting_says():
    frame = reference_frame(_shape(0))
    setting = Setting(rotation_deg=-90.0, along=0.3, across=0.0, area_share=0.1, across_fill=1.0)
    placed = place_setting(setting, frame)
    expected = frame.centre + 0.3 * frame.diagonal * frame.up
    assert np.allclose(placed.grasp_centre, expected, atol=1)
    assert placed.rotation_deg == pytest.approx(-90, abs=2)
    assert placed.receiver_box is not None                    # the part beyond the grasp, at the other end
    assert frame.to_frame(placed.receiver_box)[:, 0].max() < frame.to_frame(placed.grasp_box)[:, 0].min()
    assert frame.to_frame(placed.receiver_box)[:, 0].min() == pytest.approx(frame.along_range[0], abs=1)
    turned = place_setting(setting, align_frame(_shape(90), {"h": frame_template(frame)}).frame)
    assert turned.rotation_deg == pytest.approx(180, abs=3) or turned.rotation_deg == pytest.approx(-180, abs=3)


def test_a_grasp_placed_past_the_objects_end_holds_only_what_is_there():
    mask = np.zeros((300, 300), np.uint8)
    cv2.rectangle(mask, (140, 50), (159, 249), 255, -1)          # a 20 x 200 px bar, up the image
    frame = reference_frame(mask)
    inside = place_setting(Setting(rotation_deg=0.0, along=0.2, across=0.0, area_share=0.1, across_fill=1.0), frame)
    assert np.allclose(inside.grasp_centre, frame.centre + 0.2 * frame.diagonal * frame.up, atol=1)
    past = place_setting(Setting(rotation_deg=0.0, along=0.48, across=0.0, area_share=0.4, across_fill=2.0), frame)
    coords = frame.to_frame(past.grasp_box)
    assert coords[:, 0].max() == pytest.approx(frame.along_range[1], abs=1)     # ends at the bar's end
    assert np.ptp(coords[:, 1]) == pytest.approx(20, abs=1)                     # as wide as the bar, not 2x
    start = 0.48 * frame.diagonal - 0.4 * frame.area / 40 / 2                      # the band: 40 px long
    assert past.grasp_frame["along"] * frame.diagonal == pytest.approx((start + frame.along_range[1]) / 2, abs=1)
    assert np.ptp(coords[:, 0]) == pytest.approx(past.grasp_frame["along_extent"] * frame.diagonal, abs=0.5)
    turn = cv2.getRotationMatrix2D((150, 150), -33, 1.0)
    turned_mask = cv2.warpAffine(mask, turn, (300, 300), flags=cv2.INTER_NEAREST)
    turned = principal_frame(turned_mask)
    placed = place_setting(Setting(rotation_deg=0.0, along=0.48, across=0.0, area_share=0.4, across_fill=2.0), turned)
    along = turned.to_frame(placed.grasp_box)[:, 0]
    assert max(abs(along.max()), abs(along.min())) == pytest.approx(max(map(abs, turned.along_range)), abs=1.5)
    assert np.ptp(turned.to_frame(placed.grasp_box)[:, 1]) == pytest.approx(turned.width, abs=1.5)


def test_box_iou():
    box = cv2.boxPoints(((50, 50), (20, 40), 10))
    assert box_iou(box, box) == pytest.approx(1, abs=1e-3)
    assert box_iou(box, box + 100) == 0
    assert 0.3 < box_iou(box, box + (10, 0)) < 0.6


def _flat(depth_mm: float = 700.0) -> np.ndarray:
    return np.full((424, 512), depth_mm, np.float32)


def test_captures_without_depth_without_an_object_or_with_two_are_named_rejections():
    grey = np.full((424, 512, 3), 200, np.uint8)
    with pytest.raises(NoDepthError, match="depth reading"):
        object_mask(RGBDCapture(grey, np.zeros((424, 512), np.float32), "empty"))
    with pytest.raises(NoObjectError, match="no object"):
        object_mask(RGBDCapture(grey, _flat(), "table"))
    two = _flat()
    two[100:160, 60:200] -= 40
    two[250:310, 300:450] -= 40
    with pytest.raises(TwoObjectsError, match="2 separate objects"):
        object_mask(RGBDCapture(grey, two, "two"))
    one = _flat()
    one[100:160, 60:200] -= 40
    assert object_mask(RGBDCapture(grey, one, "one")).any()


def _mat_scene(rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The thesis's real shots, simplified: a pen-sized object in the middle of a board whose
    readings drift up to 10 mm above the table plane on one side (a warped board, a dark mat
    read deeper), a person's arm reaching in at the bottom edge over the floor beyond the table,
    and Kinect noise. Returns the colour, the depth and the object's true mask."""
    depth = _flat(700.0) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    yy, xx = np.mgrid[0:424, 0:512]
    depth -= np.clip((180 - np.hypot(xx - 90, yy - 150)) / 14, 0, None).astype(np.float32)    # a broad drift
    depth[380:, :] = 1500.0                                           # the floor beyond the table's edge
    depth[350:424, 150:330] = 620.0                                   # the arm, over the edge
    obj = np.zeros((424, 512), bool)
    obj[150:270, 250:266] = True
    depth[obj] -= 14.0
    colour = np.full((424, 512, 3), 60, np.uint8)
    colour[obj] = (40, 40, 190)
    return colour, depth, obj


def test_the_object_is_what_stands_out_of_the_table_around_it_not_a_drift_or_an_arm(rng):
    colour, depth, obj = _mat_scene(rng)
    capture = RGBDCapture(colour, depth, "mat")
    found = object_mask(capture) > 0
    assert (found & obj).sum() / (found | obj).sum() > 0.8
    from handoverlib.rgbd.segmentation import SegmentationConfig, segment_by_depth

    before = segment_by_depth(depth, SegmentationConfig(step_mm=0), colour=colour) > 0    # the largest region
    assert (before & obj).sum() < 0.1 * obj.sum()


def test_a_frame_around_the_object_gives_way_to_it(rng):
    depth = _flat(700.0) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    ring = np.zeros((424, 512), bool)
    ring[60:360, 80:430] = True
    ring[80:340, 100:410] = False
    depth[ring] -= 15.0                                   # a tray's rim, 15 mm, around...
    obj = np.zeros((424, 512), bool)
    obj[180:240, 200:330] = True
    depth[obj] -= 30.0                                    # ...the object in it
    found = object_mask(RGBDCapture(np.full((424, 512, 3), 90, np.uint8), depth, "tray")) > 0
    assert (found & obj).sum() / (found | obj).sum() > 0.8


def test_a_curved_object_keeps_what_lies_in_its_opening_and_a_patch_of_no_readings_is_not_an_object(rng):
    depth = _flat(700.0) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    horseshoe = np.zeros((424, 512), np.uint8)
    cv2.ellipse(horseshoe, (256, 212), (70, 60), 0, 200, 520, 1, 18)         # a C, open to the right
    horseshoe = horseshoe > 0
    depth[horseshoe] -= 20.0
    depth[205:220, 290:305] -= 10.0                       # a small thing lying in its opening
    grey = np.full((424, 512, 3), 120, np.uint8)
    found = object_mask(RGBDCapture(grey, depth, "horseshoe")) > 0
    assert (found & horseshoe).sum() / (found | horseshoe).sum() > 0.8
    pen = _flat(700.0) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    truth = np.zeros((424, 512), bool)
    truth[60:200, 80:94] = True
    pen[truth] -= 12.0
    pen[200:217, 248:265] = 0                             # a dark spot in the middle reads nothing
    found = object_mask(RGBDCapture(grey, pen, "pen")) > 0
    assert (found & truth).sum() / (found | truth).sum() > 0.8


def test_a_scene_sized_region_falls_back_to_the_middle_square_made_as_the_models_inputs(rng, monkeypatch):
    from handoverlib.rgbd.prepare import capture_input
    from handoverlib.rgbd.prepare import crop_box
    from handoverlib.transfer import predict
    from handoverlib.transfer.predict import central_object_mask, prepared_object_mask

    depth = _flat(700.0) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    # 40 mm: after the JPEG round trip the depth channel scatters by ~3 levels, and an object
    # at its threshold (25 mm, 9 levels) is read in scattered pixels the mask's opening drops
    depth[180:240, 200:320] -= 40.0
    colour = rng.integers(60, 90, (424, 512, 3), dtype=np.uint8)
    colour[180:240, 200:320] = (40, 40, 200)
    capture = RGBDCapture(colour, depth, "board")
    # the depth takes the whole scene (a board under the object, on a real shot)
    monkeypatch.setattr(predict, "segment_by_depth", lambda *a, **k: np.full(depth.shape, 255, np.uint8))
    monkeypatch.setattr(predict, "other_objects", lambda *a, **k: [])
    preprocessing = {"size": 227, "jpeg_quality": 70}
    mask = object_mask(capture, preprocessing=preprocessing)
    assert np.array_equal(mask, central_object_mask(capture, preprocessing))
    x0, y0 = crop_box(depth.shape, (256.0, 212.0), 227)
    expected = prepared_object_mask(capture_input(capture, (256.0, 212.0), preprocessing))
    assert np.array_equal(mask[y0:y0 + 227, x0:x0 + 227], expected) and expected.any()
    assert not np.array_equal(expected, prepared_object_mask(capture_input(capture, (256.0, 212.0), {"size": 227})))


def test_a_thin_object_broken_into_pieces_in_depth_is_one_object():
    colour = np.full((424, 512, 3), 200, np.uint8)
    colour[100:320, 250:262] = 60                      # a dark bar...
    depth = _flat()
    depth[100:320, 250:262] -= 4                       # ...read 4 mm high (under the 6 mm of depth)...
    for top in (100, 180, 260):                        # ...but for three pieces that stand out
        depth[top:top + 50, 250:262] -= 8
    mask = object_mask(RGBDCapture(colour, depth, "bar"))         # not TwoObjectsError
    on_bar = np.zeros(mask.shape, bool)
    on_bar[95:325, 245:267] = True
    assert (mask > 0).sum() > 600 and not ((mask > 0) & ~on_bar).any()


def test_a_broken_settings_file_is_a_named_error(tmp_path):
    path = tmp_path / "settings.json"
    with pytest.raises(SettingsFileError, match="no settings file"):
        load_settings(path)
    path.write_text("{not json")
    with pytest.raises(SettingsFileError, match="not a settings file"):
        load_settings(path)
    path.write_text(json.dumps({"format": "other"}))
    with pytest.raises(SettingsFileError, match="format"):
        load_settings(path)


@pytest.fixture(scope="module")
def learned(ci_study, ci_extraction):
    from handoverlib.classification.experiments import ClassificationConfig, prepare_data
    from handoverlib.classification.final import train_final

    truth = ci_study.truth("objects")
    classes = dict(zip(truth.loc[truth["training"], "object"], truth.loc[truth["training"], "class"]))
    classes = {o: c for o, c in classes.items() if c in ("A", "B")}
    config = ClassificationConfig(learner="descriptors", copies_per_photo=2, folds=2, epochs=2)
    data = prepare_data(ci_study, classes, {}, config, require_test=False, progress=False)
    model, _ = train_final(data, config, progress=False)
    settings = learn_settings(ci_extraction.samples, silhouettes(ci_study.objects.values()), classes)
    return model, data, config, settings


def test_settings_round_trip_and_the_class_settings_follow_the_twin(learned, tmp_path):
    *_, settings = learned
    path = settings.save(tmp_path / "settings.json")
    again = load_settings(path)
    assert again.classes == settings.classes and set(again.references) == set(settings.references)
    assert again.ends == settings.ends and set(settings.ends) == set(settings.classes)
    assert again.end_calibration == settings.end_calibration and settings.end_calibration.views > 0
    assert abs(angular_difference(settings.classes["A"].rotation_deg, -90)) < 15     # tools: head to the giver
    assert settings.classes["A"].along > 0.15                                         # held towards the head
    assert abs(settings.classes["B"].rotation_deg) < 15                                # containers upright
    valid = json.loads(path.read_text())
    for where, value, message in ((("references", "hammer", "template"), [[0.0]], "template"),
                                  (("classes", "A", "along"), 10 ** 400, "finite number"),
                                  (("classes", "A", "rotation_deg"), [1, 2], "finite number"),
                                  (("references", "hammer", "centre"), 5, "two finite numbers"),
                                  (("classes", "A", "n"), -1, "count"),
                                  (("ends",), [1], "end rule"),
                                  (("ends", "A", "right"), [0.5], "confidences, right and held_out"),
                                  (("end_calibration", "threshold"), "high", "threshold"),
                                  (("end_calibration", "knots"), [0.1, 0.2, 0.3], "knots and probabilities"),
                                  (("end_calibration",), {"knots": []}, "expected knots")):
        broken = json.loads(json.dumps(valid))
        parent = broken
        for key in where[:-1]:
            parent = parent[key]
        parent[where[-1]] = value
        path.write_text(json.dumps(broken))
        with pytest.raises(SettingsFileError, match=message):
            load_settings(path)


def test_evaluation_scores_every_test_capture_and_method(learned, ci_study, ci_extraction, tmp_path):
    from handoverlib.classification.final import save_trained
    from handoverlib.classification import load_model
    from handoverlib.transfer import (ERROR_COLUMNS, METHODS, evaluate_settings, segmentation_errors,
                                      summarise_segmentation)

    model, data, config, settings = learned
    saved = load_model(save_trained(tmp_path / "model.pt", model, data, config))
    evaluation = evaluate_settings(saved, settings, ci_study, progress=False)
    n = sum(len(p) for p in ci_study.captures("test").values())
    tagged = sum(len(p) for p in ci_study.captures("test-tagged").values())
    assert tagged == n                                      # every untagged scene shot again with its tag on
    errors = evaluation.errors
    assert list(errors.columns) == list(ERROR_COLUMNS) and len(errors) == (n + tagged) * len(METHODS)
    assert errors["rotation_error_deg"].between(0, 180).all() and errors["axis_error_deg"].between(0, 180).all()
    assert errors["grasp_iou"].between(0, 1).all()
    right = errors[errors["end_right"]]                     # the end chosen is the truth's: the same errors
    assert np.allclose(right["axis_error_deg"], right["rotation_error_deg"])
    assert np.allclose(right["axis_grasp_error_diag"], right["grasp_error_diag"])
    # with a tag the frame is the reference's, the end said and right; without, the shape's
    by_frame = errors[errors["method"] == "ours"].groupby("frame")
    assert by_frame.size()["tag"] >= 0.9 * tagged and by_frame.size()["shape"] >= n
    tag = errors[(errors["frame"] == "tag") & (errors["method"] == "ours")]
    assert tag["end_said"].all() and tag["end_right"].all() and tag["axis_error_deg"].median() < 5
    shape = errors[(errors["frame"] == "shape") & (errors["method"] == "ours")]
    said = shape[shape["end_said"]]
    assert len(said) < len(shape) or settings.end_calibration.threshold is not None
    summary = evaluation.summary()
    assert {"coverage", "committed_precision", "median_axis_error_deg"} <= set(summary.columns)
    assert summary.loc[("tag", "ours"), "coverage"] == 1.0
    assert summary.loc[("shape", "ours"), "coverage"] == pytest.approx(shape["end_said"].mean())
    shape_predictions = [p for p in evaluation.predictions if p.frame_source == "shape"]
    assert all(p.other_end is not None for p in shape_predictions if not p.end_said)
    known = evaluate_settings(saved, settings, ci_study, oracle="frame+class", progress=False).errors
    ours = known[known["method"] == "ours"]
    assert ours["rotation_error_deg"].median() < 15 and ours["grasp_error_diag"].median() < 0.25
    # the same predictions scored again: the oracle's numbers without predicting again, and
    # another estimator's settings placed in the same frames
    pd.testing.assert_frame_equal(evaluation.rescored(oracle="frame+class").errors, known)
    # a copy of the settings is placed again, in the frames found: the same numbers
    pd.testing.assert_frame_equal(evaluation.rescored(dataclasses.replace(settings)).errors, evaluation.errors)
    given = {c: dataclasses.replace(rule, accuracy={"given": 1.0}) for c, rule in settings.ends.items()}
    mean = learn_settings(ci_extraction.samples, silhouettes(ci_study.objects.values()), settings.object_class,
                          estimator="circular-mean", ends=given)
    assert mean.ends == given and mean.classes != settings.classes
    again = evaluation.rescored(mean)
    assert len(again.errors) == len(evaluation.errors) and not again.errors.equals(evaluation.errors)
    # scored again, the predictions are still those the first settings placed
    assert again.settings is settings
    pd.testing.assert_frame_equal(again.rescored().errors, evaluation.errors)
    # the segmentation against the true silhouettes; a capture without a prediction is NaN, not a score
    segmented = segmentation_errors(evaluation)
    untagged = [p for p in evaluation.predictions if not p.capture.endswith(" tagged")]
    assert len(segmented) == n and segmented["area_ratio"].notna().sum() == len(untagged)
    assert 0.5 < segmented["area_ratio"].median() < 2 and segmented["centre_error_diag"].median() < 0.2
    fewer = segmentation_errors(dataclasses.replace(evaluation, predictions=untagged[1:]))
    assert fewer["area_ratio"].isna().sum() == n - len(untagged) + 1
    assert summarise_segmentation(segmented)["captures"].sum() == n


def _settings_command(learned, tmp_path, captures, capsys, *extra):
    from handoverlib.classification.final import save_trained
    from handoverlib.workflow.cli import main

    model, data, config, settings = learned
    model_path = save_trained(tmp_path / "model.pt", model, data, config)
    settings.save(tmp_path / "settings.json")
    capsys.readouterr()
    status = main(["settings", "--model", str(model_path), "--draw", str(tmp_path / "drawn"), *extra,
                   *map(str, captures)])
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    return status, lines


def test_settings_command_on_a_twin_test_capture_draws_it(learned, ci_study, tmp_path, capsys):
    capture = ci_study.captures("test")["spoon"][0][0]
    status, lines = _settings_command(learned, tmp_path, [capture], capsys)
    assert status == 0 and len(lines) == 1
    line = lines[0]
    assert line["class"] in ("A", "B") and -180 < line["rotation_deg"] <= 180
    assert np.asarray(line["grasp"]["box_px"]).shape == (4, 2) and 0 <= line["end"]["confidence"] <= 1
    assert [p.name for p in (tmp_path / "drawn").iterdir()] == [f"{Path(capture).stem}.png"]
    _check_end(line, "shape")


def _check_end(line: dict, frame: str) -> None:
    """A settings line says how its frame was found and, for an end left to confirm, gives both ends."""
    assert line["frame"] == frame and 0 <= line["end"]["probability_right"] <= 1
    if line["end"]["said"]:
        assert line["confirm"] is None and "candidates" not in line
    else:
        assert "confirm" in line["confirm"] or "ask" in line["confirm"]
        first, other = line["candidates"]
        assert first["rotation_deg"] == line["rotation_deg"]
        assert abs(angular_difference(first["up_deg"], other["up_deg"] + 180)) < 0.05


def test_settings_command_on_a_tagged_twin_capture_takes_the_frame_from_the_tag(learned, ci_study, tmp_path, capsys):
    capture = ci_study.captures("test-tagged")["spoon"][0][0]
    status, lines = _settings_command(learned, tmp_path, [capture], capsys, "--objects",
                                      str(ci_study.root / "test-objects"))
    assert status == 0 and len(lines) == 1
    _check_end(lines[0], "tag")
    assert lines[0]["end"]["said"] and lines[0]["tag"] == 109
    truth = ci_study.truth("captures").set_index(["split", "object", "capture"]).loc[("test-tagged", "spoon", 0)]
    assert abs(angular_difference(lines[0]["object_frame"]["up_deg"], truth["up_deg"])) < 3


def test_drawings_are_named_by_their_captures_and_never_hidden():
    from handoverlib.workflow.commands import drawing_names

    assert drawing_names(["../shared/captures/registered/0.jpg", "data/spoon/registered/1.jpg"]) == {
        "../shared/captures/registered/0.jpg": "0", "data/spoon/registered/1.jpg": "1"}
    same_stem = drawing_names(["../../captures/registered/0.jpg", "/data/spoon/registered/0.jpg"])
    assert sorted(same_stem.values()) == ["captures_registered_0", "spoon_registered_0"]
    alike = drawing_names(["a b/0.jpg", "a_b/0.jpg", "../.hidden.jpg"])
    assert len(set(alike.values())) == 3 and not any(n.startswith(".") for n in alike.values())


@pytest.mark.thesis_data
def test_settings_command_on_a_real_capture(learned, thesis_data, tmp_path, capsys):
    capture = thesis_data / "captures" / "registered" / "0.jpg"
    missing = tmp_path / "registered" / "9.jpg"
    missing.parent.mkdir()
    missing.write_bytes(capture.read_bytes())                      # no depth beside it
    status, lines = _settings_command(learned, tmp_path, [capture, missing], capsys)
    assert status == 1
    by_capture = {Path(line["capture"]).name: line for line in lines}
    assert "class" in by_capture["0.jpg"] and "rejected" in by_capture["9.jpg"]
    assert len(list((tmp_path / "drawn").glob("*.png"))) == 1
    _check_end(by_capture["0.jpg"], "shape")


@pytest.mark.thesis_data
def test_settings_command_on_real_shots_with_and_without_a_readable_tag(learned, thesis_data, tmp_path, capsys):
    # shot 0 shows the knife's tag in its registered image, shot 1 shows none
    shots = [thesis_data / "captures" / "registered" / f"{k}.jpg" for k in (0, 1)]
    status, lines = _settings_command(learned, tmp_path, shots, capsys, "--objects", str(thesis_data / "objects"))
    assert status == 0
    by_capture = {Path(line["capture"]).name: line for line in lines}
    _check_end(by_capture["0.jpg"], "tag")
    assert by_capture["0.jpg"]["tag"] == 12 and by_capture["0.jpg"]["end"]["said"]
    _check_end(by_capture["1.jpg"], "shape")
