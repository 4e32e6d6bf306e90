"""RG-D captures: reading, locating the object (tag and depth), the prepared 227 px images."""
from __future__ import annotations

import time

import cv2
import numpy as np
import pandas as pd
import pytest

from handoverlib.errors import CaptureError
from handoverlib.imageio import read_image, write_image
from handoverlib.frames.objects import load_objects, write_object_library
from handoverlib.rgbd.segmentation import SegmentationConfig, segment_by_depth
from handoverlib.rgbd.capture import RGBDCapture, read_capture, read_depth
from handoverlib.rgbd.locate import detect_tags, locate_by_depth, locate_in_capture
from handoverlib.rgbd.prepare import (normalise_depth, read_prepared, read_prepared_folder, rgbd_panels, rgd_full,
                                      rgd_image)
from handoverlib.synth.captures import render_capture
from handoverlib.synth.catalogue import CATALOGUE
from handoverlib.synth.drawing import render_object
from handoverlib.synth.rig import CaptureRigConfig

# hammer, knife, cup, glass (see-through: almost no depth) and the test fork (4 mm: no tag in the
# library, too thin for depth) and spatula (no tag in the library)
TAGS = {2: "hammer", 12: "knife", 23: "cup", 20: "glass", 108: "spatula"}
CAPTURES_PER_OBJECT = 2
RIG = CaptureRigConfig().without("camera")    # the thesis's camera height: the tests measure sizes in px


def write_depth(path, depth):
    np.ascontiguousarray(cv2.flip(depth, 1)).astype("<f4").tofile(path)


@pytest.fixture(scope="module")
def twin(tmp_path_factory, detector):
    """A few twin captures written as on disk (mirrored), their truth and a library of their references."""
    root = tmp_path_factory.mktemp("captures")
    rendered = {t: render_object(CATALOGUE[t]) for t in TAGS}
    library = load_objects(write_object_library(root / "objects", {t: (r.image, r.mask) for t, r in rendered.items()
                                                                   if r.spec.training}, detector))
    truth = []
    for tag, obj in rendered.items():
        for k in range(CAPTURES_PER_OBJECT):
            cap = render_capture(obj, np.random.default_rng([7, tag, k]), RIG, tagged=obj.spec.training)
            folder = root / obj.spec.name
            write_image(folder / "registered" / f"{k}.jpg", cap.colour, mirrored=True)
            (folder / "depth").mkdir(exist_ok=True)
            write_depth(folder / "depth" / str(k), cap.depth)
            m = cv2.moments(obj.mask, binaryImage=True)
            mass = cv2.perspectiveTransform(np.array([[[m["m10"] / m["m00"], m["m01"] / m["m00"]]]]), cap.homography)
            # the library's centre is that of the mask's outer contour (holes filled, as the thesis)
            ref = library[tag].centre if tag in library else np.full(2, np.nan)
            ref = cv2.perspectiveTransform(ref.reshape(1, 1, 2), cap.homography).reshape(2)
            truth.append({"tag": tag, "object": obj.spec.name, "k": k, "colour": folder / "registered" / f"{k}.jpg",
                          "depth": folder / "depth" / str(k), "centre": np.array(cap.centre), "mass": mass.reshape(2),
                          "ref_mass": ref, "H": cap.homography})
    return library, truth


# ----------------------------------------------------------------------------- reading
def test_read_depth_flips_and_keeps_mm(tmp_path):
    depth = np.arange(424 * 512, dtype=np.float32).reshape(424, 512)
    write_depth(tmp_path / "d", depth)
    np.testing.assert_array_equal(read_depth(tmp_path / "d"), depth)
    np.testing.assert_array_equal(read_depth(tmp_path / "d", mirrored=False), depth[:, ::-1])
    assert read_depth(tmp_path / "d").dtype == np.float32


def test_depth_of_wrong_size_names_file_and_sizes(tmp_path):
    (tmp_path / "short").write_bytes(b"\0" * 1000)
    with pytest.raises(CaptureError, match=r"short.*1000 bytes.*868352"):
        read_depth(tmp_path / "short")
    with pytest.raises(CaptureError, match="No such file"):
        read_depth(tmp_path / "missing")


