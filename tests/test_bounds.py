"""Issue 40's guarantees, one function at a time: every number of the schema bounded, YAML read
bounded, messages quoting short excerpts, scheduler addresses checked, outputs checked and locked,
a model bound to its settings, a twin replaced whole. (``tests/test_fuzz.py`` runs the same
classes through the command line.)"""
from __future__ import annotations

import dataclasses
import errno
import logging
import subprocess
import sys
import time
import typing

import numpy as np
import pytest

from handoverlib.config import MAX_YAML_VALUES, excerpt, load_yaml
from handoverlib.errors import BusyError, OutputError, ProfileError


# ----------------------------------------------------------------------------- the schema
#: Numbers whose range a settings class's check() gives instead of its metadata.
CHECKED_IN_CODE = {"clustering.n_components": "1 to 5 components, or a share in (0, 1): ClusteringConfig.check",
                   "CaptureRigConfig.backgrounds": "probabilities from 0 to 1 (in pairs with a name): its check"}


def _numeric(hint) -> bool:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint in (int, float):
        return True
    if origin in (list, tuple, dict, typing.Union) or str(origin) == "<class 'types.UnionType'>":
        return any(_numeric(a) for a in args if a is not type(None) and a is not Ellipsis)
    return False


def _unbounded(classes: dict[str, type]) -> list[str]:
    """The numeric fields of ``classes`` (by name prefix) without both a lower and an upper bound."""
    unbounded = []
    for prefix, cls in classes.items():
        hints = typing.get_type_hints(cls)
        for field in dataclasses.fields(cls):
            name = f"{prefix}{field.name}"
            if not _numeric(hints[field.name]) or dataclasses.is_dataclass(hints[field.name]) or name in CHECKED_IN_CODE:
                continue
            low = {"min", "above"} & set(field.metadata)
            high = {"max", "below"} & set(field.metadata)
            if not (low and high):
                unbounded.append(name)
    return unbounded


def test_every_number_of_the_profile_schema_has_a_range():
    from handoverlib.workflow.profiles import SECTIONS, ProfileConfig

    unbounded = _unbounded({"": ProfileConfig, **{f"{k}.": v for k, v in SECTIONS.items()}})
    assert not unbounded, f"numbers without a lower and an upper bound: {unbounded}"


def test_every_number_of_the_settings_python_users_build_has_a_range():
    from handoverlib.classification.augment import AugmentConfig
    from handoverlib.classification.training import TrainConfig
    from handoverlib.clustering.explorer import ExplorerConfig
    from handoverlib.rgbd.mask import MaskConfig
    from handoverlib.rgbd.reference import ReferenceConfig
    from handoverlib.rgbd.segmentation import SegmentationConfig
    from handoverlib.synth.rig import CaptureRigConfig

    classes = (AugmentConfig, TrainConfig, CaptureRigConfig, SegmentationConfig, MaskConfig, ExplorerConfig,
               ReferenceConfig)
    unbounded = _unbounded({f"{cls.__name__}.": cls for cls in classes})
    assert not unbounded, f"numbers without a lower and an upper bound: {unbounded}"


@pytest.mark.parametrize("where, values, words", [
    ("classification.training:TrainConfig", {"batch_size": 10 ** 11}, "batch_size must be <= 65536"),
    ("classification.augment:AugmentConfig", {"copies": 10 ** 9}, "copies must be <= 1000"),
    ("synth.rig:CaptureRigConfig", {"camera_height_mm": (600.0, 1e9)}, "camera_height_mm must be <= 5000"),
    ("synth.rig:CaptureRigConfig", {"backgrounds": (("paper", float("nan")),)}, "probabilities must be from 0 to 1"),
    ("rgbd.mask:MaskConfig", {"depth_opening": 10 ** 6 + 1}, "depth_opening must be <= 99"),
    ("rgbd.segmentation:SegmentationConfig", {"background_px": 10 ** 9}, "background_px must be <= 2001"),
], ids=["train batch", "augment copies", "rig camera", "rig background nan", "mask opening", "segmentation window"])
def test_settings_python_users_build_are_bounded_above(where, values, words):
    import importlib

    module, name = where.split(":")
    with pytest.raises(ProfileError, match=words):
        getattr(importlib.import_module(f"handoverlib.{module}"), name)(**values)


