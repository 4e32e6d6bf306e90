"""Tag-free observation of known objects (issue 41): poses found, misses named, tracking."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from handoverlib.frames.objects import ObjectLibrary, ReferenceObject, mask_properties
from handoverlib.frames.tagless import (AMBIGUOUS_POSE, NO_OBJECT_FOUND, TaglessConfig, TaglessLocator,
                                        TaglessMiss, TaglessPose, label_region)
from handoverlib.synth.render import paste_warped, similarity_homography

WALL = (178, 196, 205)          # BGR beige, like the twin's wall


def reference(tag_id: int, parts, size: int = 500) -> tuple[ReferenceObject, np.ndarray]:
    """A reference object drawn from ``parts`` [(x0, y0, x1, y1, bgr)], with a tag label in its
    middle; returns it and its image without the label (what an untagged recording shows)."""
    image = np.zeros((size, size, 3), np.uint8)
    mask = np.zeros((size, size), np.uint8)
    for x0, y0, x1, y1, colour in parts:
        cv2.rectangle(image, (x0, y0), (x1, y1), colour, cv2.FILLED)
        cv2.rectangle(mask, (x0, y0), (x1, y1), 255, cv2.FILLED)
    plain = image.copy()
    c = size / 2
    corners = np.array([[c + 28, c - 28], [c - 28, c - 28], [c - 28, c + 28], [c + 28, c + 28]])
    label = label_region(mask.shape, corners)
    image[label > 0] = 255
    cv2.rectangle(image, (int(c - 28), int(c - 28)), (int(c + 28), int(c + 28)), (0, 0, 0), cv2.FILLED)
    cv2.rectangle(image, (int(c - 12), int(c - 20)), (int(c + 4), int(c + 8)), (255, 255, 255), cv2.FILLED)
    mask[label > 0] = 255
    obj = ReferenceObject(tag_id, f"object {tag_id}", image, mask, corners, corners.mean(axis=0),
                          corners.mean(axis=0), mask_properties(mask))
    return obj, plain


HAMMER = [(235, 70, 265, 330, (40, 40, 40)), (180, 60, 320, 110, (150, 150, 150)), (232, 330, 268, 440, (40, 40, 200))]
SCREWDRIVER = [(240, 60, 260, 300, (60, 200, 230)), (230, 300, 270, 440, (200, 90, 30))]
BAR = [(215, 100, 285, 400, (60, 140, 60))]                       # symmetric under a half turn


@pytest.fixture(scope="module")
def library():
    objs = {2: reference(2, HAMMER), 3: reference(3, SCREWDRIVER), 4: reference(4, BAR)}
    return ObjectLibrary({k: v[0] for k, v in objs.items()}), {k: v[1] for k, v in objs.items()}


@pytest.fixture(scope="module")
def locator(library):
    return TaglessLocator(library[0], TaglessConfig(method="colour"))


def frame_with(library, tag_id: int, deg: float, scale: float = 0.58, at=(960, 600), rng=None):
    """A 1080p frame of the wall with the untagged object turned by ``deg`` about its tag place."""
    rng = rng or np.random.default_rng(0)
    objects, plain = library
    obj = objects[tag_id]
    frame = np.empty((1080, 1920, 3), np.uint8)
    frame[:] = WALL
    frame = np.clip(frame + rng.normal(0, 2, frame.shape), 0, 255).astype(np.uint8)
    H = similarity_homography(np.radians(deg), scale, obj.tag_centre, at)
    return paste_warped(frame, plain[tag_id], obj.mask, H), H


def angle_error(rad: float, deg: float) -> float:
    return abs((np.degrees(rad) - deg + 180) % 360 - 180)


@pytest.mark.parametrize("deg", [0, 37, -100, 160])
@pytest.mark.parametrize("tag_id", [2, 3])
def test_turned_object_found_at_its_pose(library, locator, tag_id, deg):
    frame, H = frame_with(library, tag_id, deg, scale=0.55 if tag_id == 2 else 0.62)
    pose = locator.locate(frame)
    assert isinstance(pose, TaglessPose), pose
    assert pose.tag_id == tag_id
    assert angle_error(pose.rotation, deg) < 3.0
    centre = np.array([250.0, 250.0, 1.0])
    found, true = pose.homography @ centre, H @ centre
    # the scale is the prior's unless refined (TaglessConfig.refine): the label's place is off by
    # up to (scale error) x (its distance from the silhouette's centroid)
    assert np.hypot(*(found[:2] / found[2] - true[:2] / true[2])) < 15.0


def test_frame_without_object_is_a_named_miss(locator):
    frame = np.empty((1080, 1920, 3), np.uint8)
    frame[:] = WALL
    result = locator.locate(frame)
    assert isinstance(result, TaglessMiss)
    assert result.reason == NO_OBJECT_FOUND


def test_small_frame_is_a_named_miss(locator):
    assert locator.locate(np.zeros((100, 100, 3), np.uint8)).reason == "frame-too-small"


@pytest.mark.parametrize("deg", [20, -65])
def test_symmetric_object_ambiguous_or_right_modulo_half_turn(library, locator, deg):
    frame, _ = frame_with(library, 4, deg)
    result = locator.locate(frame)
    if isinstance(result, TaglessMiss):
        assert result.reason == AMBIGUOUS_POSE
    else:
        assert result.tag_id == 4
        assert min(angle_error(result.rotation, deg), angle_error(result.rotation, deg + 180)) < 3.0


def test_tracking_from_previous_pose(library, locator):
    first, _ = frame_with(library, 2, 30)
    pose = locator.locate(first)
    assert isinstance(pose, TaglessPose) and pose.tag_id == 2
    second, _ = frame_with(library, 2, 36, at=(975, 605), rng=np.random.default_rng(1))
    tracked = locator.locate(second, previous=pose)
    assert isinstance(tracked, TaglessPose) and tracked.tag_id == 2
    assert angle_error(tracked.rotation, 36) < 3.0


def test_tracking_reidentifies_after_a_change_of_object(library, locator):
    first, _ = frame_with(library, 2, 30)
    pose = locator.locate(first)
    other, _ = frame_with(library, 3, -50)
    result = locator.locate(other, previous=pose)
    assert isinstance(result, TaglessPose) and result.tag_id == 3
    assert angle_error(result.rotation, -50) < 3.0


def test_label_pixels_never_in_the_colour_model(library):
    objects, _ = library
    config = TaglessConfig()
    loc = TaglessLocator(objects, config)
    ref = loc.references[3]
    # the label is white and black: neither colour is on the screwdriver, so neither has a share
    from handoverlib.frames.tagless import _lab_index
    white_black = _lab_index(np.array([[[255, 255, 255], [0, 0, 0]]], np.uint8), config.colour_bins).ravel()
    assert ref.colour[white_black].max() == 0.0


@pytest.fixture(scope="session")
def tagfree_study():
    """The ci profile's tag-free twin: the one notebook 08 made (the runner's test runs first),
    generated here when missing or stale."""
    from conftest import WORKSPACE
    from handoverlib.study import Study
    from handoverlib.workflow.profiles import load_profile, prepare_tagfree_twin

    return Study.open(prepare_tagfree_twin(load_profile("ci", WORKSPACE), progress=False))


@pytest.mark.slow
def test_tagfree_twin_frames(tagfree_study):
    """Handover moments of the objects with colour and an asymmetric outline: mostly found, and
    what is found is right (the whole-twin numbers are tools/tagless_eval.py's)."""
    from handoverlib.study.observation import read_study_frame
    from handoverlib.synth.evaluate import angle_difference

    truth = tagfree_study.truth("frames")
    rows = truth[(truth["phase"] == "moment") & truth["object"].isin(["brush", "knife", "scissors"])]
    locator = TaglessLocator(tagfree_study.objects)
    located = right = 0
    for _, t in rows.iterrows():
        result = locator.locate(read_study_frame(tagfree_study, t["session"], t["frame"]))
        if isinstance(result, TaglessPose):
            located += 1
            right += int(result.tag_id == t["tag_id"]
                         and angle_difference(np.degrees(result.rotation), t["rotation_deg"]) <= 10)
    assert located >= 0.5 * len(rows)
    assert right >= 0.8 * located


# ----------------------------------------------------------------------------- template method
@pytest.fixture(scope="module")
def template_locator(library):
    return TaglessLocator(library[0], TaglessConfig(method="template"))


def test_template_finds_a_turned_scaled_reference(library, template_locator):
    frame, H = frame_with(library, 2, 37, scale=0.6)
    pose = template_locator.locate(frame)
    assert isinstance(pose, TaglessPose), pose
    assert pose.tag_id == 2
    assert angle_error(pose.rotation, 37) < 2.0
    centre = np.array([250.0, 250.0, 1.0])
    found, true = pose.homography @ centre, H @ centre
    assert np.hypot(*(found[:2] / found[2] - true[:2] / true[2])) < 4.0


@pytest.mark.parametrize("deg", [-100, 160])
def test_template_keeps_the_ends_of_an_asymmetric_object(library, template_locator, deg):
    frame, _ = frame_with(library, 3, deg, scale=0.64)
    pose = template_locator.locate(frame)
    assert isinstance(pose, TaglessPose), pose
    assert pose.tag_id == 3
    assert angle_error(pose.rotation, deg) < 2.0          # not deg + 180


def test_template_empty_frame_is_a_named_miss(template_locator):
    frame = np.empty((1080, 1920, 3), np.uint8)
    frame[:] = WALL
    result = template_locator.locate(frame)
    assert isinstance(result, TaglessMiss)
    assert result.reason == NO_OBJECT_FOUND


def test_template_tracking_from_previous_pose(library, template_locator):
    first, _ = frame_with(library, 2, 30)
    pose = template_locator.locate(first)
    assert isinstance(pose, TaglessPose) and pose.tag_id == 2
    second, _ = frame_with(library, 2, 38, at=(975, 605), rng=np.random.default_rng(1))
    tracked = template_locator.locate(second, previous=pose)
    assert isinstance(tracked, TaglessPose) and tracked.tag_id == 2
    assert angle_error(tracked.rotation, 38) < 2.0
    other, _ = frame_with(library, 3, -50)
    result = template_locator.locate(other, previous=tracked)      # the object changed: searched afresh
    assert isinstance(result, TaglessPose) and result.tag_id == 3
    assert angle_error(result.rotation, -50) < 2.0


def test_template_method_is_a_setting():
    from handoverlib.errors import SettingsError
    assert TaglessConfig().method == "segment"
    with pytest.raises(SettingsError):
        TaglessConfig(method="edges")


# ----------------------------------------------------------------------------- segment method
SLEEVE = (120, 60, 90)          # BGR purple
HAND = (120, 160, 205)          # BGR skin, inside the thesis's YCrCb range


def wall_frame(rng) -> np.ndarray:
    frame = np.empty((1080, 1920, 3), np.uint8)
    frame[:] = WALL
    return np.clip(frame + rng.normal(0, 2, frame.shape), 0, 255).astype(np.uint8)


def held_frame(library, tag_id: int, deg: float, *, scale: float = 0.6, at=(960, 640), seed: int = 0,
               opacity: float = 1.0):
    """A frame of the wall with the untagged object pasted (``opacity`` < 1: see-through), an arm
    reaching it from the left edge of the frame and a hand over one end; and the wall alone."""
    rng = np.random.default_rng(seed)
    objects, plain = library
    obj = objects[tag_id]
    room = wall_frame(rng)
    H = similarity_homography(np.radians(deg), scale, obj.tag_centre, at)
    end = cv2.perspectiveTransform(np.array([[[250.0, 420.0]]]), H)[0, 0]
    frame = room.copy()
    cv2.line(frame, (0, int(end[1]) + 40), (int(end[0]), int(end[1])), SLEEVE, 34, cv2.LINE_AA)
    frame = paste_warped(frame, plain[tag_id], (obj.mask * opacity).astype(np.uint8), H)
    cv2.ellipse(frame, (int(end[0]), int(end[1])), (16, 26), deg, 0, 360, HAND, cv2.FILLED, cv2.LINE_AA)
    return frame, H, room


@pytest.fixture(scope="module")
def segment_locator(library):
    return TaglessLocator(library[0], TaglessConfig())


def test_foreground_parts_split_object_hand_and_arm(library, segment_locator):
    from handoverlib.frames.background import foreground_parts
    frame, H, room = held_frame(library, 2, 25)
    window, background = segment_locator.search_window(frame), segment_locator.search_window(room)
    parts = foreground_parts(window, background)
    x0, y0 = segment_locator._window(frame)[:2]
    true = cv2.warpPerspective(library[0][2].mask, np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1.0]]) @ H,
                               (window.shape[1], window.shape[0])) > 127
    visible = true & ~parts.skin
    iou = (parts.object & visible).sum() / (parts.object | visible).sum()
    assert iou > 0.85, iou
    assert parts.arms[:, :10].any() and not (parts.arms & true & ~parts.skin).sum() > 0.02 * true.sum()
    assert parts.skin.any()