def test_read_capture_flips_both_and_checks_colour_size(tmp_path):
    colour = np.zeros((424, 512, 3), np.uint8)
    colour[:, :10] = (255, 255, 0)                    # unmirrored: bright on the left
    depth = np.full((424, 512), 700, np.float32)
    depth[:, :10] = 0
    write_image(tmp_path / "obj" / "registered" / "0.png", colour, mirrored=True)
    write_depth(tmp_path / "d0", depth)
    cap = read_capture(tmp_path / "obj" / "registered" / "0.png", tmp_path / "d0")
    assert cap.name == "obj/0" and cap.colour.shape == (424, 512, 3) and cap.depth.shape == (424, 512)
    assert (cap.colour[:, :10, :2] == 255).all() and cap.colour[:, :10, 2].max() == 0 and cap.colour[:, 10:].max() == 0
    assert (cap.depth[:, :10] == 0).all() and (cap.depth[:, 10:] == 700).all()
    write_image(tmp_path / "small.png", colour[:400])
    with pytest.raises(CaptureError, match=r"small.png.*512x400.*512x424"):
        read_capture(tmp_path / "small.png", tmp_path / "d0")
    write_image(tmp_path / "grey.png", np.repeat(colour[..., :1], 3, axis=2))
    with pytest.raises(CaptureError, match=r"grey.png: a greyscale image \(its three channels are equal\)"):
        read_capture(tmp_path / "grey.png", tmp_path / "d0")


# ----------------------------------------------------------------------------- RG-D
def test_normalise_depth_max_is_the_thesis_code_and_keeps_no_reading_black():
    depth = np.array([[0, 500, 1000], [250, 0, 750]], np.float32)
    np.testing.assert_array_equal(normalise_depth(depth), [[0, 128, 255], [64, 0, 191]])
    table = normalise_depth(np.array([[0, 700, 550, 750, 2000]], np.float32), "table", table_mm=700)
    assert table[0, 0] == 0 and table[0, 2] == 1 and table[0, 3] == 255 and table[0, 4] == 255
    assert 180 < table[0, 1] < 200                     # 150 mm of 200 above the near end
    with pytest.raises(ValueError, match="normalisation"):
        normalise_depth(depth, "log")


def flat_capture(value=700.0):
    rng = np.random.default_rng(1)
    colour = rng.integers(1, 255, (424, 512, 3), dtype=np.uint8)
    depth = np.full((424, 512), value, np.float32)
    return RGBDCapture(colour, depth, "flat/0")


def test_rgd_image_replaces_blue_with_depth():
    cap = flat_capture()
    cap.depth[100:150, 100:150] = 600.0
    cap.depth[0, 0] = 1400.0                           # the far wall sets the scale
    img = rgd_image(cap, (125, 125))
    assert img.shape == (227, 227, 3) and img.dtype == np.uint8
    x0, y0 = 125 - 113, 125 - 113
    np.testing.assert_array_equal(img[..., 1:], cap.colour[y0:y0 + 227, x0:x0 + 227, 1:])
    assert img[113, 113, 0] == round(255 * 600 / 1400) and img[200, 200, 0] == round(255 * 700 / 1400)


def test_crop_near_the_border_stays_inside_and_has_no_empty_border():
    cap = flat_capture()
    img = rgd_image(cap, (5, 420))
    np.testing.assert_array_equal(img[..., 1:], cap.colour[424 - 227:, :227, 1:])
    assert img.min() > 0
    with pytest.raises(CaptureError, match="does not fit"):
        rgd_image(cap, (256, 212), crop=500)


def test_larger_crop_is_resized_and_panels_agree():
    cap = flat_capture()
    assert rgd_image(cap, (256, 212), crop=300).shape == (227, 227, 3)
    colour, depth, rgd = rgbd_panels(cap, (256, 212))
    assert colour.shape == rgd.shape == (227, 227, 3) and depth.shape == (227, 227)
    np.testing.assert_array_equal(rgd[..., 0], depth)
    np.testing.assert_array_equal(rgd[..., 1:], colour[..., 1:])


def test_table_normalisation_spreads_the_object_over_many_levels(twin):
    _, truth = twin
    t = next(t for t in truth if t["object"] == "hammer")
    cap = read_capture(t["colour"], t["depth"])
    levels = {}
    for method in ("max", "table"):
        d = rgd_full(cap, method, centre=t["centre"])[..., 0]
        on_object = d[locate_by_depth(cap).mask > 0]
        levels[method] = len(np.unique(on_object[on_object > 0]))
    assert levels["table"] > 3 * levels["max"]