@pytest.mark.parametrize("section, values, words", [
    ("study", {"participants": 10 ** 20}, "study.participants"),
    ("study", {"frames_per_phase": {"fetching": 1, "approach": 1, "moment": 101, "exchange": 1, "after": 1}},
     "study.frames_per_phase.moment must be <= 100"),
    ("classification", {"learning_rate": float("inf")}, "must be a finite number"),
    ("classification", {"seed": 2 ** 70}, "classification.seed must be <= 4294967295"),
    ("clustering", {"k_range": [2, 10 ** 6]}, "clustering.k_range must be <= 100"),
    ("new_objects", {"end_threshold": float("nan")}, "must be a finite number"),
])
def test_out_of_range_values_are_named_by_key(section, values, words):
    from handoverlib.workflow.profiles import settings_from_values

    with pytest.raises(ProfileError, match=words.replace(".", r"\.")):
        settings_from_values({section: values})


# ----------------------------------------------------------------------------- excerpts and YAML
@pytest.mark.parametrize("value", [10 ** 5000, list(range(10 ** 6)), "x" * 10 ** 6, {str(i): i for i in range(10 ** 5)},
                                   [[[[[[[[1]]]]]]]]], ids=["5000 digits", "a long list", "a long text", "a mapping",
                                                           "deep lists"])
def test_an_excerpt_is_short_whatever_the_value(value):
    start = time.perf_counter()
    text = excerpt(value)
    assert len(text) <= 60 and time.perf_counter() - start < 0.5


def test_an_excerpt_of_a_value_holding_itself():
    loop = []
    loop.append(loop)
    assert len(excerpt(loop)) <= 60


def _bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\ndescription: *a{levels - 1}\n"


def test_an_alias_bomb_is_refused_at_once():
    start = time.perf_counter()
    with pytest.raises(ProfileError, match=f"more than {MAX_YAML_VALUES} values"):
        load_yaml(_bomb(9))
    assert time.perf_counter() - start < 1


def test_aliases_of_an_ordinary_size_still_read():
    value = load_yaml("base: &b {epochs: 2, folds: 2}\nclassification: {<<: *b, folds: 3}\nlist: [*b, *b]\n")
    assert value["classification"] == {"epochs": 2, "folds": 3} and value["list"] == [value["base"]] * 2


@pytest.mark.parametrize("text, words", [("a: &a [*a]\n", "refers to the value it is part of"),
                                         ("a: " + "[" * 33 + "]" * 33 + "\n", "nested more than 32 levels"),
                                         ("a: " + "9" * 5000 + "\n", "number too long to read")])
def test_documents_that_cannot_be_read_bounded_are_named(text, words):
    with pytest.raises(ProfileError, match=words):
        load_yaml(text, "p.yaml")


def test_overrides_of_the_wrong_shape_and_a_bad_one_are_named_for_what_they_are():
    from handoverlib.workflow.profiles import load_profile

    with pytest.raises(ProfileError, match="overrides must be a mapping"):
        load_profile("ci", overrides="classification.epochs=1", check=False)
    with pytest.raises(ProfileError, match=r"^overrides \(over .*ci\.yaml\): classification\.epochs must be >= 1"):
        load_profile("ci", overrides={"classification": {"epochs": 0}}, check=False)
    assert load_profile("ci", overrides={"classification": {"epochs": 1}}, check=False).settings.classification.epochs == 1


# ----------------------------------------------------------------------------- options
@pytest.mark.parametrize("address", ["local", "tcp://127.0.0.1:8786", "tcp://[::1]:8786", "tls://sched.lab:8786"])
def test_scheduler_addresses_that_work(address):
    from handoverlib.engine import check_scheduler

    assert check_scheduler(address) == address


@pytest.mark.parametrize("address", ["not a url", "http://h:1", "", "tcp://[::1", "tcp://h", "tcp://h:0", "tcp://h:70000",
                                     "tcp://h:1/path", "tcp://user@h:1", "x" * 10_000])
def test_scheduler_addresses_that_cannot_work_are_named_short(address):
    from handoverlib.engine import EngineError, check_scheduler

    with pytest.raises(EngineError) as info:
        check_scheduler(address)
    assert "not a scheduler address" in str(info.value) and len(str(info.value)) < 300


def test_an_engine_starts_no_more_processes_than_four_a_core():
    from handoverlib.engine import Engine, EngineError, max_workers

    with pytest.raises(EngineError, match="workers must be a whole number from 1"):
        Engine(max_workers() + 1)
    with pytest.raises(EngineError):
        Engine(0)


