"""Extraction at study scale: accuracy and filter against the twin's truth, resuming, bad input."""
import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml

from handoverlib.errors import UnreadableImageError
from handoverlib.frames.extract import ExtractionConfig, Observation, extract_frame_file
from handoverlib.frames.features import RAW_FEATURES
from handoverlib.study.extraction import extract_study, skin_ranges
from handoverlib.study.observation import observe_frame
from handoverlib.study.settings import StudyExtractionConfig
from handoverlib.study.layout import Study, StudyError
from handoverlib.study.sources import read_frame, read_frames, session_source
from handoverlib.frames.grasp import SkinRange, find_grasp
from handoverlib.imageio import read_image, write_image
from handoverlib.synth.evaluate import evaluate_filter, evaluate_samples
from test_extract import background, patch_for, render
from handoverlib.synth.render import tag_marker


def test_accuracy_and_filter_against_the_truth(ci_study, ci_extraction, tmp_path):
    truth = ci_study.truth("frames")
    errors = evaluate_samples(ci_extraction.samples, truth)
    per_phase, filtered = evaluate_filter(ci_extraction.frames, truth)
    baseline = extract_study(ci_study, tmp_path / "thesis", StudyExtractionConfig(filter="thesis", calibration="fixed"),
                             workers=2, progress=False)
    _, unfiltered = evaluate_filter(baseline.frames, truth)
    print(f"\nfilter: precision {filtered['precision']:.3f} recall {filtered['recall']:.3f}; thesis-style "
          f"(every flagged frame): precision {unfiltered['precision']:.3f} recall {unfiltered['recall']:.3f}")
    print(per_phase.to_string())
    print(f"rotation error median {errors['rotation_error_deg'].median():.3f} deg, grasp centre error median "
          f"{errors['grasp_centre_error_px'].median():.2f} px over {len(errors)} samples")
    assert errors["rotation_error_deg"].median() <= 2.0
    assert errors["grasp_centre_error_px"].median() <= 10.0
    assert filtered["precision"] >= 0.95 and filtered["recall"] >= 0.9
    assert unfiltered["precision"] < filtered["precision"]        # the manual step the filter replaces


def test_tables_have_the_promised_columns(ci_extraction):
    samples = ci_extraction.samples
    for column in ("study", "session", "frame", "giver", "receiver", "tag_id", "object", "rotation_z",
                   "distance_ratio", "area_ratio", "direction_x", "direction_y", "grasp_cx", "grasp_width",
                   "grasp_angle", "tag_x0", "tag_y3"):
        assert column in samples, column
    assert set(ci_extraction.rejections.columns) >= {"session", "frame", "reason"}
    assert len(ci_extraction.samples) + len(ci_extraction.rejections) == len(ci_extraction.frames)


def test_skin_is_calibrated_per_giver(ci_study, ci_extraction):
    people = ci_study.truth("participants").set_index("participant")
    for row in ci_extraction.skin.itertuples():
        assert row.calibrated
        tone = people.loc[row.giver, ["skin_y", "skin_cr", "skin_cb"]].to_numpy()
        assert all(lo <= v <= hi for v, lo, hi in zip(tone[1:], row.ycrcb_min[1:], row.ycrcb_max[1:])), row
        assert row.ycrcb_max[1] - row.ycrcb_min[1] <= 40        # narrower than the thesis's 40-wide Cr box


def test_occluder_pixels_of_an_object_seen_as_its_reference_are_none(ci_study, rng):
    from handoverlib.study.skin import occluder_pixels

    obj = next(iter(ci_study.objects.values()))
    assert occluder_pixels(obj.image, obj.image, obj.mask, rng).shape == (0, 3)
    covered = obj.image.copy()
    ys, xs = np.nonzero(cv2.erode(obj.mask, np.ones((15, 15), np.uint8)))
    covered[ys[: len(ys) // 4], xs[: len(xs) // 4]] = (60, 110, 210)          # a hand over a quarter of it
    pixels = occluder_pixels(covered, obj.image, obj.mask, rng, max_pixels=10 ** 6)
    expected = cv2.cvtColor(np.array([[[60, 110, 210]]], np.uint8), cv2.COLOR_BGR2YCrCb)[0, 0]
    assert len(pixels) == len(ys) // 4 and (pixels == expected).all()


def test_an_interrupted_run_finishes_with_the_same_tables(ci_study, ci_extraction, tmp_path):
    out = tmp_path / "resumed"
    code = (f"from handoverlib.study.extraction import extract_study\n"
            f"extract_study({str(ci_study.root)!r}, {str(out)!r}, workers=1, progress=False)\n")
    process = subprocess.Popen([sys.executable, "-c", code])
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "cache").glob("*.parquet")):
        time.sleep(0.2)
    process.kill()
    process.wait()
    done = list((out / "cache").glob("*.parquet"))
    assert 1 <= len(done) < 2 * len(ci_study.sessions), "the run was not interrupted half way"
    assert not (out / "samples.parquet").exists()
    resumed = extract_study(ci_study, out, workers=2, progress=False)
    pd.testing.assert_frame_equal(resumed.samples, ci_extraction.samples)
    pd.testing.assert_frame_equal(resumed.rejections, ci_extraction.rejections)


