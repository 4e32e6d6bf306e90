"""The image set: building it from captures, balancing by class/object and by objects, folds."""
from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from handoverlib.classification.augment import AugmentConfig
from handoverlib.classification.dataset import (
    COLUMNS,
    balance,
    build_image_set,
    counts,
    leaked_photos,
    split_folds,
)
from handoverlib.errors import DatasetError
from handoverlib.imageio import write_image
from handoverlib.study.layout import Study


def make_table(images_per_object: dict[tuple[str, str], int], copies: int = 1) -> pd.DataFrame:
    """Rows for (class, object) -> number of images; ``copies`` images share one photograph."""
    rows = []
    for (cls, obj), n in images_per_object.items():
        rows += [{"photo": f"{obj}/{i // copies}", "object": obj, "class": cls, "copy": i % copies} for i in range(n)]
    return pd.DataFrame(rows)


UNEVEN = {("A", "a1"): 10, ("A", "a2"): 6, ("A", "a3"): 8, ("B", "b1"): 12, ("B", "b2"): 9}


# ----------------------------------------------------------------------------- balancing
def test_thesis_balance_equal_per_class_and_per_object():
    table = make_table(UNEVEN)
    rows = balance(table, "class_and_object", rng=0)
    got = counts(table, rows).set_index("object")["images"].to_dict()
    # smallest object 6 images; class totals 3 x 6 = 18 and 2 x 6 = 12: 12 per class
    assert got == {"a1": 4, "a2": 4, "a3": 4, "b1": 6, "b2": 6}
    assert len(set(rows)) == len(rows) == 24 and np.all(np.diff(rows) > 0)


def test_remainder_goes_to_some_objects_and_classes_stay_equal():
    table = make_table({("A", "a1"): 5, ("A", "a2"): 5, ("A", "a3"): 5, ("B", "b1"): 5, ("B", "b2"): 6})
    rows = balance(table, rng=1)
    c = counts(table, rows)
    assert c.groupby("class")["images"].sum().to_dict() == {"A": 10, "B": 10}
    assert sorted(c[c["class"] == "A"]["images"]) == [3, 3, 4]


def test_balance_by_objects_gives_equal_objects_per_class():
    table = make_table(UNEVEN)
    rows = balance(table, "objects", rng=0)
    c = counts(table, rows)
    assert c.groupby("class")["object"].nunique().to_dict() == {"A": 2, "B": 2}
    assert c["images"].nunique() == 1                  # equal images per object, hence per class
    assert c["images"].iloc[0] == min(UNEVEN[k] for k in UNEVEN if k[1] in set(c["object"]))


def test_balance_is_seeded_and_returns_positions():
    table = make_table(UNEVEN).sample(frac=1.0, random_state=0)      # shuffled, index labels mixed
    a, b = balance(table, rng=3), balance(table, rng=3)
    np.testing.assert_array_equal(a, b)
    assert a.max() < len(table)
    assert not np.array_equal(a, balance(table, rng=4))
    assert counts(table, a)["images"].sum() == 24


def test_balance_errors():
    table = make_table(UNEVEN)
    with pytest.raises(DatasetError, match=r"\['C'\] have no images"):
        balance(table, classes=["A", "B", "C"])
    with pytest.raises(DatasetError, match="empty"):
        balance(table.iloc[:0])
    broken = table.copy()
    broken.loc[0, "class"] = None
    with pytest.raises(DatasetError, match="no class"):
        balance(broken)
    with pytest.raises(ValueError, match="unknown balancing"):
        balance(table, by="photos")


# ----------------------------------------------------------------------------- folds
def test_leakage_free_folds_keep_each_photograph_on_one_side():
    table = make_table({("A", "a1"): 40, ("A", "a2"): 40, ("B", "b1"): 40, ("B", "b2"): 40}, copies=5)
    folds = split_folds(table, k=4)
    assert len(folds) == 4
    assert all(leaked_photos(table, t, v) == [] for t, v in folds)
    val = np.concatenate([v for _, v in folds])
    assert sorted(val) == list(range(len(table)))     # every image validated exactly once
    assert all(set(table["class"].iloc[v]) == {"A", "B"} for _, v in folds)


def test_thesis_folds_leak_copies_across():
    table = make_table({("A", "a1"): 40, ("B", "b1"): 40}, copies=5)
    folds = split_folds(table, k=5, leakage_free=False, seed=0)
    assert all(len(leaked_photos(table, t, v)) > 0 for t, v in folds)
    assert all(len(t) + len(v) == len(table) for t, v in folds)


