"""Issue 16: captures shot like the thesis's, the learners beside AlexNet, their model files."""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch

from handoverlib.classification import metrics
from handoverlib.classification.config import ClassificationConfig
from handoverlib.classification.augment import AugmentConfig, augment
from handoverlib.classification.compact import CompactNet, augment_batch
from handoverlib.classification.descriptors import (DESCRIPTOR_VERSION, DESCRIPTORS, KERNEL_FEATURES, DescriptorNet,
                                                    faint_lines, fragment_cloud, object_mask, shape_descriptors)
from handoverlib.classification.inference import predict_proba
from handoverlib.classification.model_files import load_model, save_model
from handoverlib.classification.training import TrainConfig, train
from handoverlib.errors import ProfileError, WeightsError
from handoverlib.synth.captures import CaptureRig, render_capture
from handoverlib.synth.catalogue import CATALOGUE
from handoverlib.synth.drawing import render_object
from handoverlib.synth.study import SynthConfig


@pytest.fixture(scope="module")
def objects():
    # hammer, scalpel, glass, beer glass, knife, spatula
    return {tag: render_object(CATALOGUE[tag]) for tag in (2, 4, 20, 100, 106, 108)}


# ----------------------------------------------------------------------------- the capture rig
def test_rig_ranges_and_names_are_checked():
    with pytest.raises(ValueError, match="runs backwards"):
        CaptureRig(paper_tone=(220.0, 180.0))
    with pytest.raises(ValueError, match="backgrounds"):
        CaptureRig(backgrounds=(("carpet", 1.0),))
    with pytest.raises(ValueError, match="unknown randomisations"):
        CaptureRig().without("weather")
    with pytest.raises(ProfileError, match="capture_fixed"):
        SynthConfig.from_dict({"capture_fixed": ["weather"]})
    assert SynthConfig.from_dict({"capture_rig": "dark-mat"}).rig() == CaptureRig.dark_mat()
    assert CaptureRig().without("camera").camera_height_mm == (670.0, 670.0)


def test_registered_colour_is_black_where_depth_has_no_reading(objects):
    for k in range(3):
        cap = render_capture(objects[20], np.random.default_rng([3, k]))
        holes = cap.depth <= 0
        assert holes.any() and (cap.colour[holes] == 0).all()
    off = render_capture(objects[20], np.random.default_rng([3, 0]), CaptureRig().without("registration"))
    assert (off.colour[(off.depth <= 0) & off.mask].max(axis=1) > 0).mean() > 0.5


def test_glass_reads_the_table_behind_it_and_opaque_objects_stand_out(objects):
    rig = CaptureRig().without("camera")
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

    rig = CaptureRig().without("camera")
    assert not rig.glass_edge_flies                                    # the default, as the real images
    assert mixed_share(rig) < 0.08                                     # the table, a few multipath readings
    assert mixed_share(replace(rig, glass_edge_flies=True)) > 0.12     # flying pixels, as opaque
    outline = np.zeros((424, 512), bool)
    cv2.rectangle(outline.view(np.uint8), (100, 100), (300, 250), 1, 1)
    kept = _broken(outline, 0.5, np.random.default_rng(0))
    assert not (kept & ~outline).any() and 0.4 < kept.sum() / outline.sum() < 0.6
    assert _broken(outline, 0.0, np.random.default_rng(0)) is outline


def test_new_objects_carry_no_tag_and_training_objects_may(objects, detector):
    from handoverlib.classification.rgbd import detect_tags
    rig = CaptureRig().without("camera")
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
    from handoverlib.synth.study import _silhouette_truth, capture_setting_truth

    rig = CaptureRig().without("camera")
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
    assert render_capture(objects[108], np.random.default_rng(0), CaptureRig.dark_mat()).background == "mat"


# ----------------------------------------------------------------------------- prepared images
def test_jpeg_round_trip_is_recorded_and_changes_little():
    rng = np.random.default_rng(0)
    source = cv2.GaussianBlur(rng.integers(0, 255, (300, 300, 3), dtype=np.uint8), (0, 0), 3)
    plain = augment(source, 2, 0, AugmentConfig(copies=2))
    jpeg = augment(source, 2, 0, AugmentConfig(copies=2, jpeg_quality=(90, 90)))
    assert not np.array_equal(plain, jpeg) and np.abs(plain.astype(int) - jpeg.astype(int)).mean() < 3
    with pytest.raises(ValueError, match="jpeg_quality"):
        AugmentConfig(jpeg_quality=(95, 120))