# ----------------------------------------------------------------------------- locating
def test_tag_location_matches_the_truth(twin, detector):
    library, truth = twin
    errors, times = [], []
    for t in truth:
        if t["tag"] not in library:
            continue
        cap = read_capture(t["colour"], t["depth"])
        start = time.perf_counter()
        loc = locate_in_capture(cap, library, detector)
        times.append(time.perf_counter() - start)
        assert loc.method == "tag" and loc.tag_id == t["tag"]
        ref_centre = cv2.perspectiveTransform(np.array([[[250.0, 250.0]]]), loc.homography).reshape(2)
        errors.append(np.linalg.norm(ref_centre - t["centre"]))
        assert np.linalg.norm(loc.centre - t["ref_mass"]) < 2.0
        assert loc.mask.shape == (424, 512) and loc.mask[tuple(np.round(t["mass"][::-1]).astype(int))] == 255
    print(f"\ntag location: {len(errors)} captures, centre error median {np.median(errors):.2f} px, "
          f"max {np.max(errors):.2f} px, {1000 * np.mean(times):.0f} ms per capture")
    assert len(errors) == 4 * CAPTURES_PER_OBJECT and np.max(errors) < 2.0


def test_depth_fallback_finds_objects_without_a_tag(twin):
    _, truth = twin
    errors = {}
    for t in truth:
        loc = locate_in_capture(read_capture(t["colour"], t["depth"]))     # no library, no detector
        assert loc.method == "depth" and loc.tag_id is None
        errors.setdefault(t["object"], []).append(np.linalg.norm(loc.centre - t["mass"]))
    print("\ndepth location, centre error px:", {k: round(float(np.max(v)), 1) for k, v in errors.items()})
    # glass shows little of itself (a faint rim, clumps of missing depth): the centre of what it shows
    assert all(max(v) < (15.0 if k == "glass" else 6.0) for k, v in errors.items())


def test_extent_and_angle_follow_the_object(twin, detector):
    library, truth = twin
    t = next(t for t in truth if t["object"] == "hammer")
    loc = locate_in_capture(read_capture(t["colour"], t["depth"]), library, detector)
    # the hammer is 330 mm long: about 165 px at the captures' 0.5 px/mm
    assert 150 < loc.extent[0] < 180 and loc.extent[1] < loc.extent[0] and -90 <= loc.angle_deg < 90


def test_upsampled_detection_reports_original_pixels(twin, detector):
    _, truth = twin
    cap = read_capture(truth[0]["colour"], truth[0]["depth"])
    one = detect_tags(detector, cap.colour, scales=(1,))
    two = detect_tags(detector, cap.colour, scales=(2,))
    assert [d.tag_id for d in one] == [d.tag_id for d in two] == [truth[0]["tag"]]
    assert np.abs(one[0].corners - two[0].corners).max() < 0.5


def test_no_object_is_a_capture_error():
    with pytest.raises(CaptureError, match="flat/0: no object found"):
        locate_in_capture(flat_capture())


def _paper_scene(rng):
    """White paper on a flat table 700 mm away, with the sensor's noise (1 mm) and speckle."""
    colour = np.full((424, 512, 3), 215, np.uint8)
    depth = np.full((424, 512), 700.0, np.float32) + rng.normal(0, 1.0, (424, 512)).astype(np.float32)
    return colour, depth


def test_an_opaque_objects_cast_shadow_is_not_taken_for_it():
    colour, depth = _paper_scene(np.random.default_rng(3))
    colour[150:250, 200:240] = 70                       # a dark bar, 20 mm high...
    depth[150:250, 200:240] -= 20
    colour[150:250, 240:262] = 150                      # ...and its shadow on the paper beside it
    mask = segment_by_depth(depth, colour=colour) > 0
    assert mask[160:240, 205:235].all() and not mask[150:250, 246:262].any()
    # colour alone (the relief test off) takes the shadow for part of the object
    assert segment_by_depth(depth, SegmentationConfig(relief_mm=0), colour=colour)[150:250, 246:262].mean() > 100


def test_a_thin_object_is_found_not_a_flat_mark_on_the_paper():
    colour, depth = _paper_scene(np.random.default_rng(4))
    colour[190:235, 230:275] = (40, 60, 150)            # a stain in the middle: contrasting, flat
    colour[120:300, 380:392] = 110                      # a fork-thin bar, 3 mm: under the 6 mm of depth
    depth[120:300, 380:392] -= 3
    mask = segment_by_depth(depth, colour=colour) > 0
    bar = np.zeros(mask.shape, bool)
    bar[115:305, 375:397] = True
    assert mask[130:290, 383:389].all() and not (mask & ~bar).any()
    # colour alone (the relief test off) takes the stain, larger and nearer the middle
    assert not segment_by_depth(depth, SegmentationConfig(relief_mm=0), colour=colour)[130:290, 383:389].any()