def test_foreground_grows_from_edges_into_a_faint_object():
    """Hysteresis: a faint object (about 10 from the room) stands out where it is joined to its
    strong edge, faint specks on their own do not; without growing only the edge stands out."""
    from handoverlib.frames.background import blurred_lab, foreground_parts
    rng = np.random.default_rng(5)
    room = wall_frame(rng)[:200, :300]
    window = room.copy()
    lab_room = blurred_lab(room, 0.5)[100, 150]
    cv2.rectangle(window, (100, 60), (180, 140), (158, 176, 186), cv2.FILLED)    # faint body
    cv2.rectangle(window, (100, 60), (180, 140), (60, 60, 60), 3)                # strong edge
    cv2.circle(window, (40, 40), 6, (158, 176, 186), cv2.FILLED)                 # a faint speck alone
    body = blurred_lab(window, 0.5)[100, 140]
    assert 8 < np.linalg.norm(body - lab_room) < 15
    plain = foreground_parts(window, room, (), border=0)
    grown = foreground_parts(window, room, (), border=0, grow_threshold=7.0)
    assert not plain.object[90:110, 130:150].any()
    assert grown.object[70:130, 110:170].all()
    assert not grown.object[30:50, 30:50].any()


def test_an_arms_grown_rim_goes_with_the_arm():
    """Growing takes an arm's anti-aliased rim too; it goes with the arm, not the object."""
    from handoverlib.frames.background import foreground_parts
    rng = np.random.default_rng(6)
    room = wall_frame(rng)[:200, :300]
    window = room.copy()
    cv2.line(window, (0, 100), (200, 104), (60, 40, 30), 14, cv2.LINE_AA)       # an arm from the border
    window = cv2.GaussianBlur(window, (0, 0), 1.0)                                # the camera's blur
    parts = foreground_parts(window, room, (), border=6, grow_threshold=6.0)
    assert parts.arms[100, 100]
    # with only the 1-px rim of the threshold, 354 px along this arm were left to the object
    assert parts.object.sum() < 100, np.argwhere(parts.object)[:5]