def _bad_input_study(root, objects_dir, objects, rng):
    shutil.copytree(objects_dir, root / "objects")
    (root / "study.yaml").write_text(yaml.safe_dump({"name": "bad-input", "objects": {2: "hammer", 3: "pen"}}))
    good = root / "recordings" / "s1"
    (good / "rgb").mkdir(parents=True)
    (good / "session.yaml").write_text(yaml.safe_dump({"giver": "a", "receiver": "b"}))
    obj = objects[2]
    for k in range(3):
        write_image(good / "rgb" / f"{k:05d}.jpg", render(obj, 10, 0.6, rng, patch_for(obj, (60, 40))), mirrored=True)
    (good / "rgb" / "00003.jpg").write_bytes((good / "rgb" / "00000.jpg").read_bytes()[:5000])   # corrupt
    unknown = background(rng)
    unknown[600:690, 900:990] = 255
    unknown[610:680, 910:980] = tag_marker(77, 70)[..., None]
    write_image(good / "rgb" / "00004.jpg", unknown, mirrored=True)
    two = background(rng)
    for tag_id, x in ((2, 850), (3, 1000)):
        two[600:690, x:x + 90] = 255
        two[610:680, x + 10:x + 80] = tag_marker(tag_id, 70)[..., None]
    write_image(good / "rgb" / "00005.jpg", two, mirrored=True)
    (root / "recordings" / "s2-empty" / "rgb").mkdir(parents=True)
    (root / "recordings" / "s2-empty" / "session.yaml").write_text(yaml.safe_dump({"giver": "c", "receiver": "d"}))
    return root


def test_bad_frames_are_rejected_with_their_reason(tmp_path, synthetic_objects_dir, synthetic_objects, rng):
    study = _bad_input_study(tmp_path / "study", synthetic_objects_dir, synthetic_objects, rng)
    result = extract_study(study, tmp_path / "out", StudyExtractionConfig(filter="thesis", calibration="fixed"),
                           workers=1, progress=False)
    reasons = dict(zip(result.rejections["frame"], result.rejections["reason"]))
    assert reasons["00003.jpg"] == "unreadable-image"
    assert reasons["00004.jpg"] == "unknown-tag"
    assert reasons["00005.jpg"] == "multiple-tags-in-roi"
    assert ("s2-empty", "empty-recording") in set(zip(result.rejections["session"], result.rejections["reason"]))
    assert sorted(result.samples["frame"]) == ["00000.jpg", "00001.jpg", "00002.jpg"]   # the rest kept


def test_the_samples_table_is_the_per_frame_extraction(ci_study, ci_extraction, detector):
    """A sample's features are what ``extract_frame`` (the ``extract-frame`` command) gives for its
    frame with the giver's skin range: one per-frame chain behind both."""
    ranges = skin_ranges(ci_extraction.skin)
    samples = ci_extraction.samples.groupby("session").head(2)
    assert len(samples) >= 4
    for row in samples.itertuples():
        skin = ranges.get(row.giver, SkinRange())
        path = ci_study.root / "recordings" / row.session / "rgb" / row.frame
        result = extract_frame_file(path, ci_study.objects, detector, ExtractionConfig(skin=skin))
        assert isinstance(result, Observation), (row.session, row.frame, result)
        np.testing.assert_array_equal(result.features.raw(), [getattr(row, n) for n in RAW_FEATURES])
        assert result.rotation_degrees == row.rotation_deg
        assert tuple(result.grasp.centre) == (row.grasp_cx, row.grasp_cy)
        _, again = observe_frame(ci_study, row.session, row.frame, detector, skin)
        np.testing.assert_array_equal(again.features.raw(), result.features.raw())