def _bar_image(length=120, width=14, angle=30.0, holes=False):
    image = np.empty((227, 227, 3), np.uint8)
    image[..., 0], image[..., 1:] = 150, 200                          # table depth level, white paper
    box = cv2.boxPoints(((113.0, 113.0), (length, width), angle)).astype(np.int32)
    cv2.fillConvexPoly(image, box, (140, 60, 60))                     # nearer and dark
    if holes:
        inside = np.zeros((227, 227), np.uint8)
        cv2.fillConvexPoly(inside, box, 1)
        image[(inside > 0) & (np.random.default_rng(0).random((227, 227)) < 0.3)] = 0
    return image


def test_shape_descriptors_measure_a_bar():
    d = shape_descriptors(_bar_image())
    assert abs(d["length"] - 120) < 6 and abs(d["width"] - 14) < 4 and 7 < d["elongation"] < 10
    assert d["solidity"] > 0.9 and d["holes"] < 0.05 and d["height_mean"] > 5 and d["contrast"] > 100
    assert shape_descriptors(_bar_image(holes=True))["holes"] > 0.2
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
        with pytest.raises(ValueError, match="depth_opening must be an odd int"):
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
    bar = _bar_image()                      # one region: itself, and the lines' halo at its ends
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
    bar = shape_descriptors(_bar_image())
    dark = _bar_image()                          # a black bar on the dark mat: 12 levels off it
    dark[..., 1:] = np.where(dark[..., 1:] == 200, 40, 28)
    dark[..., 1:] = np.clip(dark[..., 1:] + np.random.default_rng(2).normal(0, 1.5, (227, 227, 2)), 0, 255)
    faint = shape_descriptors(dark)
    assert glass["cloud_coverage"] < 0.2 and bar["cloud_coverage"] > 0.85           # its halo uncovered
    assert faint["contrast"] < 0.2 * bar["contrast"] and faint["cloud_coverage"] > 0.8
    noisy = dark.copy()                          # noise as large as the bar's contrast: not covered
    noisy[..., 1:] = np.clip(dark[..., 1:] + np.random.default_rng(3).normal(0, 6, (227, 227, 2)), 0, 255)
    assert shape_descriptors(noisy)["cloud_coverage"] < faint["cloud_coverage"]


def test_balanced_accuracy_weighs_classes_alike():
    assert metrics.balanced_accuracy(["A", "A", "A", "B"], ["A", "A", "A", "A"]) == 0.5
    assert metrics.balanced_accuracy([0, 1, 1], [0, 1, 0]) == 0.75


# ----------------------------------------------------------------------------- the learners
def _toy_set(n=24):
    images = np.stack([_bar_image(length=130 if i % 2 == 0 else 50, width=12 if i % 2 == 0 else 45,
                                  angle=15 * i) for i in range(n)])
    return images, np.arange(n) % 2


def test_descriptor_model_learns_thin_from_wide_and_round_trips(tmp_path):
    images, labels = _toy_set()
    model = DescriptorNet(2, seed=0).fit_scaler(images)
    history = train(model, images, labels, None, None, TrainConfig(batch_size=8, learning_rate=0.05, epochs=40,
                                                                     dropout=0.0, trainable="all"), progress=False)
    assert history.fast_path and history.train_acc[-1] == 1.0
    path = save_model(tmp_path / "d.pt", model, ["thin", "wide"], {"thin": ["a"], "wide": ["b"]}, {"size": 227})
    saved = load_model(path)
    np.testing.assert_allclose(predict_proba(saved.model, images), predict_proba(model, images), atol=1e-6)
    payload = torch.load(path, weights_only=True)
    payload["descriptors"] = list(DESCRIPTORS)[::-1]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="descriptors must be"):
        load_model(tmp_path / "bad.pt")