def test_median_background_is_the_room(library):
    from handoverlib.frames.background import median_background
    rng = np.random.default_rng(3)
    room = wall_frame(rng)[:200, :300]
    frames = []
    for i in range(5):
        f = room.copy()
        cv2.rectangle(f, (20 + 50 * i, 50), (60 + 50 * i, 120), (30, 30, 200), cv2.FILLED)
        frames.append(f)
    assert np.abs(median_background(frames).astype(int) - room).max() <= 1
    with pytest.raises(ValueError):
        median_background([])
    with pytest.raises(ValueError):
        median_background([room, room[:100]])


@pytest.mark.parametrize("deg", [0, 37, -100, 160])
@pytest.mark.parametrize("tag_id", [2, 3])
def test_segment_finds_a_held_object_at_its_pose(library, segment_locator, tag_id, deg):
    frame, H, room = held_frame(library, tag_id, deg)
    pose = segment_locator.locate(frame, background=segment_locator.search_window(room))
    assert isinstance(pose, TaglessPose), pose
    assert pose.tag_id == tag_id
    assert angle_error(pose.rotation, deg) < 2.0
    centre = np.array([250.0, 250.0, 1.0])
    found, true = pose.homography @ centre, H @ centre
    # a thin shaft whose handle is under the hand is held in place along its axis only by its
    # tip: the screwdriver's tag place comes out up to 14 px along it
    assert np.hypot(*(found[:2] / found[2] - true[:2] / true[2])) < (4.0 if tag_id == 2 else 16.0)


