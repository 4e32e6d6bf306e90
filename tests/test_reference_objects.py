"""`handover objects add`: reference objects made from shots, against the thesis's hand-made ones,
the named rejections of bad shots, and what the command writes into a study."""
from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml

from handoverlib.frames.objects import load_objects, read_objects_db
from handoverlib.frames.tags import TagDetector
from handoverlib.rgbd.reference import (ReferenceRejected, Shot, add_to_objects, compare_to_reference, make_reference,
                                        read_shot)
from handoverlib.study.skeleton import init_study
from handoverlib.workflow.cli import main

pytestmark = pytest.mark.thesis_data


@pytest.fixture(scope="module")
def detector():
    with TagDetector() as d:
        yield d


@pytest.fixture(scope="module")
def made_table(thesis_data, detector) -> pd.DataFrame:
    """Every published object's shots remade: view, IoU with the author's mask, centre distance."""
    author = load_objects(thesis_data / "objects")
    shots = pd.read_csv(thesis_data / "captures" / "captures.csv", dtype={"capture": str})
    rows = []
    for _, row in shots[shots["tag_id"].isin(list(author))].iterrows():
        tag = int(row["tag_id"])
        try:
            made = make_reference(read_shot(thesis_data / "captures" / row["capture"]), detector, tag_id=tag)
        except ReferenceRejected as exc:
            rows.append({"object": row["object"], "rejected": exc.reason})
            continue
        ref = author[tag]
        rows.append({"object": row["object"], "view": made.view, "rejected": "",
                     **compare_to_reference(made.tag_corners, made.mask, made.centre,
                                            ref.tag_corners, ref.mask, ref.shape.centre)})
    return pd.DataFrame(rows)


@pytest.mark.slow
def test_made_references_match_the_authors_hand_made_ones(made_table):
    kept = made_table[made_table["rejected"] == ""]
    per_object = kept.groupby("object").agg(view=("view", "first"), iou=("iou", "median"),
                                            centre=("centre_px", "median"))
    # the acceptance, over all 15 objects, a rejected one counted as IoU 0 (measured: median
    # 0.915; least top-down 0.803, the scissors; centre 1.2 px)
    ious = per_object["iou"].reindex(sorted(set(made_table["object"])), fill_value=0.0)
    assert len(ious) == 15
    assert ious.median() >= 0.90
    top_down = per_object[per_object["view"] == "top-down"]
    assert len(top_down) == 10                       # every tool, the box and the tube lie on the mat
    assert top_down["iou"].min() >= 0.75
    assert per_object["centre"].median() <= 5.0
    # the side views: the can and the cup are made; the glass objects are named rejections or poor
    assert set(made_table.loc[made_table["rejected"] != "", "rejected"]) <= {"no object"}


def test_written_corners_are_those_a_detector_finds_in_the_written_image(thesis_data, detector, tmp_path):
    made = make_reference(read_shot(thesis_data / "captures" / "rgb" / "10.jpg"), detector)
    record = add_to_objects(tmp_path, made, detector)
    written = load_objects(tmp_path)[made.tag_id]           # the db as written and parsed again
    found = [d for d in detector.detect(written.image) if d.tag_id == made.tag_id]
    assert len(found) == 1
    np.testing.assert_allclose(found[0].corners, written.tag_corners, atol=0.02)
    # and the JPEG's re-encoding moved them little from the colour image's own detection
    np.testing.assert_allclose(record.tag_corners, made.tag_corners, atol=0.5)
    assert written.image.shape == (500, 500, 3) and written.mask.shape == (500, 500)
    assert made.view == "top-down"
    # the reference is cut at the colour image's own scale: its tag keeps its size
    side = np.linalg.norm(record.tag_corners[0] - record.tag_corners[1])
    assert abs(side - 59.15) < 1.0                   # the author's pen reference: 59.15 px


def _shot(thesis_data, n: str) -> Shot:
    return read_shot(thesis_data / "captures" / n)


