"""Per-frame extraction: known warps recovered, bad inputs rejected by name."""
import numpy as np
import pytest

from handoverlib.frames.extract import (ExtractionConfig, Observation, ObjectPose, Rejection,
                                 RejectionReason, extract_frame, extract_frame_file, locate_object)
from handoverlib.imageio import decode_image
from handoverlib.synth.render import SKIN_BGR, encode_jpeg, paste_warped, similarity_homography, tag_marker
from handoverlib.frames.tags import TagDetection

ROTATIONS = range(0, 360, 15)
SCALES = (0.5, 0.85, 1.2)


def background(rng, shape=(1080, 1920, 3)):
    return (rng.integers(0, 40, shape, dtype=np.uint8) + 70).astype(np.uint8)


def render(obj, deg, scale, rng, patch=None, quality=85):
    """A 1080p JPEG-degraded frame with ``obj`` rotated by ``deg`` and its tag inside the ROI.

    ``patch`` = (x, y, w, h) paints a skin-coloured rectangle on the object in reference pose.
    """
    image = obj.image.copy()
    if patch is not None:
        x, y, w, h = patch
        image[y:y + h, x:x + w] = SKIN_BGR
    tag_at = (rng.uniform(860, 1060), rng.uniform(520, 760))
    H = similarity_homography(np.radians(deg), scale, obj.tag_centre, tag_at,
                              perspective=tuple(rng.uniform(-3e-5, 3e-5, 2)))
    return decode_image(encode_jpeg(paste_warped(background(rng), image, obj.mask, H), quality))


def angle_error(rad, deg):
    return abs((np.degrees(rad) - deg + 180) % 360 - 180)


def rotation_errors(objects, detector, rng):
    """Rotation error (deg) of every convention on 24 rotations x 3 scales, objects in turn."""
    errors = {"corrected": [], "thesis-code": []}
    ids = list(objects)
    for i, (deg, scale) in enumerate((d, s) for d in ROTATIONS for s in SCALES):
        frame = render(objects[ids[i % len(ids)]], deg, scale, rng)
        for convention in errors:
            pose = locate_object(frame, objects, detector, ExtractionConfig(convention=convention))
            assert isinstance(pose, ObjectPose), (deg, scale, pose)
            errors[convention].append(angle_error(pose.rotation, deg))
    return {k: np.array(v) for k, v in errors.items()}


def report(label, errors):
    for convention, e in errors.items():
        print(f"{label} {convention:12s} rotation error: median {np.median(e):.3f} deg, "
              f"max {e.max():.3f} deg over {e.size} frames")


def test_rotation_recovered_within_1_degree_synthetic(synthetic_objects, detector, rng):
    errors = rotation_errors(synthetic_objects, detector, rng)
    report("synthetic", errors)
    assert errors["corrected"].max() < 1.0


@pytest.mark.thesis_data
def test_rotation_recovered_within_1_degree_real_objects(thesis_objects, detector, rng):
    errors = rotation_errors(thesis_objects, detector, rng)
    report("thesis objects", errors)
    assert errors["corrected"].max() < 1.0
    assert np.median(errors["corrected"]) < np.median(errors["thesis-code"])