def test_segment_finds_a_see_through_object(library, segment_locator):
    frame, _, room = held_frame(library, 4, 50, opacity=0.45)          # a green glass bar
    background = segment_locator.search_window(room)
    pose = segment_locator.locate(frame, background=background)
    assert isinstance(pose, TaglessPose) and pose.tag_id == 4, pose
    assert angle_error(pose.rotation, 50) < 2.0
    opaque = TaglessLocator(library[0], TaglessConfig(segment_min_opacity=1.0))
    assert isinstance(opaque.locate(frame, background=background), TaglessMiss)


@pytest.mark.parametrize("deg", [20, -65, 130])
def test_segment_gives_a_symmetric_object_its_upright_turn(library, segment_locator, deg):
    assert segment_locator.templates[4].symmetric and not segment_locator.templates[2].symmetric
    frame, _, room = held_frame(library, 4, deg)
    pose = segment_locator.locate(frame, background=segment_locator.search_window(room))
    assert isinstance(pose, TaglessPose) and pose.tag_id == 4, pose
    upright = (deg + 90) % 180 - 90           # the turn within +-90 deg of the reference's
    assert abs(np.degrees(pose.rotation)) <= 90.0
    assert angle_error(pose.rotation, upright) < 2.0


def test_segment_misses_are_named(library, segment_locator):
    room = wall_frame(np.random.default_rng(5))
    background = segment_locator.search_window(room)
    result = segment_locator.locate(room, background=background)
    assert isinstance(result, TaglessMiss) and result.reason == NO_OBJECT_FOUND
    unknown = room.copy()
    cv2.circle(unknown, (960, 640), 60, (200, 60, 200), cv2.FILLED)         # a round thing of no known colour
    result = segment_locator.locate(unknown, background=background)
    assert isinstance(result, TaglessMiss) and result.reason == NO_OBJECT_FOUND, result
    with pytest.raises(ValueError, match="differ in size"):
        segment_locator.locate(room, background=background[:50])