def test_the_descriptor_models_head_approximates_a_gaussian_kernel():
    # feature dot products ~ exp(-|z - z'|^2 / n): the kernel logistic regression it stands for
    z = torch.randn(60, len(DESCRIPTORS), generator=torch.Generator().manual_seed(1)) * 0.8
    phi = DescriptorNet(2, seed=0).kernel_features(z)
    approx, exact = phi @ phi.T, torch.exp(-torch.cdist(z, z) ** 2 / len(DESCRIPTORS))
    assert phi.shape == (60, KERNEL_FEATURES)
    assert (approx - exact).abs().mean() < 0.02 and (approx - exact).abs().max() < 0.1
    assert exact.min() < 0.2                                       # the pairs span the kernel's range
    other = DescriptorNet(2, seed=1).kernel_features(z)
    assert not torch.allclose(phi, other)                          # the seed draws the features


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan"), True, "0.1"])
def test_a_training_configuration_refuses_a_bad_weight_decay(bad):
    with pytest.raises(ValueError, match="weight_decay"):
        TrainConfig(weight_decay=bad)


def test_the_weight_decay_reaches_the_optimiser_and_the_profile_sets_the_descriptor_models_training():
    images, labels = _toy_set()
    norms = {}
    for decay in (0.0, 0.5):
        model = DescriptorNet(2, seed=0).fit_scaler(images)
        train(model, images, labels, None, None, TrainConfig(batch_size=8, learning_rate=0.05, epochs=20, dropout=0.0,
                                                            trainable="all", weight_decay=decay), progress=False)
        norms[decay] = model.linear.weight.norm().item()
    assert norms[0.5] < 0.5 * norms[0.0]
    tc = ClassificationConfig(learner="descriptors", descriptor_epochs=7, descriptor_learning_rate=0.02,
                              descriptor_weight_decay=0.0).train_config()
    assert (tc.epochs, tc.learning_rate, tc.weight_decay, tc.dropout) == (7, 0.02, 0.0, 0.0)
    default = ClassificationConfig(learner="descriptors").train_config()
    assert (default.epochs, default.learning_rate, default.weight_decay) == (80, 0.01, 1e-3)    # the README's


@pytest.mark.parametrize("version", [1, DESCRIPTOR_VERSION + 1, "2", 2.5])
def test_a_descriptor_model_is_used_only_with_the_descriptors_it_was_trained_on(tmp_path, version):
    model = DescriptorNet(2, seed=0).fit_scaler(_toy_set()[0])
    path = save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227})
    payload = torch.load(path, weights_only=True)
    assert payload["descriptor_version"] == DESCRIPTOR_VERSION
    payload["descriptor_version"] = version
    torch.save(payload, tmp_path / "other.pt")
    with pytest.raises(WeightsError, match="descriptor_version must be .*retrain"):
        load_model(tmp_path / "other.pt")


@pytest.mark.parametrize("version", [2, None])
def test_a_descriptor_model_of_the_eleven_descriptors_before_the_cloud_asks_to_be_retrained(tmp_path, version):
    model = DescriptorNet(2, seed=0).fit_scaler(_toy_set()[0])
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    payload["descriptors"] = list(DESCRIPTORS[:11])
    payload["state_dict"] = {**payload["state_dict"], "linear.weight": torch.zeros(2, 11),
                             "centre": torch.zeros(11), "scale": torch.ones(11)}
    if version is None:
        del payload["descriptor_version"]
    else:
        payload["descriptor_version"] = version
    torch.save(payload, tmp_path / "old.pt")
    with pytest.raises(WeightsError, match="retrain the model"):
        load_model(tmp_path / "old.pt")


def test_a_descriptor_model_of_the_linear_head_before_the_kernel_asks_to_be_retrained(tmp_path):
    model = DescriptorNet(2, seed=0).fit_scaler(_toy_set()[0])
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    state = {k: v for k, v in payload["state_dict"].items() if k not in ("frequencies", "phases")}
    payload["state_dict"] = {**state, "linear.weight": torch.zeros(2, len(DESCRIPTORS))}   # version 4's layout
    payload["descriptor_version"] = 4
    torch.save(payload, tmp_path / "v4.pt")
    with pytest.raises(WeightsError, match=f"descriptor_version must be {DESCRIPTOR_VERSION}.*lays out the model.*retrain"):
        load_model(tmp_path / "v4.pt")
    payload["descriptor_version"] = DESCRIPTOR_VERSION          # relabelled, the layout still tells
    torch.save(payload, tmp_path / "relabelled.pt")
    with pytest.raises(WeightsError):
        load_model(tmp_path / "relabelled.pt")