def patch_for(obj, size):
    """A patch of ``size`` (w, h) on the object, as (x, y, w, h), or ``None`` when none fits.

    The patch lies 3 px inside the object and clear of the tag label, as near the tag as it can:
    a 32 px tag fixes the pose less well far from itself.
    """
    import cv2
    w, h = size
    free = obj.mask.copy()
    t0 = obj.tag_corners.min(axis=0).astype(int) - 12
    t1 = obj.tag_corners.max(axis=0).astype(int) + 12
    free[t0[1]:t1[1], t0[0]:t1[0]] = 0
    # centres whose whole patch (plus 3 px) is on free object pixels
    centres = cv2.erode(free, np.ones((h + 6, w + 6), np.uint8), borderValue=0)
    ys, xs = np.nonzero(centres)
    if xs.size == 0:
        return None
    k = np.argmin(np.hypot(xs - obj.tag_centre[0], ys - obj.tag_centre[1]))
    return int(xs[k] - w // 2), int(ys[k] - h // 2), w, h


def largest_patch(obj):
    for size in ((150, 110), (60, 40), (48, 36), (40, 30), (32, 24), (26, 20)):
        if patch_for(obj, size) is not None:
            return size
    return None


def check_patches(objects, detector, rng, check_area=True):
    centre_errors, area_ratios = [], []
    ids = list(objects)
    for i, (deg, scale) in enumerate((d, s) for d in ROTATIONS[::2] for s in SCALES):
        obj = objects[ids[i % len(ids)]]
        patch = patch_for(obj, largest_patch(obj))
        result = extract_frame(render(obj, deg, scale, rng, patch), objects, detector)
        assert isinstance(result, Observation), (obj.name, deg, scale, result)
        x, y, w, h = patch
        # pixel indices: a patch of columns x .. x + w - 1 has its centre at x + (w - 1) / 2
        centre_errors.append(np.hypot(*(result.grasp.centre - (x + (w - 1) / 2, y + (h - 1) / 2))))
        area_ratios.append(result.grasp.area / (w * h))
    centre_errors, area_ratios = np.array(centre_errors), np.array(area_ratios)
    scales = np.array([s for _ in ROTATIONS[::2] for s in SCALES])
    print(f"grasp centre error: median {np.median(centre_errors):.2f} px, max {centre_errors.max():.2f} px;"
          f" area ratio {area_ratios.min():.3f}..{area_ratios.max():.3f}"
          f" ({area_ratios[scales > 0.5].min():.3f}..{area_ratios[scales > 0.5].max():.3f} above scale 0.5)")
    assert centre_errors.max() < 5.0
    if check_area:
        # Within 10% from 40 px tags up; at 32 px tags (scale 0.5) the patch is 75 x 55 frame
        # pixels and resampling it back to reference pose costs or adds about a pixel a side:
        # measured 0.90-1.10 there, so the bound is 12%.
        assert np.abs(area_ratios[scales > 0.5] - 1).max() < 0.10
        assert np.abs(area_ratios - 1).max() < 0.12


def test_skin_patch_recovered_synthetic(synthetic_objects, detector, rng):
    check_patches(synthetic_objects, detector, rng)


@pytest.mark.thesis_data
def test_skin_patch_recovered_real_objects(thesis_objects, detector, rng):
    from handoverlib.frames.objects import ObjectLibrary
    # objects whose own colours hold no skin tone (the others have wooden or beige parts)
    bare = ObjectLibrary({t: thesis_objects[t] for t in (15, 19, 23)})
    print({o.name: largest_patch(o) for o in bare.values()})
    # Their free areas only hold patches of about 30 px, 15 frame px at scale 0.5. JPEG's 2x2
    # chroma subsampling costs about one frame pixel on every side of a colour region, so the
    # area is only checked on the large synthetic patches (100 x 90); the centre is checked here.
    check_patches(bare, detector, rng, check_area=False)


# ---------------------------------------------------------------- bad inputs, one by one
def reason(result):
    assert isinstance(result, Rejection), result
    return result.reason


def test_unreadable_empty_and_truncated_files(tmp_path, synthetic_objects, detector, rng):
    good = encode_jpeg(render(synthetic_objects[2], 0, 0.8, rng, patch_for(synthetic_objects[2], (60, 40))))
    (tmp_path / "empty.jpg").write_bytes(b"")
    (tmp_path / "truncated.jpg").write_bytes(good[: len(good) // 2])
    (tmp_path / "garbage.jpg").write_bytes(b"this is not an image")
    (tmp_path / "good.jpg").write_bytes(good)
    for name in ("empty.jpg", "truncated.jpg", "garbage.jpg", "missing.jpg"):
        result = extract_frame_file(tmp_path / name, synthetic_objects, detector, mirrored=False)
        assert reason(result) is RejectionReason.UNREADABLE_IMAGE, name
        assert name in result.detail
    assert isinstance(extract_frame_file(tmp_path / "good.jpg", synthetic_objects, detector,
                                         mirrored=False), Observation)


def test_no_tag_in_roi(synthetic_objects, detector, rng):
    assert reason(extract_frame(background(rng), synthetic_objects, detector)) is RejectionReason.NO_TAG_IN_ROI


def test_two_tags_in_roi(synthetic_objects, detector, rng):
    frame = background(rng)
    for tag_id, x in ((2, 850), (3, 1000)):
        frame[600:690, x:x + 90] = 255
        frame[610:680, x + 10:x + 80] = tag_marker(tag_id, 70)[..., None]
    result = extract_frame(frame, synthetic_objects, detector)
    assert reason(result) is RejectionReason.MULTIPLE_TAGS_IN_ROI and "2" in result.detail


def test_unknown_tag(synthetic_objects, detector, rng):
    frame = background(rng)
    frame[600:690, 900:990] = 255
    frame[610:680, 910:980] = tag_marker(77, 70)[..., None]
    result = extract_frame(frame, synthetic_objects, detector)
    assert reason(result) is RejectionReason.UNKNOWN_TAG and "77" in result.detail


def test_no_skin_is_a_rejection_not_a_crash(synthetic_objects, detector, rng):
    result = extract_frame(render(synthetic_objects[2], 30, 0.8, rng), synthetic_objects, detector)
    assert reason(result) is RejectionReason.NO_SKIN


def test_degenerate_homography(synthetic_objects, rng):
    class CollinearDetector:
        def detect(self, image):
            corners = np.array([[10, 10], [20, 20], [30, 30], [40, 40]], float)
            return [TagDetection(2, corners, corners.mean(axis=0))]
    result = extract_frame(background(rng), synthetic_objects, CollinearDetector())
    assert reason(result) is RejectionReason.DEGENERATE_HOMOGRAPHY


def test_frame_smaller_than_the_roi(synthetic_objects, detector):
    result = extract_frame(np.zeros((240, 320, 3), np.uint8), synthetic_objects, detector)
    assert reason(result) is RejectionReason.FRAME_TOO_SMALL


def test_object_near_the_frame_border_is_padded_not_lost(synthetic_objects, detector, rng):
    obj = synthetic_objects[2]
    image = obj.image.copy()
    x, y, w, h = patch_for(obj, (60, 40))
    image[y:y + h, x:x + w] = SKIN_BGR
    # a 720p frame: the tag at the ROI's bottom puts the 500 px crop 150 px past the last row
    H = similarity_homography(0.0, 0.6, obj.tag_centre, (640, 620))
    frame = paste_warped(background(rng, (720, 1280, 3)), image, obj.mask, H)
    assert isinstance(extract_frame(frame, synthetic_objects, detector), Observation)


def test_observation_serialises_to_json(synthetic_objects, detector, rng):
    import json
    obj = synthetic_objects[2]
    result = extract_frame(render(obj, 45, 0.8, rng, patch_for(obj, (60, 40))), synthetic_objects, detector)
    data = json.loads(json.dumps(result.to_dict()))
    assert data["status"] == "observation" and data["tag"]["tag_id"] == 2
    assert abs(data["rotation_degrees"] - 45) < 1
    assert set(data["features"]) >= {"rotation_z", "distance_ratio", "area_ratio", "direction_x", "direction_y"}