def test_a_single_shot_is_searched_in_the_room_it_shows(library, segment_locator):
    # no background: the room is estimated from the frame itself (its median over a square twice
    # the largest object's size), the arm and hand taken off as with a recording's background
    for tag_id, deg in ((2, 37), (3, -100)):
        frame, H, _ = held_frame(library, tag_id, deg, seed=4)
        pose = segment_locator.locate(frame)
        assert isinstance(pose, TaglessPose) and pose.tag_id == tag_id, pose
        assert angle_error(pose.rotation, deg) < 2.0
    empty = wall_frame(np.random.default_rng(6))
    assert segment_locator.locate(empty).reason == NO_OBJECT_FOUND


def test_occluded_pixels_count_as_a_hand(library, segment_locator):
    frame, H, room = held_frame(library, 2, 37)
    label = label_region(frame.shape, cv2.perspectiveTransform(library[0][2].tag_corners.reshape(-1, 1, 2), H)
                         .reshape(4, 2)) > 0
    painted = frame.copy()
    painted[label] = (255, 0, 255)                  # something over the object, of no known colour
    assert isinstance(segment_locator.locate(painted), TaglessPose)
    pose = segment_locator.locate(painted, occluded=label)
    assert isinstance(pose, TaglessPose) and pose.tag_id == 2 and angle_error(pose.rotation, 37) < 2.0
    with pytest.raises(ValueError, match="occluded"):
        segment_locator.locate(painted, occluded=label[:100])


def test_room_background_is_the_room_behind_the_object():
    from handoverlib.frames.background import room_background
    rows, cols = 240, 320
    gradient = np.linspace(90, 170, cols)[None, :, None] * np.ones((rows, 1, 3))
    room = np.clip(gradient + [0, 10, 20], 0, 255).astype(np.uint8)
    shot = room.copy()
    cv2.rectangle(shot, (150, 60), (170, 180), (30, 30, 220), cv2.FILLED)          # 21 x 121 px
    estimate = room_background(shot, largest_object=40 * 40.0)
    inside = np.abs(estimate[60:181, 150:171].astype(int) - room[60:181, 150:171]).max()
    assert inside <= 12, inside
    assert np.abs(room_background(room, 40 * 40.0)[40:200, 40:280].astype(int) - room[40:200, 40:280]).max() <= 3


