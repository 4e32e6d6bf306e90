"""The extraction cache: data never code, keyed by content, recomputed when damaged."""
import logging
import pickle
import shutil

import numpy as np
import pandas as pd
import pytest
import yaml

from handoverlib.imageio import write_image
from handoverlib.study.extraction import extract_study
from handoverlib.study.settings import StudyExtractionConfig
from test_extract import patch_for, render

SETTINGS = StudyExtractionConfig(filter="thesis", calibration="fixed")


def _study(root, objects_dir, objects, rng):
    """Two sessions of three frames of the hammer-like bar (tag 2), each with a skin patch."""
    shutil.copytree(objects_dir, root / "objects")
    (root / "study.yaml").write_text(yaml.safe_dump({"name": "cache", "objects": {2: "hammer", 3: "pen"}}))
    obj = objects[2]
    for s in ("s1", "s2"):
        session = root / "recordings" / s
        (session / "rgb").mkdir(parents=True)
        (session / "session.yaml").write_text(yaml.safe_dump({"giver": "a", "receiver": "b"}))
        for k, angle in enumerate((10, 40, 70)):
            write_image(session / "rgb" / f"{k:05d}.jpg", render(obj, angle, 0.6, rng, patch_for(obj, (60, 40))),
                        mirrored=True)
    return root


def _extract(study, out):
    return extract_study(study, out, SETTINGS, workers=1, progress=False)


@pytest.fixture()
def study(tmp_path, synthetic_objects_dir, synthetic_objects, rng):
    return _study(tmp_path / "study", synthetic_objects_dir, synthetic_objects, rng)


def test_the_cache_is_parquet_and_npz_and_is_used_again(study, tmp_path):
    first = _extract(study, tmp_path / "out")
    cache = sorted(p.suffix for p in (tmp_path / "out" / "cache").iterdir())
    assert cache == [".npz", ".npz", ".parquet", ".parquet"]
    again = _extract(study, tmp_path / "out")
    pd.testing.assert_frame_equal(first.samples, again.samples)


def test_a_frame_replaced_by_another_of_the_same_size_is_recomputed(study, tmp_path):
    first = _extract(study, tmp_path / "out")
    frames = study / "recordings" / "s1" / "rgb"
    a, b = (frames / "00000.jpg").read_bytes(), (frames / "00002.jpg").read_bytes()
    size = max(len(a), len(b))
    (frames / "00000.jpg").write_bytes(b + b"\0" * (size - len(b)))   # frame 2's picture, a trailer for the size
    (frames / "00002.jpg").write_bytes(b + b"\0" * (size - len(b)))
    assert (frames / "00000.jpg").stat().st_size == (frames / "00002.jpg").stat().st_size
    second = _extract(study, tmp_path / "out")
    old, new = (t.set_index(["session", "frame"]) for t in (first.samples, second.samples))
    assert new.loc[("s1", "00000.jpg"), "rotation_deg"] == pytest.approx(new.loc[("s1", "00002.jpg"), "rotation_deg"])
    assert new.loc[("s1", "00000.jpg"), "rotation_deg"] != pytest.approx(old.loc[("s1", "00000.jpg"), "rotation_deg"])
    pd.testing.assert_series_equal(new.loc["s2"]["rotation_deg"], old.loc["s2"]["rotation_deg"])   # s2 untouched


def test_an_edited_mask_with_the_same_db_is_recomputed(study, tmp_path):
    first = _extract(study, tmp_path / "out")
    mask_path = study / "objects" / "2_mask.jpg"
    import cv2
    mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
    mask[:, : mask.shape[1] // 2] = 0                                   # half the object gone
    cv2.imwrite(str(mask_path), mask)
    second = _extract(study, tmp_path / "out")
    assert not np.allclose(first.samples["object_area"], second.samples["object_area"])


@pytest.mark.parametrize("damage", ["truncate-table", "empty-table", "truncate-pixels", "pickle"])
def test_a_damaged_or_poisoned_cache_is_recomputed_never_executed(study, tmp_path, damage, caplog):
    first = _extract(study, tmp_path / "out")
    cache = tmp_path / "out" / "cache"
    table = next(cache.glob("s1.*.parquet"))
    planted = tmp_path / "planted-code-ran"
    if damage == "truncate-table":
        table.write_bytes(table.read_bytes()[:100])
    elif damage == "empty-table":
        table.write_bytes(b"")
    elif damage == "truncate-pixels":
        pixels = table.with_suffix(".npz")
        pixels.write_bytes(pixels.read_bytes()[:50])
    else:
        class Planted:
            def __reduce__(self):
                return (open, (str(planted), "w"))
        table.write_bytes(pickle.dumps(Planted()))
        table.with_suffix(".npz").write_bytes(pickle.dumps(Planted()))
    with caplog.at_level(logging.WARNING, logger="handoverlib.study.cache"):
        second = _extract(study, tmp_path / "out")
    assert not planted.exists()
    assert any("recomputing" in r.getMessage() for r in caplog.records)
    pd.testing.assert_frame_equal(first.samples, second.samples)