# ----------------------------------------------------------------------------- outputs
def test_an_output_folder_is_checked_before_the_work(tmp_path):
    from handoverlib.files import check_writable

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is an existing file"):
        check_writable(tmp_path / "file" / "out")
    with pytest.raises(OutputError, match="needs about"):
        check_writable(tmp_path / "out", need_bytes=10 ** 18)
    assert check_writable(tmp_path / "a" / "b").is_dir() and not list((tmp_path / "a" / "b").iterdir())


def test_storage_errors_are_named_and_others_are_not():
    from handoverlib.files import storage_error

    assert "no space left" in storage_error(OSError(errno.ENOSPC, "No space left on device", "/data/x.parquet"))
    assert "read-only" in storage_error(OSError(errno.EROFS, "Read-only file system", "/mnt/x"))
    assert "no space left" in storage_error(OSError("[Errno 28] Error writing bytes to file"))
    assert storage_error(OSError(errno.ENOENT, "No such file")) is None
    assert storage_error(ValueError("x")) is None


def test_one_run_at_a_time_and_a_dead_runs_lock_taken_over(tmp_path):
    from handoverlib.files import output_lock

    lock = tmp_path / "out" / ".lock"
    with output_lock(lock, "the test output"):
        with pytest.raises(BusyError, match=r"the test output is being written by another run \(process \d+"):
            with output_lock(lock, "the test output"):
                pass
    assert not lock.exists()
    killed = subprocess.Popen([sys.executable, "-c", f"from handoverlib.files import output_lock\nimport time\n"
                               f"with output_lock({str(lock)!r}, 'x'):\n    print('held', flush=True)\n    time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    assert killed.stdout.readline().strip() == "held"
    with pytest.raises(BusyError):
        with output_lock(lock, "the test output"):
            pass
    killed.kill()
    killed.wait()
    assert lock.exists()                              # left behind by the killed run: taken over
    with output_lock(lock, "the test output"):
        pass
    assert not lock.exists()


def test_a_failed_twin_leaves_the_previous_one(tmp_path, monkeypatch):
    import handoverlib.synth.study as synth_study
    from handoverlib.synth.study import TWIN_MARKER, SynthConfig, generate_study

    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / TWIN_MARKER).write_text("")
    (twin / "study.yaml").write_text("name: the previous twin\n")

    def disk_full(config, out, **kwargs):
        out.mkdir(parents=True)
        (out / "study.yaml").write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "recordings"))

    monkeypatch.setattr(synth_study, "_write_twin", disk_full)
    with pytest.raises(OSError):
        generate_study(SynthConfig(participants=3), twin)
    assert (twin / "study.yaml").read_text() == "name: the previous twin\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["twin"]      # no half twin, no lock


def test_a_twin_is_refused_where_the_disk_has_no_room(tmp_path, monkeypatch):
    from handoverlib.synth.study import SynthConfig, generate_study

    monkeypatch.setattr(SynthConfig, "estimated_bytes", lambda self: 10 ** 18)
    with pytest.raises(OutputError, match="needs about"):
        generate_study(SynthConfig(participants=3), tmp_path / "twin")
    assert not (tmp_path / "twin").exists()


# ----------------------------------------------------------------------------- a model and its settings
def _settings():
    from hostile_inputs import tiny_settings

    return tiny_settings()


def test_settings_are_bound_to_the_model_they_were_learned_with(tmp_path, caplog):
    from handoverlib.files import file_fingerprint
    from handoverlib.transfer.learn import SettingsFileError, load_settings

    (tmp_path / "model.pt").write_bytes(b"PK\x03\x04 one training")
    (tmp_path / "other.pt").write_bytes(b"PK\x03\x04 another training")
    learned = _settings()
    path = dataclasses.replace(learned, model=file_fingerprint(tmp_path / "model.pt")).save(tmp_path / "settings.json")
    settings = load_settings(path)
    settings.check_model(tmp_path / "model.pt", path)
    with pytest.raises(SettingsFileError, match="was learned with another model"):
        settings.check_model(tmp_path / "other.pt", path)
    legacy = load_settings(learned.save(tmp_path / "legacy.json"))
    with caplog.at_level(logging.WARNING):
        legacy.check_model(tmp_path / "other.pt", tmp_path / "legacy.json")
    assert "records no model fingerprint" in caplog.text