def test_largest_groups_joins_the_parts_a_hand_splits():
    from handoverlib.frames.background import largest_groups
    mask = np.zeros((100, 200), bool)
    mask[40:60, 10:50] = mask[40:60, 70:120] = True          # an object split by a hand
    mask[5:8, 180:190] = True                                # a speck of the room
    hand = np.zeros_like(mask)
    hand[35:65, 50:70] = True
    apart = largest_groups(mask, 2, 3)
    assert [g.sum() for g in apart] == [1000, 800, 30]
    joined = largest_groups(mask, 2, 3, hidden=hand)
    assert [g.sum() for g in joined] == [1800, 30]
    assert largest_groups(np.zeros_like(mask), 2, 3) == []


def test_an_arm_coloured_part_beyond_the_hand_is_the_objects():
    from handoverlib.frames.background import foreground_parts
    room = np.full((200, 300, 3), WALL, np.uint8)
    window = room.copy()
    cv2.rectangle(window, (0, 90), (120, 110), SLEEVE, cv2.FILLED)           # the arm, from the edge
    cv2.ellipse(window, (135, 100), (15, 22), 0, 0, 360, HAND, cv2.FILLED)   # its hand
    cv2.rectangle(window, (160, 95), (230, 105), SLEEVE, cv2.FILLED)        # a blade the sleeve's colour
    parts = foreground_parts(window, room)
    assert parts.arms[100, 5] and parts.arms[100, 100]
    assert parts.object[100, 200] and not parts.arms[100, 200]


def test_a_shadow_is_not_the_object():
    from handoverlib.frames.background import foreground_parts
    room = np.full((120, 160, 3), (60, 70, 55), np.uint8)                   # a dark green mat
    window = room.copy()
    cv2.rectangle(window, (40, 30), (80, 90), (40, 120, 230), cv2.FILLED)   # an orange object
    window[30:90, 30:40] = (30, 36, 28)                                     # its shadow
    plain = foreground_parts(window, room, (), border=0)
    shaded = foreground_parts(window, room, (), border=0, shadow_chroma=10.0)
    assert plain.object[60, 35] and not shaded.object[60, 35] and not shaded.foreground[60, 35]
    assert shaded.object[60, 60]


def test_segment_tracks_the_previous_pose(library, segment_locator):
    frame, _, room = held_frame(library, 2, 30)
    background = segment_locator.search_window(room)
    pose = segment_locator.locate(frame, background=background)
    second, _, _ = held_frame(library, 2, 33, at=(966, 644), seed=1)
    tracked = segment_locator.locate(second, previous=pose, background=background)
    assert isinstance(tracked, TaglessPose) and tracked.tag_id == 2
    assert angle_error(tracked.rotation, 33) < 2.0
    other, _, _ = held_frame(library, 3, -50, seed=2)
    result = segment_locator.locate(other, previous=tracked, background=background)
    assert isinstance(result, TaglessPose) and result.tag_id == 3
    assert angle_error(result.rotation, -50) < 2.0


# ----------------------------------------------------------------------------- into the extraction
def test_a_located_object_runs_the_tag_paths_chain_with_its_pose(library, locator, detector):
    from handoverlib.frames.extract import Observation, Rejection, RejectionReason, locate_object
    from handoverlib.frames.tagless import observe_tagless, pose_as_tag

    objects = library[0]
    frame, H = frame_with(library, 3, 37, scale=0.62)
    pose = locator.locate(frame)
    assert isinstance(pose, TaglessPose), pose
    tag = pose_as_tag(pose, objects[3])
    assert tag.tag_id == 3 and np.allclose(tag.corners, cv2.perspectiveTransform(
        objects[3].tag_corners.reshape(-1, 1, 2), pose.homography).reshape(4, 2))
    located = locate_object(frame, objects, detector, tags=[tag])
    assert abs(np.degrees(located.rotation - pose.rotation)) < 1e-4          # the pose's rotation
    assert np.allclose(located.homography, pose.homography / pose.homography[2, 2], rtol=1e-5, atol=1e-4)
    analysis, tracked = observe_tagless(frame, locator, objects, detector)
    assert tracked is not None and tracked.tag_id == 3
    # the chain's own result (an observation, or no-skin), from the pose located
    assert isinstance(analysis.result, Observation) or analysis.result.reason == RejectionReason.NO_SKIN
    assert analysis.pose is not None and abs(analysis.pose.rotation - pose.rotation) < 1e-6
    empty = np.full((1080, 1920, 3), WALL, np.uint8)
    missed, none = observe_tagless(empty, locator, objects, detector)
    assert none is None and missed.result.reason == RejectionReason.NO_OBJECT_FOUND and missed.pose is None


