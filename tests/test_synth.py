"""The synthetic twin: layout, truth, determinism, and the per-frame extraction measured on it."""
import hashlib

import cv2
import numpy as np
import pytest
import yaml

from handoverlib.errors import ProfileError
from handoverlib.imageio import read_image
from handoverlib.study.layout import Study
from handoverlib.synth import SynthConfig, generate_study
from handoverlib.synth.catalogue import CATALOGUE, TEST, TRAINING
from handoverlib.synth.drawing import render_object
from handoverlib.synth.evaluate import evaluate_frames, summarise
from handoverlib.thesis import TRAINING_OBJECTS

TINY = dict(participants=2, frames_per_phase={p: 1 for p in ("fetching", "approach", "moment", "exchange", "after")},
            captures_per_object=1, test_captures_per_object=1)


def digest(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_catalogue_matches_the_thesis():
    assert {s.tag_id: s.name for s in TRAINING} == TRAINING_OBJECTS
    assert len(TEST) == 12 and all(not s.training for s in TEST)
    assert {s.handover_class for s in TRAINING} == {"A", "B", "C", "D", "E"}


@pytest.mark.parametrize("tag_id", sorted(CATALOGUE))
def test_every_modelled_reference_decodes(tag_id, detector):
    obj = render_object(CATALOGUE[tag_id])
    assert [d.tag_id for d in detector.detect(obj.image)] == [tag_id]
    assert obj.image.shape == (500, 500, 3) and set(np.unique(obj.mask)) == {0, 255}
    # one piece, as a real object: the pipeline measures the mask's largest contour
    n_parts, _ = cv2.connectedComponents((obj.mask > 0).astype(np.uint8))
    assert n_parts - 1 == 1, f"{obj.spec.name}: the mask falls apart in {n_parts - 1} pieces"


def test_same_seed_same_bytes_whatever_the_workers(tmp_path):
    a = generate_study(SynthConfig(**TINY), tmp_path / "a", workers=1, progress=False)
    b = generate_study(SynthConfig(**TINY), tmp_path / "b", workers=2, progress=False)
    c = generate_study(SynthConfig(seed=1, **TINY), tmp_path / "c", workers=2, progress=False)
    da, db, dc = digest(a), digest(b), digest(c)
    assert da == db
    # another seed: other pairs, other handovers: hardly a frame in common
    frames_a = {v for k, v in da.items() if "recordings" in k and k.endswith(".jpg")}
    frames_c = {v for k, v in dc.items() if "recordings" in k and k.endswith(".jpg")}
    assert da != dc and len(frames_a & frames_c) < 0.1 * len(frames_a)


def test_layout_and_truth(ci_study):
    root = ci_study.root
    description = yaml.safe_load((root / "study.yaml").read_text())
    assert description["objects"] == TRAINING_OBJECTS
    assert len(description["test_objects"]) == 12
    assert set(ci_study.objects) == set(TRAINING_OBJECTS)
    frames = ci_study.truth("frames")
    assert set(frames["phase"]) == {"fetching", "approach", "moment", "exchange", "after"}
    assert len(ci_study.sessions) == 3 and all(s.giver != s.receiver for s in ci_study.sessions)
    for session in ci_study.sessions:
        assert len(session.frames()) == len(frames[frames["session"] == session.name])
        assert set(frames[frames["session"] == session.name]["tag_id"]) == set(TRAINING_OBJECTS)
    # fetching frames keep the object out of the ROI; moments keep it in
    assert not frames[frames["phase"] == "fetching"]["tag_in_roi"].any()
    assert frames[frames["phase"] == "moment"]["tag_in_roi"].all()
    frame = read_image(ci_study.sessions[0].frames()[0])
    assert frame.shape == (1080, 1920, 3)
    objects = ci_study.truth("objects")
    classes = objects[objects["training"]].set_index("object")["class"]
    assert classes["hammer"] == classes["pen"] == "A" and classes["cup"] == classes["bottle"] == "B"
    assert len({classes["box"], classes["cutters"], classes["tube"], "A", "B"}) == 5
    people = ci_study.truth("participants")
    assert len(people) == 3


def test_the_tag_free_twin_is_the_same_study_without_tags(tmp_path, detector):
    tagged = Study.open(generate_study(SynthConfig(**TINY), tmp_path / "tagged", progress=False))
    free = Study.open(generate_study(SynthConfig(tagged_objects=False, **TINY), tmp_path / "free", progress=False))
    a, b = tagged.truth("frames"), free.truth("frames")
    same = ["session", "frame", "object", "phase", "hands", "rotation_deg", "tag_x", "tag_y", "tag_in_roi", "homography"]
    assert a[same].equals(b[same])                      # the same sessions, poses and truth of where the tag would be
    # the hands are free of the label's pull: some grasps move where the label was
    assert (a["grasp_polygon"] != b["grasp_polygon"]).any()
    seen = a[a["phase"] == "moment"].head(8)
    for _, row in seen.iterrows():
        found = {d.tag_id for d in detector.detect(read_image(free.root / "recordings" / row["session"] / "rgb" /
                                                               row["frame"], mirrored=True))}
        assert row["tag_id"] not in found
        assert row["tag_id"] in {d.tag_id for d in detector.detect(read_image(
            tagged.root / "recordings" / row["session"] / "rgb" / row["frame"], mirrored=True))}
    # the captures are the tagged twin's
    assert digest(tagged.root / "captures") == digest(free.root / "captures")


def test_participants_include_skin_outside_the_thesis_range(tmp_path):
    from handoverlib.synth.behaviour import make_participants
    people = make_participants(11, np.random.default_rng(0))
    assert 2 <= sum(not p.in_thesis_skin_range for p in people) <= 4


def test_rgbd_captures_look_like_kinect_ones(ci_study):
    captures = ci_study.captures("train")
    assert set(captures) == set(TRAINING_OBJECTS.values())
    colour_path, depth_path = captures["glass"][0]
    assert read_image(colour_path).shape == (424, 512, 3)
    depth = np.fromfile(depth_path, "<f4")
    assert depth.size == 512 * 424
    depth = depth.reshape(424, 512)
    valid = depth[depth > 0]
    assert 500 < np.median(valid) < 1600 and 0.01 < (depth == 0).mean() < 0.5
    assert len(ci_study.captures("test")) == 12


def test_every_training_object_has_a_tagged_reference_shot(ci_study, detector):
    """reference-shots/<object>/: the 1080p colour view, the registered image and the depth of one
    tagged shot in the reference pose; the truth maps the colour view to both."""
    table = ci_study.truth("captures")
    assert table.loc[table["split"] != "shot", "rgb_homography"].isna().all()
    shots = table[table["split"] == "shot"].set_index("object")
    assert set(shots.index) == set(TRAINING_OBJECTS.values())
    assert shots["tagged"].all() and shots["rgb_inside"].astype(bool).all() and (shots["rotation_deg"] == 0).all()
    for name in ("hammer", "cup"):
        folder, shot = ci_study.root / "reference-shots" / name, shots.loc[name]
        rgb = read_image(folder / "rgb" / "0.jpg", mirrored=True)
        assert rgb.shape == (1080, 1920, 3) and read_image(folder / "registered" / "0.jpg").shape == (424, 512, 3)
        assert (folder / "depth" / "0").stat().st_size == 512 * 424 * 4
        [tag] = [d for d in detector.detect(rgb) if d.tag_id == shot["tag_id"]]
        to_rgb = np.array(shot["rgb_homography"].split(), np.float64).reshape(3, 3)
        to_registered = np.array(shot["rgb_to_registered"].split(), np.float64).reshape(3, 3)
        placed = np.array(shot["homography"].split(), np.float64).reshape(3, 3)
        np.testing.assert_allclose(to_registered @ to_rgb, placed, atol=1e-6)
        reference = ci_study.objects[int(shot["tag_id"])]
        corners = cv2.perspectiveTransform(np.asarray(reference.tag_corners, np.float64)[None], to_rgb)[0]
        assert np.abs(np.asarray(tag.corners) - corners).max() < 1.5        # the reference's scale, where the truth says


def test_the_export_is_the_study_as_a_lab_has_it(ci_study, tmp_path):
    """export_as_user: no truth, no reference objects, no test captures; one session a ROS bag of
    the twin's JPEG bytes, the others JPEG folders; the manifest names each object's shot."""
    import json

    from handoverlib.study.check import check_study
    from handoverlib.study.sources import frame_names, read_frames, session_source
    from handoverlib.synth.export import export_as_user

    exported = export_as_user(ci_study.root, tmp_path / "lab", bag_session=1)
    study = Study.open(exported.root)
    assert sorted(p.name for p in exported.root.iterdir()) == [
        "captures", "manifest.json", "objects", "recordings", "reference-shots", "study.yaml"]
    assert study.object_names == ci_study.object_names and not study.description.get("test_objects")
    assert not {"fingerprint", "generator", "kind", "seed"} & set(study.description)
    assert not any((exported.root / "objects").iterdir())
    assert {k: len(v) for k, v in study.captures("train").items()} == {k: len(v) for k, v in ci_study.captures("train").items()}
    manifest = json.loads(exported.manifest.read_text())
    assert [(o["tag_id"], o["name"]) for o in manifest["objects"]] == sorted(ci_study.object_names.items())
    assert all((exported.root / o["capture"]).parent.joinpath("rgb", "0.jpg").is_file() for o in manifest["objects"])
    twin_session, bagged = ci_study.sessions[1], study.sessions[1]
    source = session_source(bagged.folder)
    assert source == exported.bag and bagged.mirrored is True and manifest["bag"]["session"] == bagged.name
    names = frame_names(source)
    assert [exported.bag_frames[n] for n in names] == [f.name for f in twin_session.frames()]
    for name, frame in read_frames(source, names[:3], mirrored=True):
        assert (frame == read_image(twin_session.folder / "rgb" / exported.bag_frames[name], mirrored=True)).all()
    assert [p.name for p in study.sessions[0].frames()] == [p.name for p in ci_study.sessions[0].frames()]
    problems = check_study(exported.root, sample_frames=0)
    assert [p.path for p in problems] == ["objects/objects.db"]            # the objects are the user's to make


def test_extraction_recovers_the_truth_on_handover_moments(ci_study):
    frames = ci_study.truth("frames")
    result = evaluate_frames(ci_study, frames[frames["phase"] == "moment"])
    summary = summarise(result)
    print({k: round(v, 3) for k, v in summary.items()})
    assert summary["tag_decoded"] >= 0.95
    assert summary["rotation_error_median_deg"] <= 2.0
    assert summary["grasp_centre_error_median_px"] <= 10.0


def test_bad_study_settings_are_named():
    with pytest.raises(ProfileError, match="study.people: unknown key"):
        SynthConfig.from_dict({"people": 3})
    with pytest.raises(ProfileError, match="participants must be int"):
        SynthConfig.from_dict({"participants": "3"})
    with pytest.raises(ProfileError, match="frames_per_phase"):
        SynthConfig.from_dict({"frames_per_phase": {"moment": 2}})
    with pytest.raises(ProfileError, match="objects_source"):
        SynthConfig.from_dict({"objects_source": "clay"})


@pytest.mark.thesis_data
def test_real_reference_objects_can_replace_the_modelled_ones(tmp_path, thesis_data):
    study = Study.open(generate_study(SynthConfig(objects_source="real", **TINY), tmp_path / "real",
                                      workers=2, progress=False, real_objects=thesis_data / "objects"))
    frames = study.truth("frames")
    summary = summarise(evaluate_frames(study, frames[frames["phase"] == "moment"]))
    assert summary["tag_decoded"] >= 0.95 and summary["rotation_error_median_deg"] <= 2.0


def test_a_folder_the_package_did_not_generate_is_never_deleted(tmp_path):
    from handoverlib.errors import HandoverError
    from handoverlib.synth.study import TWIN_MARKER, clear_twin_folder

    mine = tmp_path / "thesis"
    (mine / "notes").mkdir(parents=True)
    (mine / "thesis-draft.tex").write_text("months of work")
    with pytest.raises(HandoverError, match="refusing to replace a folder handoverlib did not generate"):
        clear_twin_folder(mine)
    assert (mine / "thesis-draft.tex").read_text() == "months of work" and (mine / "notes").is_dir()
    with pytest.raises(HandoverError, match="not a folder"):
        clear_twin_folder(mine / "thesis-draft.tex")
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / TWIN_MARKER).write_text("")
    (twin / "old.jpg").write_bytes(b"1")
    clear_twin_folder(twin)
    assert not twin.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    clear_twin_folder(empty)                    # an empty folder is used as it is
    assert empty.is_dir()


def test_a_profile_name_must_name_a_folder(tmp_path):
    from conftest import WORKSPACE
    from handoverlib.errors import ProfileError
    from handoverlib.workflow.profiles import load_profile

    dots = tmp_path / "..yaml"
    dots.write_text("extends: ci\n")
    with pytest.raises(ProfileError, match="named with letters, digits"):
        load_profile(dots, WORKSPACE)
