"""`handover study init` and `handover study check`: a hand-made study's mistakes found at once,
each with its file and a fix, before extraction; the twin has none."""
from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from handoverlib.study.check import check_study
from handoverlib.study.skeleton import init_study


@pytest.fixture(scope="module")
def small_study(ci_study, tmp_path_factory) -> Path:
    """A valid study cut from the ci twin: its objects, two sessions of 6 frames, two objects' captures."""
    out = tmp_path_factory.mktemp("small") / "study"
    out.mkdir()
    shutil.copy(ci_study.root / "study.yaml", out / "study.yaml")
    shutil.copytree(ci_study.root / "objects", out / "objects")
    for session in ci_study.sessions[:2]:
        target = out / "recordings" / session.name
        (target / "rgb").mkdir(parents=True)
        shutil.copy(session.folder / "session.yaml", target / "session.yaml")
        for frame in sorted((session.folder / "rgb").glob("*.jpg"))[:6]:
            shutil.copy(frame, target / "rgb" / frame.name)
    for part, names in (("captures", ("hammer", "knife")), ("test-captures", ("spoon",))):
        for name in names:
            shutil.copytree(ci_study.root / part / name, out / part / name)
    return out


def _broken(small_study: Path, tmp_path: Path, breaks) -> Path:
    study = tmp_path / "study"
    shutil.copytree(small_study, study)
    breaks(study)
    return study


def _session(study: Path) -> Path:
    return sorted((study / "recordings").iterdir())[0]


def _edit_yaml(path: Path, change) -> None:
    data = yaml.safe_load(path.read_text())
    change(data)
    path.write_text(yaml.safe_dump(data))


def _first_frame(study: Path) -> Path:
    return sorted((_session(study) / "rgb").glob("*.jpg"))[0]


def _paint_tag(frame: Path, tag_id: int) -> None:
    """A tag36h11 marker of ``tag_id`` painted in the middle of the (mirrored) frame's ROI."""
    from handoverlib.synth.render import tag_marker

    image = cv2.imread(str(frame))
    marker = tag_marker(tag_id, 60)
    marker = marker if marker.ndim == 3 else cv2.cvtColor(marker, cv2.COLOR_GRAY2BGR)
    rows, cols = image.shape[:2]
    y, x = rows // 2 - 30, cols // 2 - 30
    image[y - 12:y + 72, x - 12:x + 72] = 255                       # the white surround a tag needs
    image[y:y + 60, x:x + 60] = cv2.flip(marker, 1)
    cv2.imwrite(str(frame), image, [cv2.IMWRITE_JPEG_QUALITY, 95])


BROKEN = {
    "no study.yaml": (lambda s: (s / "study.yaml").unlink(), "study.yaml", "missing"),
    "study.yaml not YAML": (lambda s: (s / "study.yaml").write_text("objects: [1, 2\n"), "study.yaml", "YAML"),
    "objects not a mapping": (lambda s: _edit_yaml(s / "study.yaml", lambda d: d.update(objects=["hammer"])),
                              "study.yaml", "tag ids to names"),
    "a tag id that is not a number": (lambda s: _edit_yaml(s / "study.yaml", lambda d: d["objects"].update({"x": "pen"})),
                                      "study.yaml", "whole number"),
    "two tags with one name": (lambda s: _edit_yaml(s / "study.yaml", lambda d: d["objects"].update({99: "hammer"})),
                               "study.yaml", "two tags"),
    "an object without a reference": (lambda s: _edit_yaml(s / "study.yaml", lambda d: d["objects"].update({99: "ladle"})),
                                      "objects/objects.db", "no line"),
    "a bad test object": (lambda s: _edit_yaml(s / "study.yaml", lambda d: d.update(test_objects={100: "spoon"})),
                          "study.yaml", "[name, class]"),
    "no objects.db": (lambda s: (s / "objects" / "objects.db").unlink(), "objects/objects.db", "missing"),
    "a malformed objects.db line": (lambda s: (s / "objects" / "objects.db").open("a").write("hammer.jpg 2 oops\n"),
                                    "objects/objects.db", "not an objects.db line"),
    "a missing reference image": (lambda s: (s / "objects" / "2.jpg").unlink(), "objects/2.jpg", "missing"),
    "a mask that does not fit its image": (
        lambda s: cv2.imwrite(str(s / "objects" / "2_mask.jpg"), np.zeros((40, 30), np.uint8)),
        "objects/2_mask.jpg", "30x40"),
    "an unreadable mask": (lambda s: (s / "objects" / "3_mask.jpg").write_bytes(b"not a jpeg"),
                           "objects/3_mask.jpg", "cannot be read"),
    "no recordings": (lambda s: shutil.rmtree(s / "recordings"), "recordings", "no session"),
    "a session without session.yaml": (lambda s: (_session(s) / "session.yaml").unlink(), "session.yaml", "missing"),
    "a session.yaml without giver": (lambda s: _edit_yaml(_session(s) / "session.yaml", lambda d: d.pop("giver")),
                                     "session.yaml", "no giver"),
    "a giver equal to the receiver": (
        lambda s: _edit_yaml(_session(s) / "session.yaml", lambda d: d.update(receiver=d["giver"])),
        "session.yaml", "same person"),
    "a session with no frames": (lambda s: [p.unlink() for p in (_session(s) / "rgb").iterdir()], "recordings/", "no frames"),
    "frames of mixed sizes": (
        lambda s: cv2.imwrite(str(_first_frame(s)), cv2.resize(cv2.imread(str(_first_frame(s))), (960, 540))),
        "/rgb", "960x540"),
    "a frame that is not an image": (lambda s: _first_frame(s).write_bytes(b"\0" * 100), ".jpg", "not an image"),
    "a tag no object carries": (lambda s: _paint_tag(_first_frame(s), 300), "recordings/", "tag 300"),
    "a capture without its depth": (lambda s: next((s / "captures" / "hammer" / "depth").iterdir()).unlink(),
                                    "captures/hammer/registered", "no depth file"),
    "a depth file of the wrong size": (lambda s: next((s / "captures" / "knife" / "depth").iterdir()).write_bytes(b"\0" * 99),
                                       "captures/knife/depth", "99 bytes"),
    "captures of an unknown object": (lambda s: (s / "captures" / "hammer").rename(s / "captures" / "ladle"),
                                      "captures/ladle", "no object 'ladle'"),
    "test captures of an unlisted object": (lambda s: (s / "test-captures" / "spoon").rename(s / "test-captures" / "ladle"),
                                            "test-captures/ladle", "test_objects"),
}