def test_the_tagless_observation_refuses_what_reads_tags():
    from handoverlib.errors import SettingsError
    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.settings import StudyExtractionConfig

    StudyExtractionConfig(observation="tagless")
    for options in ({"decode": "partial"}, {"tag_search": "coarse"},
                    {"frame": ExtractionConfig(convention="thesis-code")}):
        with pytest.raises(SettingsError, match="tagless"):
            StudyExtractionConfig(observation="tagless", **options)


def test_a_tagless_profile_takes_the_corrected_convention(tmp_path):
    from handoverlib.errors import SettingsError
    from handoverlib.workflow.profiles import ProfileConfig

    assert ProfileConfig(observation="tagless").observation == "tagless"
    with pytest.raises(SettingsError, match="tagless"):
        ProfileConfig(observation="tagless", convention="thesis-code")


@pytest.mark.slow
def test_the_tag_free_twin_extracted_without_tags(tagfree_study, tmp_path):
    """``observation="tagless"`` end to end: every frame a row, misses named, the samples the
    tag path's columns, the same tables with one worker and two."""
    import pandas as pd

    from handoverlib.frames.extract import RejectionReason
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig

    settings = StudyExtractionConfig(observation="tagless")
    sessions = tagfree_study.sessions[:1]
    one = extract_study(tagfree_study, tmp_path / "one", settings, workers=1, progress=False)
    two = extract_study(tagfree_study, tmp_path / "two", settings, workers=2, progress=False)
    pd.testing.assert_frame_equal(one.frames, two.frames)
    frames = sum(len(s.frames()) for s in tagfree_study.sessions)
    assert len(one.frames) == frames and sessions
    reasons = set(one.frames["reason"].dropna()) - {""}
    assert reasons <= {r.value for r in RejectionReason}
    assert {RejectionReason.NO_OBJECT_FOUND.value, RejectionReason.AMBIGUOUS_POSE.value} & reasons
    assert len(one.samples) > 0 and {"object", "rotation_deg", "grasp_cx", "tag_x0"} <= set(one.samples.columns)
    truth = tagfree_study.truth("frames").set_index(["session", "frame"])
    true = truth.loc[list(zip(one.samples["session"], one.samples["frame"]))]
    # the "segment" method with each session's background (the colour method, which runs without
    # one, names 0.8 of them right and observes under half the moments)
    assert (one.samples["object"].to_numpy() == true["object"].to_numpy()).mean() >= 0.95
    error = np.abs((one.samples["rotation_deg"].to_numpy() - true["rotation_deg"].to_numpy() + 180) % 360 - 180)
    assert np.median(error) < 3.0
    moments = truth.index[truth["phase"] == "moment"]
    observed = one.frames.set_index(["session", "frame"]).loc[moments, "status"] == "observation"
    assert observed.mean() >= 0.65, observed.mean()


def test_a_sessions_background_frames_are_spread_over_it():
    from handoverlib.study.extraction import _background_names
    from handoverlib.study.settings import StudyExtractionConfig

    names = [f"{i:05d}.jpg" for i in range(200)]
    picked = _background_names(names, StudyExtractionConfig(observation="tagless"))
    assert len(picked) == 25 and picked[0] == names[0] and picked[-1] == names[-1]
    gaps = np.diff([names.index(n) for n in picked])
    assert gaps.min() >= 8 and gaps.max() <= 9
    assert _background_names(names[:10], StudyExtractionConfig(observation="tagless")) == tuple(names[:10])
    assert _background_names(names, StudyExtractionConfig()) == ()               # the tag path has none
    colour = StudyExtractionConfig(observation="tagless", tagless=TaglessConfig(method="colour"))
    assert _background_names(names, colour) == ()