def test_a_shot_without_a_tag_is_rejected_by_name(thesis_data, detector):
    shot = _shot(thesis_data, "10")
    blank = np.full_like(shot.colour, 40)
    with pytest.raises(ReferenceRejected) as caught:
        make_reference(Shot(blank, None, "blank"), detector)
    assert caught.value.reason == "no tag" and "blank" in str(caught.value)


def test_a_shot_with_several_tags_is_rejected_unless_one_is_named(thesis_data, detector):
    shot = _shot(thesis_data, "9")                   # the scalpel among the pen and the scissors
    with pytest.raises(ReferenceRejected) as caught:
        make_reference(shot, detector)
    assert caught.value.reason == "several tags" and "--tag" in str(caught.value)
    assert make_reference(shot, detector, tag_id=4).tag_id == 4


def test_a_tag_alone_is_no_object(thesis_data, detector):
    shot = _shot(thesis_data, "10")
    tag = [d for d in detector.detect(shot.colour)][0]
    mat = cv2.GaussianBlur(np.random.default_rng(0).normal(45, 3, shot.colour.shape).astype(np.float32), (5, 5), 0)
    only = np.clip(mat, 0, 255).astype(np.uint8)
    quad = np.zeros(shot.colour.shape[:2], np.uint8)
    centre = tag.corners.mean(axis=0)
    cv2.fillConvexPoly(quad, np.round(centre + (tag.corners - centre) * 1.2).astype(np.int32), 1)
    only[quad > 0] = shot.colour[quad > 0]
    with pytest.raises(ReferenceRejected) as caught:
        make_reference(Shot(only, None, "tag-only"), detector)
    assert caught.value.reason == "no object"


def test_an_object_larger_than_the_reference_is_cut_by_the_frame(thesis_data, detector):
    shot = _shot(thesis_data, "7")                   # the hammer, seen 2.5x closer
    tag = detector.detect(shot.colour)[0]
    zoom = cv2.getRotationMatrix2D(tuple(map(float, tag.centre)), 0, 2.5)
    near = cv2.warpAffine(shot.colour, zoom, shot.colour.shape[1::-1], flags=cv2.INTER_LINEAR)
    with pytest.raises(ReferenceRejected) as caught:
        make_reference(Shot(near, None, "near"), detector)
    assert caught.value.reason == "cut by the frame"


def test_an_object_near_the_picture_s_edge_gets_a_window_moved_to_hold_it(thesis_data, detector):
    shot = _shot(thesis_data, "10")
    tag = detector.detect(shot.colour)[0]
    shift = np.float32([[1, 0, 100 - tag.centre[0]], [0, 1, 0]])
    moved = cv2.warpAffine(shot.colour, shift, shot.colour.shape[1::-1], borderValue=(40, 40, 40))
    made = make_reference(Shot(moved, None, "edge"), detector)
    assert made.origin[0] == 0 and made.image.shape == (500, 500, 3)
    assert abs(made.tag_corners.mean(axis=0)[0] - 100) < 2          # the tag where it lies, not centred
    with pytest.raises(ReferenceRejected) as caught:
        x, y = np.round(tag.centre).astype(int)
        make_reference(Shot(np.ascontiguousarray(shot.colour[y - 200:y + 200, x - 200:x + 200]), None, "small"), detector)
    assert caught.value.reason == "picture too small"


@pytest.fixture
def study_with_shots(thesis_data, tmp_path) -> tuple[Path, Path]:
    study = tmp_path / "study"
    init_study(study, "lab")
    shots = tmp_path / "shots"
    for part, name in (("rgb", "10.jpg"), ("registered", "10.jpg"), ("depth", "10"), ("rgb", "3.jpg")):
        (shots / part).mkdir(parents=True, exist_ok=True)
        shutil.copy(thesis_data / "captures" / part / name, shots / part / name)
    return study, shots