def test_too_few_photographs_for_the_folds():
    table = make_table({("A", "a1"): 12, ("B", "b1"): 12}, copies=6)      # 4 photographs
    with pytest.raises(DatasetError, match="4 photographs cannot make 5"):
        split_folds(table, k=5)
    assert len(split_folds(table, k=5, leakage_free=False)) == 5
    with pytest.raises(DatasetError, match="at least 2"):
        split_folds(table, k=1)


# ----------------------------------------------------------------------------- building
def write_capture(folder, k, centre, rng, *, with_object=True):
    """A flat table at 700 mm with a 30 mm tall bar at ``centre`` (unmirrored), written mirrored."""
    colour = rng.integers(30, 200, (424, 512, 3), dtype=np.uint8)
    depth = np.full((424, 512), 700.0, np.float32) + rng.normal(0, 1, (424, 512)).astype(np.float32)
    if with_object:
        x, y = centre
        cv2.rectangle(colour, (x - 40, y - 8), (x + 40, y + 8), (240, 240, 240), cv2.FILLED)
        depth[y - 8:y + 9, x - 40:x + 41] = 670.0
    write_image(folder / "registered" / f"{k}.png", colour, mirrored=True)
    (folder / "depth").mkdir(parents=True, exist_ok=True)
    np.ascontiguousarray(depth[:, ::-1]).astype("<f4").tofile(folder / "depth" / str(k))
    return folder / "registered" / f"{k}.png", folder / "depth" / str(k)


@pytest.fixture(scope="module")
def captures(tmp_path_factory):
    root = tmp_path_factory.mktemp("caps")
    rng = np.random.default_rng(0)
    out = {}
    for i, obj in enumerate(("a1", "a2", "b1", "unused")):
        out[obj] = [write_capture(root / obj, k, (200 + 30 * k, 180 + 20 * i), rng) for k in range(2)]
    out["b1"].append(write_capture(root / "b1", 2, (0, 0), rng, with_object=False))
    return out


def test_build_image_set_from_capture_paths(captures):
    config = AugmentConfig(copies=3)
    s = build_image_set(captures, {"a1": "A", "a2": "A", "b1": "B"}, config, rng=0, progress=False)
    assert list(s.table.columns) == list(COLUMNS)
    assert s.images.shape == (18, 227, 227, 3) and s.images.dtype == np.uint8
    assert sorted(s.table["photo"].unique()) == ["a1/0", "a1/1", "a2/0", "a2/1", "b1/0", "b1/1"]
    assert list(s.table["copy"][:3]) == [0, 1, 2] and set(s.table["method"]) == {"depth"}
    assert list(s.rejected["photo"]) == ["b1/2"] and "no object" in s.rejected["reason"][0]
    # the located centre is the bar's, and the plain copy is centred on it
    row = s.table.iloc[0]
    assert abs(row.centre_x - 200) < 1 and abs(row.centre_y - 180) < 1
    assert s.images[0][113, 113, 1] == 240 and s.images[0][113, 113, 0] < s.images[0][0, 0, 0]
    again = build_image_set(captures, {"a1": "A", "a2": "A", "b1": "B"}, config, rng=0, progress=False)
    np.testing.assert_array_equal(s.images, again.images)
    sub = s.subset(balance(s.table, rng=0))
    assert len(sub) == len(sub.images) == 12 and sub.table.index.tolist() == list(range(12))


def test_build_from_a_study_folder_without_references(captures, tmp_path):
    (tmp_path / "study.yaml").write_text("name: tiny\n")
    for obj in ("a1", "b1"):
        for colour, depth in captures[obj][:2]:
            for part, src in (("registered", colour), ("depth", depth)):
                name = f"{src.stem}.jpg" if part == "registered" else src.name     # a study holds .jpg
                dst = tmp_path / "captures" / obj / part / name
                dst.parent.mkdir(parents=True, exist_ok=True)
                dst.write_bytes(src.read_bytes())
    # the study has no objects.db: located by depth, with a warning instead of a crash
    s = build_image_set(Study.open(tmp_path), {"a1": "A", "b1": "B"}, AugmentConfig(copies=2), rng=1, progress=False)
    assert len(s) == 8 and set(s.table["class"]) == {"A", "B"}


def test_nothing_to_build_is_a_dataset_error(captures):
    with pytest.raises(DatasetError, match="no images"):
        build_image_set(captures, {"ghost": "A"}, progress=False)