@pytest.fixture(scope="module")
def video_study(tmp_path_factory, ci_study):
    """The ci twin's first session, its first 24 frames as an MJPG video, extracted thesis-style."""
    session = ci_study.sessions[0]
    frames = session.frames()[:24]
    root = tmp_path_factory.mktemp("video") / "video-study"
    shutil.copytree(ci_study.root / "objects", root / "objects")
    shutil.copy(ci_study.root / "study.yaml", root / "study.yaml")
    folder = root / "recordings" / session.name
    folder.mkdir(parents=True)
    shutil.copy(session.folder / "session.yaml", folder / "session.yaml")
    writer = cv2.VideoWriter(str(folder / "colour.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 30, (1920, 1080))
    assert writer.isOpened()
    for path in frames:
        writer.write(read_image(path))
    writer.release()
    video = extract_study(root, root.parent / "out", StudyExtractionConfig(filter="thesis", calibration="fixed"),
                          workers=1, progress=False)
    return Study.open(root), frames, video


def test_a_video_file_is_read_like_a_frame_folder(video_study, ci_extraction):
    study, frames, video = video_study
    session = study.sessions[0]
    assert len(video.frames) == len(frames)
    assert list(video.frames["frame"]) == [f"{k:05d}" for k in range(len(frames))]
    # the same tags found as in the JPEG frames (MJPG recompression may flip one borderline frame)
    from_folder = ci_extraction.frames.set_index(["session", "frame"])
    expected = [pd.notna(from_folder.loc[(session.name, p.name), "tag_id"]) for p in frames]
    located = video.frames["tag_id"].notna().to_list()
    assert sum(expected) >= 8
    assert sum(a == b for a, b in zip(located, expected)) >= len(frames) - 1


def test_a_video_sample_is_drawn_from_its_video(video_study, detector):
    study, _, video = video_study
    source = session_source(study.sessions[0].folder)
    decoded = dict(read_frames(source))
    assert len(video.samples) >= 3
    for row in video.samples.iloc[[0, len(video.samples) // 2, -1]].itertuples():
        frame, result = observe_frame(study, row.session, row.frame, detector)
        np.testing.assert_array_equal(frame, decoded[row.frame])        # the seek finds the frame read in order
        assert isinstance(result, Observation), (row.frame, result)
        np.testing.assert_array_equal(result.features.raw(), [getattr(row, n) for n in RAW_FEATURES])
    with pytest.raises(UnreadableImageError):
        read_frame(source, f"{len(decoded):05d}")
    with pytest.raises(StudyError):
        observe_frame(study, "no-such-session", "00000", detector)


@pytest.mark.thesis_data
def test_skin_segmentation_on_the_thesis_real_hands(thesis_data):
    """The thesis's figure frames have their tags drawn over, so only the skin segmentation is
    tested on them: on the masked objects it published (``<n>_obj.jpg``, grasp drawn in red), the
    largest skin region lies inside the red rectangle the thesis drew."""
    for n in (3, 4, 5):
        image = read_image(thesis_data / "figure-frames" / f"{n}_obj.jpg")
        red = (image[..., 2] > 200) & (image[..., 1] < 60) & (image[..., 0] < 60)
        ys, xs = np.nonzero(red)
        clean = image.copy()
        clean[cv2.dilate(red.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0] = 0   # hide the drawing
        grasp = find_grasp(clean)
        assert grasp is not None, n
        assert xs.min() - 5 <= grasp.centre[0] <= xs.max() + 5 and ys.min() - 5 <= grasp.centre[1] <= ys.max() + 5, n


def _count_decodes(monkeypatch):
    """Every frame name the extraction decodes (in this process: ``workers=1``)."""
    import handoverlib.study.extraction as extraction

    decoded = []
    real = extraction.read_frames

    def counting(source, names=None, **kwargs):
        for name, frame in real(source, names, **kwargs):
            decoded.append((source.parent.name, name))
            yield name, frame
    monkeypatch.setattr(extraction, "read_frames", counting)
    return decoded


def test_each_frame_is_decoded_once_and_the_tables_are_the_same(ci_study, ci_extraction, tmp_path, monkeypatch):
    """The calibrated pass measures the grasps on the first pass's object images: no frame is
    decoded twice, and every table equals the one of decoding the located frames again."""
    import handoverlib.study.extraction as extraction

    decoded = _count_decodes(monkeypatch)
    once = extract_study(ci_study, tmp_path / "once", workers=1, progress=False)
    frames = sum(len(s.frames()) for s in ci_study.sessions)
    assert len(decoded) == len(set(decoded)) == frames
    assert not list((tmp_path / "once" / "cache").glob("*.objects*.npz")), "the kept objects outlive the run"
    decoded.clear()
    monkeypatch.setattr(extraction, "_read_kept_objects", lambda *args: {})
    twice = extract_study(ci_study, tmp_path / "twice", workers=1, progress=False)
    located = int(once.frames["rotation_deg"].notna().sum())
    assert len(decoded) == frames + located
    for table in ("frames", "samples", "rejections", "skin"):
        pd.testing.assert_frame_equal(getattr(once, table), getattr(twice, table))
        pd.testing.assert_frame_equal(getattr(once, table), getattr(ci_extraction, table))


def test_damaged_kept_objects_are_decoded_again(ci_study, ci_extraction, tmp_path, monkeypatch, caplog):
    import handoverlib.study.extraction as extraction

    def damaged(path, kept):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"PK\x03\x04 damaged")
    monkeypatch.setattr(extraction, "_write_kept_objects", damaged)
    with caplog.at_level("WARNING", logger="handoverlib.study.cache"):
        result = extract_study(ci_study, tmp_path / "out", workers=1, progress=False)
    assert "decoding those frames again" in caplog.text
    pd.testing.assert_frame_equal(result.samples, ci_extraction.samples)


def test_a_study_opened_from_a_string_path_reads_as_from_a_path(ci_study):
    by_string = Study(str(ci_study.root))
    assert isinstance(by_string.root, Path) and by_string.root == ci_study.root
    assert by_string.object_names == ci_study.object_names
    assert by_string.truth("frames").equals(ci_study.truth("frames"))


def test_the_extract_command_passes_the_fast_paths(monkeypatch, tmp_path, capsys):
    """``handover extract --decode/--tag-search``: the defaults are StudyExtractionConfig's, the
    choices reach the settings, and one the thesis-code convention refuses is named before any work."""
    from handoverlib.study import extraction
    from handoverlib.workflow.cli import build_parser, main

    defaults, study = build_parser().parse_args(["extract", "study"]), StudyExtractionConfig()
    assert (defaults.decode, defaults.tag_search, defaults.observation) == (study.decode, study.tag_search,
                                                                            study.observation)
    seen = []

    def fake(study, out, settings, **kwargs):
        seen.append(settings)
        return extraction.StudyExtraction(pd.DataFrame(), pd.DataFrame(), pd.DataFrame({"reason": []}), pd.DataFrame())

    monkeypatch.setattr(extraction, "extract_study", fake)
    assert main(["extract", str(tmp_path), "--out", str(tmp_path / "out"), "--decode", "partial",
                 "--tag-search", "tracked"]) == 0
    assert (seen[0].decode, seen[0].tag_search) == ("partial", "tracked")
    assert main(["extract", str(tmp_path), "--out", str(tmp_path / "out"), "--tag-search", "coarse"]) == 0
    assert main(["extract", str(tmp_path), "--out", str(tmp_path / "out"), "--observation", "tagless"]) == 0
    assert seen[1].tag_search == "coarse" and seen[2].observation == "tagless"
    assert main(["extract", str(tmp_path), "--convention", "thesis-code", "--decode", "partial"]) == 2
    assert len(seen) == 3 and "thesis-code convention" in capsys.readouterr().err
    assert main(["extract", str(tmp_path), "--observation", "tagless", "--tag-search", "coarse"]) == 2
    assert len(seen) == 3 and "tagless" in capsys.readouterr().err


def test_extractions_compared_against_the_truth(ci_study, ci_extraction):
    from handoverlib.classification.classes import true_classes
    from handoverlib.clustering.settings import ClusteringConfig
    from handoverlib.synth.evaluate import compare_extractions

    fewer = extraction_with_fewer_samples(ci_extraction)
    table = compare_extractions({"all": ci_extraction, "fewer": fewer}, ci_study.truth("frames"), ClusteringConfig(),
                                true_classes(ci_study))
    assert list(table.index) == ["all", "fewer"]
    assert table.loc["all", "samples"] == len(ci_extraction.samples) == table.loc["fewer", "samples"] + 1
    assert table.loc["all", "frames_differing_from_first"] == 0 == table.loc["fewer", "frames_differing_from_first"] - 1
    assert 0 < table.loc["all", "rotation_error_median_deg"] < 1 and table.loc["all", "k"] >= 2
    assert 0 <= table.loc["all", "ari"] <= 1 and 0 < table.loc["all", "recall"] <= 1


def extraction_with_fewer_samples(run):
    """``run`` with its first sample rejected (as the filter would)."""
    from dataclasses import replace

    first = run.samples.iloc[0]
    frames = run.frames.copy()
    hit = (frames["session"] == first["session"]) & (frames["frame"] == first["frame"])
    frames.loc[hit, ["status", "reason"]] = ["rejected", "object-moving"]
    return replace(run, frames=frames, samples=run.samples.iloc[1:].reset_index(drop=True))