def test_a_glass_is_found_by_its_faint_body_joined_to_its_rim():
    colour, depth = _paper_scene(np.random.default_rng(5))
    colour[170:250, 238:274] -= 16                      # a glass: its body 16 levels off the paper...
    colour[170:250, 236:238] = 170                      # ...one wall seen edge-on...
    depth[190:200, 250:260] = 0                         # ...two clumps of missing depth, the rest reads the table
    depth[225:233, 245:255] = 0
    colour[depth == 0] = 0                              # registered colour has no pixel where depth has none
    colour[60:100, 60:100] -= 16                        # a faint tint of the paper, apart from it
    glass = np.zeros(depth.shape, bool)
    glass[170:250, 236:274] = True
    mask = segment_by_depth(depth, colour=colour) > 0
    assert (mask & glass).sum() >= 0.85 * glass.sum() and not (mask & ~glass).any()
    # without the hysteresis only the clumps and the wall are found
    assert (segment_by_depth(depth, SegmentationConfig(weak_contrast=0), colour=colour) > 0).sum() < 0.2 * glass.sum()


def test_a_glass_that_reads_only_the_table_is_found_by_colour():
    colour, depth = _paper_scene(np.random.default_rng(7))
    colour[170:250, 238:274] -= 16                      # a faint body and one wall; no depth of its own
    colour[170:250, 236:238] = 170
    glass = np.zeros(depth.shape, bool)
    glass[170:250, 236:274] = True
    mask = segment_by_depth(depth, colour=colour) > 0
    assert (mask & glass).sum() >= 0.85 * glass.sum() and not (mask & ~glass).any()
    assert not segment_by_depth(depth, SegmentationConfig(glass_by_colour=False), colour=colour).any()
    blank_colour, blank_depth = _paper_scene(np.random.default_rng(8))
    assert not segment_by_depth(blank_depth, colour=blank_colour).any()          # plain paper: nothing


def test_an_opaque_objects_holes_stay_open():
    colour, depth = _paper_scene(np.random.default_rng(6))
    ring = np.zeros(depth.shape, np.uint8)
    cv2.circle(ring, (256, 212), 30, 1, 10)             # a scissors' handle: a raised ring, 10 mm
    depth[ring > 0] -= 10
    colour[ring > 0] = 60
    mask = segment_by_depth(depth, colour=colour) > 0
    assert mask[ring > 0].mean() > 0.95 and not mask[200:225, 244:268].any()


# ----------------------------------------------------------------------------- prepared images
def test_read_prepared_and_folder(tmp_path):
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (2, 227, 227, 3), dtype=np.uint8)
    for i, im in enumerate(images):
        write_image(tmp_path / f"{i}.png", im, mirrored=True)
    pd.DataFrame({"image": ["0.png", "1.png"], "object": ["fork", "cup"], "object_id": [104, 103],
                  "class": ["A", "B"]}).to_csv(tmp_path / "labels.csv", index=False)
    table, stack = read_prepared_folder(tmp_path)
    assert list(table["class"]) == ["A", "B"] and stack.shape == (2, 227, 227, 3)
    np.testing.assert_array_equal(stack, images)
    np.testing.assert_array_equal(read_prepared(tmp_path / "0.png", mirrored=False), images[0][:, ::-1])
    write_image(tmp_path / "big.png", np.zeros((300, 227, 3), np.uint8))
    with pytest.raises(CaptureError, match=r"big.png.*\(300, 227, 3\)"):
        read_prepared(tmp_path / "big.png")
    (tmp_path / "labels.csv").write_text("image,object\n0.png,fork\n")
    with pytest.raises(CaptureError, match="missing columns"):
        read_prepared_folder(tmp_path)


@pytest.mark.thesis_data
def test_thesis_prepared_sample(thesis_data):
    table, images = read_prepared_folder(thesis_data / "test-images-sample")
    assert len(table) == 14 and images.shape == (14, 227, 227, 3)
    assert set(table["class"]) == {"A", "B"}
    # channel 0 is depth normalised by the capture's maximum: the table sits mid-grey and the
    # no-reading pixels are black, unlike the colour channels
    depth = images[..., 0].reshape(14, -1)
    assert (np.median(depth, axis=1) > 100).all() and (depth.min(axis=1) <= 5).all()


@pytest.mark.thesis_data
def test_thesis_captures_are_mirrored_and_read(thesis_data, detector):
    folder = thesis_data / "captures"
    cap = read_capture(folder / "registered" / "7.jpg", folder / "depth" / "7")      # the hammer, tag 2
    raw = read_image(folder / "registered" / "7.jpg")
    assert detect_tags(detector, raw) == []                      # as stored the tag does not decode
    found = detect_tags(detector, cap.colour)
    assert [d.tag_id for d in found] == [2]
    assert 0.05 < (cap.depth == 0).mean() < 0.2 and 600 < np.median(cap.depth[cap.depth > 0]) < 900