def test_a_descriptor_model_file_from_before_the_version_loads_with_a_warning(tmp_path, caplog):
    images = _toy_set()[0]
    model = DescriptorNet(2, seed=0).fit_scaler(images)
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    del payload["descriptor_version"]
    torch.save(payload, tmp_path / "old.pt")
    with caplog.at_level("WARNING", logger="handoverlib.classification.model_files"):
        saved = load_model(tmp_path / "old.pt")
    assert "records no descriptor_version" in caplog.text
    np.testing.assert_allclose(predict_proba(saved.model, images), predict_proba(model, images), atol=1e-6)


def test_compact_network_trains_whole_with_augmentation_and_round_trips(tmp_path):
    images, labels = _toy_set(16)
    model = CompactNet(2, widths=(8, 8, 8, 8), input_size=48, seed=0)
    before = [p.detach().clone() for p in model.parameters()]
    history = train(model, images, labels, images[:4], labels[:4],
                    TrainConfig(batch_size=8, learning_rate=0.01, epochs=2, dropout=0.1, trainable="all",
                                schedule="one-cycle"), augment_batch, progress=False)
    assert not history.fast_path and len(history.train_loss) == 2 and np.isfinite(history.val_loss).all()
    assert all(not torch.equal(a, b) for a, b in zip(before, model.parameters()))   # every layer learned
    path = save_model(tmp_path / "c.pt", model, ["thin", "wide"], {}, {"size": 227})
    np.testing.assert_allclose(predict_proba(load_model(path).model, images), predict_proba(model, images), atol=1e-5)
    payload = torch.load(path, weights_only=True)
    payload["widths"] = [8, "8"]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="widths must be"):
        load_model(tmp_path / "bad.pt")
    payload["widths"] = [8, 8, 8, 16]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="shape"):
        load_model(tmp_path / "bad.pt")


def test_augment_batch_keeps_depth_in_channel_zero_and_never_black_corners():
    images = np.empty((6, 227, 227, 3), np.uint8)
    images[..., 0], images[..., 1], images[..., 2] = 150, 220, 90      # depth, green, red
    out = augment_batch(images, np.random.default_rng(0))
    assert out.shape == images.shape and out.dtype == np.uint8
    assert out.min() > 30                                           # rotated corners reflected, not black
    depth = out[..., 0].reshape(6, -1).mean(axis=1)
    assert ((150 * 0.75 - 31 < depth) & (depth < 150 * 1.25 + 31)).all()
    assert len({tuple(np.round(o[..., 1:].reshape(-1, 2).mean(0), -1)) for o in out}) > 1


def test_faint_lines_name_a_bad_image_or_setting():
    image = _faint_outline_image()[0]
    for bad in (image[..., 1], image.astype(np.float64), image[..., :2]):
        with pytest.raises(ValueError, match="uint8 RG-D image"):
            faint_lines(bad)
    for kwargs in ({"sigmas": -1.0}, {"sigmas": 0}, {"sigmas": float("nan")}, {"min_px": 0}, {"min_px": 2.5}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            faint_lines(image, **kwargs)


def test_the_descriptor_models_scaler_fitted_to_cached_descriptors_is_the_one_of_the_images():
    images = _toy_set()[0]
    from_images = DescriptorNet(2, seed=0).fit_scaler(images)
    from_cache = DescriptorNet(2, seed=0).fit_scaler_to(from_images.descriptors(images))
    torch.testing.assert_close(from_images.centre, from_cache.centre)
    torch.testing.assert_close(from_images.scale, from_cache.scale)
    with pytest.raises(ValueError, match="shape"):
        DescriptorNet(2).fit_scaler_to(torch.zeros(5, 3))