def test_a_valid_study_and_the_twins_have_no_problem(small_study, ci_study):
    assert check_study(small_study) == []
    assert check_study(ci_study.root) == []


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_every_fault_of_a_broken_study_is_found_with_its_file_and_a_fix(small_study, tmp_path, case):
    breaks, path, text = BROKEN[case]
    problems = check_study(_broken(small_study, tmp_path, breaks))
    matching = [p for p in problems if path in p.path and text in f"{p.where} {p.what}"]
    assert matching, f"{case}: {[str(p) for p in problems]}"
    assert all(p.fix for p in problems)


def test_several_faults_are_listed_at_once(small_study, tmp_path):
    def breaks(s):
        (s / "objects" / "2.jpg").unlink()
        (_session(s) / "session.yaml").unlink()
        next((s / "captures" / "knife" / "depth").iterdir()).write_bytes(b"\0")
    assert len(check_study(_broken(small_study, tmp_path, breaks))) >= 3


def test_init_writes_a_skeleton_that_check_explains_and_refuses_a_full_folder(tmp_path):
    written = init_study(tmp_path / "lab")
    assert {p.name for p in written} == {"study.yaml", "session.yaml", "README.txt"}
    problems = check_study(tmp_path / "lab")
    assert any("objects.db" in p.path for p in problems) and any("no frames" in p.what for p in problems)
    with pytest.raises(Exception, match="not an empty folder"):
        init_study(tmp_path / "lab")


def test_extraction_stops_on_a_blocking_problem_and_names_every_one(small_study, tmp_path):
    from handoverlib.study import StudyError, extract_study

    def breaks(s):
        (s / "objects" / "2.jpg").unlink()
        (_session(s) / "session.yaml").unlink()
    study = _broken(small_study, tmp_path, breaks)
    with pytest.raises(StudyError, match=r"(?s)2 problem\(s\).*2\.jpg.*session\.yaml"):
        extract_study(study, tmp_path / "out", workers=1, progress=False)
    assert not (tmp_path / "out" / "samples.parquet").exists()


def test_extraction_carries_on_past_a_frame_or_capture_fault(small_study, tmp_path):
    from handoverlib.study import extract_study

    def breaks(s):
        _first_frame(s).write_bytes(b"\0" * 100)                                  # a frame: its rejection
        next((s / "captures" / "knife" / "depth").iterdir()).write_bytes(b"\0")   # not extraction's input
        _edit_yaml(s / "study.yaml", lambda d: d.update(test_objects={100: "spoon"}))
    study = _broken(small_study, tmp_path, breaks)
    assert all(not p.blocking for p in check_study(study))
    result = extract_study(study, tmp_path / "out", workers=1, progress=False)
    assert "unreadable-image" in set(result.rejections["reason"])


def test_a_bag_session_with_an_ambiguous_topic_is_named(small_study, tmp_path):
    from bags import write_bag

    def breaks(s):
        session = _session(s)
        frames = [(i + 1, p.read_bytes()) for i, p in enumerate(sorted((session / "rgb").glob("*.jpg")))]
        shutil.rmtree(session / "rgb")
        write_bag(session / "recording", frames, extra_topics=("/camera/depth/compressed",))
    problems = check_study(_broken(small_study, tmp_path, breaks))
    assert any("several image topics" in p.what and "colour_topic" in p.fix for p in problems)