def test_objects_add_writes_the_object_into_the_study(study_with_shots, capsys):
    study, shots = study_with_shots
    draw = study.parent / "drawn.jpg"
    assert main(["objects", "add", str(study), str(shots / "10"), "--name", "pen", "--draw", str(draw)]) == 0
    out = capsys.readouterr().out
    assert "tag 3 'pen'" in out and "top-down" in out and draw.is_file()
    names = yaml.safe_load((study / "study.yaml").read_text())["objects"]
    assert names[3] == "pen"
    assert "# Every tagged object" in (study / "study.yaml").read_text()      # the comments stay
    [record] = read_objects_db(study / "objects" / "objects.db")
    assert record.tag_id == 3 and (study / "objects" / "3.jpg").is_file() and (study / "objects" / "3_mask.jpg").is_file()
    assert load_objects(study / "objects", names)[3].name == "pen"
    assert not list((study / "objects").glob(".*"))                          # nothing left over

    before = (study / "objects" / "objects.db").read_bytes()
    assert main(["objects", "add", str(study), str(shots / "rgb" / "10.jpg"), "--name", "pen"]) == 2
    assert "--replace" in capsys.readouterr().err
    assert (study / "objects" / "objects.db").read_bytes() == before
    assert main(["objects", "add", str(study), str(shots / "10"), "--name", "pen", "--replace"]) == 0
    assert len(read_objects_db(study / "objects" / "objects.db")) == 1


def test_objects_add_from_colour_alone_says_so(study_with_shots, capsys):
    study, shots = study_with_shots
    assert main(["objects", "add", str(study), str(shots / "3"), "--name", "brush"]) == 0
    assert "colour only" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["{shots}/99", "--name", "x"], "no colour image"),
    (["{shots}/10", "--name", "a:b"], "without ':'"),
    (["{shots}/10", "--name", "pen", "--tag", "7"], "no tag 7"),
    (["{shots}/10", "--name", "pen", "--draw", "{shots}/drawn.txt"], ".jpg"),
])
def test_objects_add_bad_input_is_named(study_with_shots, capsys, args, message):
    study, shots = study_with_shots
    try:
        code = main(["objects", "add", str(study), *[a.format(shots=shots) for a in args]])
    except SystemExit as exc:                      # a usage error, before any work
        code = exc.code
    assert code in (1, 2)
    assert message in capsys.readouterr().err
    assert not (study / "objects" / "objects.db").exists()
    assert "pen" not in (study / "study.yaml").read_text() and "'x'" not in (study / "study.yaml").read_text()


def test_a_refused_add_leaves_the_study_as_it_was(study_with_shots, capsys):
    study, shots = study_with_shots
    (study / "objects" / "objects.db").write_text("not a db line\n")
    before = (study / "study.yaml").read_bytes()
    assert main(["objects", "add", str(study), str(shots / "10"), "--name", "pen"]) == 2
    assert "objects.db" in capsys.readouterr().err
    assert (study / "study.yaml").read_bytes() == before
    assert sorted(p.name for p in (study / "objects").iterdir()) == ["objects.db"]


def test_a_name_yaml_would_read_as_a_boolean_is_quoted(study_with_shots):
    study, shots = study_with_shots
    assert main(["objects", "add", str(study), str(shots / "10"), "--name", "yes"]) == 0
    assert yaml.safe_load((study / "study.yaml").read_text())["objects"][3] == "yes"


def test_a_hand_made_reference_goes_in_with_its_mask(thesis_data, study_with_shots, capsys, tmp_path):
    study, _ = study_with_shots
    objects = thesis_data / "objects"
    assert main(["objects", "add", str(study), str(objects / "3.jpg"), "--mask", str(objects / "3_mask.jpg"),
                 "--name", "pen"]) == 0
    assert "made by hand" in capsys.readouterr().out
    made, author = load_objects(study / "objects")[3], load_objects(objects)[3]
    np.testing.assert_allclose(made.tag_corners, author.tag_corners, atol=0.05)
    blank = tmp_path / "blank_mask.png"
    cv2.imwrite(str(blank), np.zeros((500, 500), np.uint8))
    assert main(["objects", "add", str(study), str(objects / "3.jpg"), "--mask", str(blank), "--name", "pen",
                 "--replace"]) == 1
    assert "tag outside the mask" in capsys.readouterr().err