# ----------------------------------------------------------------------------- the thesis's real frames
def test_drawn_tag_outline_is_found():
    from handoverlib.synth.tagless import drawn_tag_corners
    frame = np.full((300, 400, 3), WALL, np.uint8)
    corners = np.array([[180.0, 120.0], [220.0, 124.0], [216.0, 164.0], [176.0, 160.0]])
    p = [tuple(int(v) for v in c) for c in corners]
    # the author's draw_detections: sides in green, red and blue, the id in (255, 153, 0)
    cv2.line(frame, p[0], p[1], (0, 255, 0), 2)
    cv2.line(frame, p[0], p[3], (0, 0, 255), 2)
    cv2.line(frame, p[1], p[2], (255, 0, 0), 2)
    cv2.line(frame, p[2], p[3], (255, 0, 0), 2)
    cv2.putText(frame, "7", (192, 150), cv2.FONT_HERSHEY_SCRIPT_SIMPLEX, 1.0, (255, 153, 0), 2)
    found = drawn_tag_corners(frame)
    assert found is not None
    nearest = [np.min(np.linalg.norm(found - c, axis=1)) for c in corners]
    assert max(nearest) < 3.0, found
    assert drawn_tag_corners(np.full((300, 400, 3), WALL, np.uint8)) is None


@pytest.mark.thesis_data
@pytest.mark.slow
def test_real_shots_found_without_their_tags(thesis_data, thesis_objects):
    """The thesis's Kinect shots, their labels painted over: the objects found are the right
    ones, at the tag's rotation (what was measured when the single-shot search came in: 16 of
    the 25 shots with a readable tag, each within 0.7 deg)."""
    from handoverlib.synth.tagless import real_shots_without_tags
    shots, panels = real_shots_without_tags(thesis_data / "captures", thesis_objects)
    compared = shots[shots["tag_found"] & shots["in_library"]]
    assert len(compared) == 25 and not shots["in_library"].all()
    located = compared[compared["located"]]
    assert len(located) >= 14 and len(panels) == len(located)
    assert (located["found_object"] == located["object"]).all()
    assert located["rotation_diff_deg"].max() < 5.0
    assert set(compared.loc[~compared["located"], "reason"].str.split(":").str[0]) <= {NO_OBJECT_FOUND, AMBIGUOUS_POSE}


@pytest.mark.thesis_data
def test_the_bottle_found_in_its_figure_frame(thesis_data, thesis_objects):
    from handoverlib.synth.tagless import figure_frames_without_tags
    found, panels = figure_frames_without_tags(thesis_data / "figure-frames", thesis_objects)
    assert list(found["frame"]) == ["3", "4", "5", "8", "9"] and len(panels) == 5
    bottle = found.set_index("frame").loc["3"]
    assert bottle["located"] and bottle["found_object"] == "bottle"
    assert all(p.outlines for p, _ in panels[:1])


def test_touching_hands_are_two_hands_without_a_tag():
    import pandas as pd

    from handoverlib.study.extraction import handover_moments
    from handoverlib.study.settings import StudyExtractionConfig

    # one session, one object held still: a one-hand grasp of about 1000 px, then two hands
    # touching in one region of 2600 px (no second region), then the receiver's grasp
    areas = [1000, 980, 1020, 1010, 2600, 2500, 990]
    frames = pd.DataFrame({"session": "s", "frame": [f"{i:05d}.jpg" for i in range(len(areas))],
                           "status": "observation", "tag_id": 3, "tag_cx": 500.0, "tag_cy": 400.0,
                           "second_region_ratio": 0.0, "grasp_area": [float(a) for a in areas]})
    tag = handover_moments(frames, StudyExtractionConfig())
    assert (tag == "").all()                         # the tag path's filter cannot see them
    tagless = handover_moments(frames, StudyExtractionConfig(observation="tagless"))
    assert list(tagless) == ["", "", "", "", "two-hands", "two-hands", "receiver-grasp"]
    off = handover_moments(frames, StudyExtractionConfig(observation="tagless", merged_hands_ratio=0))
    assert (off == "").all()
