"""The second round of hostile inputs (issue 40), run by ``tests/hostile_inputs.py`` with the first.

One function per class of defect the round found; each case names what a right answer says
(``says``) and, where the run writes, checks what it left (``after``):

* values without upper limits, and YAML that expands (:func:`bound_cases`, :func:`yaml_cases`);
* options parsed late, overrides and ``extends`` (:func:`option_cases`, :func:`profile_merge_cases`);
* messages that mislead, a model and settings from two trainings (:func:`file_cases`);
* silent wrong measurements (:func:`measurement_cases`);
* a full disk or an unwritable output (:func:`storage_cases`);
* two runs on one output at once (:func:`lock_cases`).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from hostile_inputs import REPO, Case, Fixtures, _study_copy

BAD = frozenset({2})
#: A folder no one may make anything in (``/sys``: EPERM for root, EACCES for the others).
UNWRITABLE = Path("/sys/handover-hostile")


def round_two_cases(fx: Fixtures) -> list[Case]:
    return (bound_cases(fx) + yaml_cases(fx) + profile_merge_cases(fx) + option_cases(fx) + file_cases(fx)
            + measurement_cases(fx) + storage_cases(fx) + lock_cases(fx))


def _profile(text: str, command: str = "train", base: bool = True) -> Callable[[Path], list[str]]:
    """A profile file in the case's folder (over ``params/ci.yaml`` when ``base``), given to ``command``."""
    def build(d: Path) -> list[str]:
        path = d / "hostile.yaml"
        path.write_text((f"extends: {REPO / 'params' / 'ci.yaml'}\n" if base else "") + text)
        return [command, "--profile", str(path), "--out", str(d / "out" / ("model.pt" if command == "train" else "twin"))]
    return build


def _nothing_written(d: Path) -> str | None:
    out = d / "out"
    left = [str(p) for p in out.rglob("*")] if out.exists() else []
    return f"left {left[:3]}" if left else None


# ----------------------------------------------------------------------------- bounds
def bound_cases(fx: Fixtures) -> list[Case]:
    """Every number of the schema within its range: counts and sizes bounded, floats finite, whole
    numbers of any length refused by name, before any work (nothing written)."""
    synth = {
        "participants-20-digits": ("study: {participants: 99999999999999999999}", r"study\.participants"),
        "participants-101": ("study: {participants: 101}", r"study\.participants must be <= 100"),
        "frame-size-100000": ("study: {frame_size: [100000, 100000]}", r"study\.frame_size must be <= 4096"),
        "frame-size-4097": ("study: {frame_size: [4097, 1080]}", r"study\.frame_size must be <= 4096"),
        "moment-1000-frames": ("study: {frames_per_phase: {fetching: 1, approach: 1, moment: 1000, exchange: 1, "
                               "after: 1}}", r"study\.frames_per_phase\.moment must be <= 100"),
        "sessions-per-giver-3-of-3": ("study: {sessions_per_giver: 3}", r"sessions_per_giver must be below"),
        "handovers-1000": ("study: {handovers_per_object: 1000}", r"handovers_per_object must be <= 20"),
        "captures-100000": ("study: {captures_per_object: 100000}", r"captures_per_object must be <= 200"),
        "tag-px-100000": ("study: {tag_px: [8, 100000]}", r"study\.tag_px must be <= 256"),
        "seed-negative": ("study: {seed: -1}", r"study\.seed must be >= 0"),
        "twin-of-300-million-frames": ("study: {participants: 100, sessions_per_giver: 20, handovers_per_object: 20, "
                                       "frames_per_phase: {fetching: 100, approach: 100, moment: 100, exchange: 100, "
                                       "after: 100}}", r"frames .*more than 1000000"),
    }
    train = {
        "seed-2-to-the-40": ("seed: 1099511627776", r"seed must be <= 4294967295"),
        "seed-5000-digits": ("seed: " + "7" * 5000, r"number too long to read"),
        "seed-10-to-the-30": ("seed: 1000000000000000000000000000000", r"seed"),
        "batch-size-1e11": ("classification: {batch_size: 100000000000}", r"classification\.batch_size must be <= 8192"),
        "folds-1000": ("classification: {folds: 1000}", r"classification\.folds must be <= 50"),
        "learning-rate-inf": ("classification: {learning_rate: .inf}", r"learning_rate must be a finite number"),
        "learning-rate-nan": ("classification: {learning_rate: .nan}", r"learning_rate must be a finite number"),
        "learning-rate-2": ("classification: {learning_rate: 2.0}", r"learning_rate must be <= 1"),
        "epochs-million": ("classification: {epochs: 1000000}", r"classification\.epochs must be <= 10000"),
        "copies-100000": ("classification: {copies_per_photo: 100000}", r"copies_per_photo must be <= 200"),
        "impact-steps-huge": ("classification: {impact_steps: [1, 100000]}", r"impact_steps must be <= 100"),
        "compact-rate-minus-inf": ("classification: {compact_learning_rate: -.inf}", r"finite number"),
        "weight-decay-1e300": ("classification: {descriptor_weight_decay: 1.0e+300}", r"weight_decay must be <= 10"),
        "k-range-million": ("clustering: {k_range: [2, 1000000]}", r"clustering\.k_range must be <= 100"),
        "n-init-million": ("clustering: {n_init: 1000000}", r"clustering\.n_init must be <= 1000"),
        "end-threshold-nan": ("new_objects: {end_threshold: .nan}", r"end_threshold must be a finite number"),
        "end-threshold-2": ("new_objects: {end_threshold: 2.0}", r"end_threshold must be <= 1"),
        "tolerance-inf": ("new_objects: {tolerance_deg: .inf}", r"tolerance_deg must be a finite number"),
        "scheduler-not-a-url": ("scheduler: not a url", r"scheduler: 'not a url' is not a scheduler address"),
        "scheduler-http": ("scheduler: 'http://example.org:8786'", r"scheduler: .*scheme is 'http'"),
    }
    out = [Case(f"bounds/synth/{name}", _profile(text, "synth"), BAD, says, True, _nothing_written)
           for name, (text, says) in synth.items()]
    out += [Case(f"bounds/train/{name}", _profile(text), BAD, says, True, _nothing_written)
            for name, (text, says) in train.items()]
    return out


# ----------------------------------------------------------------------------- YAML
def _alias_chain(levels: int, key: str) -> str:
    """``levels`` anchors, each a list of nine aliases to the one before: 9**levels values, about 1 KB."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + f"\n{key}: *a{levels - 1}\n"


def yaml_cases(fx: Fixtures) -> list[Case]:
    """YAML read with its aliases counted in full and its depth and size bounded: an alias bomb is
    refused in a moment (not loaded into a hang or a 351 MB message), and no message quotes more
    than a short excerpt of a value."""
    def raw(text: str | bytes) -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            (d / "hostile.yaml").write_bytes(text if isinstance(text, bytes) else text.encode())
            return ["train", "--profile", str(d / "hostile.yaml"), "--out", str(d / "out" / "model.pt")]
        return build

    cases = {
        "alias-bomb-under-description": (_alias_chain(9, "description"), r"more than 100000 values once its aliases"),
        "alias-bomb-under-seed": (_alias_chain(9, "seed"), r"more than 100000 values once its aliases"),
        "alias-bomb-under-an-unknown-key": (_alias_chain(7, "whatever"), r"more than 100000 values"),
        "alias-bomb-by-merge-keys": ("a0: &a0 {k: [x, x, x, x, x, x, x, x, x, x]}\n"
                                     + "".join(f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, "
                                               f"*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]\n"
                                               for i in range(1, 7)) + "study: {<<: *a0}\n",
                                     r"more than 100000 values"),
        "alias-inside-itself": ("description: &d [1, *d]\n", r"an alias refers to the value it is part of"),
        "nested-40-levels": ("description: " + "[" * 40 + "]" * 40 + "\n", r"nested more than 32 levels deep"),
        "nested-100000-levels": ("description: " + "[" * 100_000 + "\n", r"nested too deeply|not valid YAML"),
        "two-megabytes": ("description: '" + "x" * (2 << 20) + "'\n", r"more than the limit of 1048576"),
        "a-list-of-50000-as-description": ("description: [" + ", ".join(["1"] * 50_000) + "]\n",
                                           r"description must be str, not list \[1, 1, 1, 1, \.\.\.\]"),
        "a-key-of-100000-characters": ("k" * 100_000 + ": 1\n", r"not valid YAML|unknown key"),
        "a-string-seed-of-500000": ("seed: '" + "9" * 500_000 + "'\n", r"seed must be int, not str '9999"),
        "multi-document": ("seed: 1\n---\nseed: 2\n", r"not valid YAML"),
    }
    return [Case(f"yaml/{name}", raw(text), BAD, says, True, _nothing_written) for name, (text, says) in cases.items()]


# ----------------------------------------------------------------------------- extends and overrides
def profile_merge_cases(fx: Fixtures) -> list[Case]:
    """``extends`` that names nothing, overrides of the wrong shape, and a bad override blamed on
    the overrides, not on the profile file under them."""
    def extends(value: str) -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            (d / "hostile.yaml").write_text(f"extends: {value}\n")
            return ["train", "--profile", str(d / "hostile.yaml"), "--out", str(d / "out" / "model.pt")]
        return build

    def overrides(value) -> Callable[[Path], Callable[[], None]]:
        def build(d: Path):
            from handoverlib.workflow.profiles import load_profile
            return lambda: load_profile("ci", overrides=value, check=False)
        return build

    return [
        Case("profile/extends-empty", extends('""'), BAD, r"extends must name a profile .*not ''", True),
        Case("profile/extends-a-list", extends("[]"), BAD, r"extends must name a profile .*not \[\]", True),
        Case("profile/extends-a-number", extends("5"), BAD, r"extends must name a profile .*not 5", True),
        Case("overrides/a-string", overrides("classification.epochs=1"), BAD,
             r"overrides must be a mapping .*not str 'classification\.epochs=1'", True),
        Case("overrides/a-list", overrides([["classification", 1]]), BAD, r"overrides must be a mapping .*not list",
             True),
        Case("overrides/a-bad-value-blamed-on-the-overrides", overrides({"classification": {"epochs": 0}}), BAD,
             r"^handover \(python\): overrides \(over .*ci\.yaml\): classification\.epochs must be >= 1", True),
        Case("overrides/a-section-as-a-number", overrides({"clustering": 5}), BAD,
             r"overrides \(over .*\): clustering: a section is a mapping", True),
    ]


# ----------------------------------------------------------------------------- options
def option_cases(fx: Fixtures) -> list[Case]:
    """Every option parsed and checked when the command line is read: a usage error (exit 2) that
    names the option, before any work (no output folder made, no server started)."""
    def extract(*options: str) -> Callable[[Path], list[str]]:
        return lambda d: ["extract", str(fx.study), "--out", str(d / "out"), *options]

    def synth(*options: str) -> Callable[[Path], list[str]]:
        return lambda d: ["synth", "--profile", "ci", "--out", str(d / "out" / "twin"), *options]

    def explore(*options: str) -> Callable[[Path], list[str]]:
        return lambda d: ["explore", "--profile", "ci", *options]

    def settings(*options: str) -> Callable[[Path], list[str]]:
        return lambda d: ["settings", "--model", str(fx.model), "--settings", str(fx.settings), *options, str(fx.frame)]

    def cluster(*options: str) -> Callable[[Path], list[str]]:
        return lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"), *options]

    specs = {
        "extract/scheduler-not-a-url": (extract("--scheduler", "not a url"), r"--scheduler: 'not a url' is not a"),
        "extract/scheduler-http": (extract("--scheduler", "http://localhost:8786"), r"--scheduler: .*scheme is 'http'"),
        "extract/scheduler-empty": (extract("--scheduler", ""), r"--scheduler: '' is not a scheduler address"),
        "extract/scheduler-open-bracket": (extract("--scheduler", "tcp://[::1"), r"--scheduler: .*Invalid IPv6 URL"),
        "extract/scheduler-no-port": (extract("--scheduler", "tcp://localhost"), r"--scheduler: .*needs a host and a port"),
        "extract/workers-10000": (extract("--workers", "10000"), r"--workers: must be a whole number from 1 to \d+"),
        "synth/workers-100000": (synth("--workers", "100000"), r"--workers: must be a whole number from 1 to \d+"),
        "synth/workers-minus-1": (synth("--workers", "-1"), r"--workers: must be a whole number"),
        "synth/scheduler-port-99999": (synth("--scheduler", "tcp://localhost:99999"), r"--scheduler: .*Port out of range"),
        "explore/port-99999": (explore("--port", "99999"), r"--port: must be a port from 1 to 65535, not '99999'"),
        "explore/port-0": (explore("--port", "0"), r"--port: must be a port from 1 to 65535"),
        "explore/port-minus-5": (explore("--port=-5"), r"--port: must be a port from 1 to 65535"),
        "explore/port-5000-digits": (explore("--port", "9" * 5000), r"--port: must be a port .*not '9{20}'$"),
        "explore/ip-256.1.1.1": (explore("--ip", "256.1.1.1"), r"--ip: must be an IP address .* not '256\.1\.1\.1'"),
        "explore/ip-empty": (explore("--ip", ""), r"--ip: must be an IP address"),
        "explore/ip-with-spaces": (explore("--ip", "not a host"), r"--ip: must be an IP address"),
        "settings/end-threshold-minus-5": (settings("--end-threshold=-5"), r"--end-threshold: must be a number from 0 to 1"),
        "settings/end-threshold-nan": (settings("--end-threshold", "nan"), r"--end-threshold: must be a number from 0 to 1"),
        "settings/end-threshold-1.5": (settings("--end-threshold", "1.5"), r"--end-threshold: must be a number from 0 to 1"),
        "settings/end-threshold-inf": (settings("--end-threshold", "inf"), r"--end-threshold: must be a number from 0 to 1"),
        "cluster/k-5000-digits": (cluster("--k", "9" * 5000), r"--k: must be a whole number .*not '9{20}'$"),
        "cluster/k-max-million": (cluster("--k-max", "1000000"), r"--k-max: must be a whole number from -10000 to 10000"),
        "cluster/k-max-500": (cluster("--k-min", "2", "--k-max", "500"), r"--k-max 500: a sweep tries at most 100"),
        "assets/url-not-a-url": (lambda d: ["assets", "--out", str(d / "out"), "--url", "not a url"],
                                 r"--url: 'not a url' is not an http\(s\):// or file:// address"),
        "assets/url-open-bracket": (lambda d: ["assets", "--out", str(d / "out"), "--url", "http://[::1"],
                                    r"--url: .*Invalid IPv6 URL"),
    }
    return [Case(f"options/{name}", build, BAD, says, True, _nothing_written) for name, (build, says) in specs.items()]


# ----------------------------------------------------------------------------- files that mislead
def file_cases(fx: Fixtures) -> list[Case]:
    """A model file of the wrong kind named as such; a model and settings from two trainings
    refused; captures turned by EXIF or without colour named (a rejection line each); a link
    given for the twin's folder followed or named."""
    import cv2
    from PIL import Image

    def model(make: Callable[[Path], Path], command: str = "predict") -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            path = make(d)
            if command == "predict":
                return ["predict", "--model", str(path), str(fx.frame)]
            return ["settings", "--model", str(path), "--settings", str(fx.settings), str(fx.frame)]
        return build

    def write(name: str, data: bytes) -> Callable[[Path], Path]:
        def make(d: Path) -> Path:
            (d / name).write_bytes(data)
            return d / name
        return make

    whole = fx.model.read_bytes()

    def other_training(d: Path) -> list[str]:
        settings = json.loads(fx.settings.read_text())
        settings["model"] = "0123456789abcdef" * 2
        (d / "settings.json").write_text(json.dumps(settings))
        return ["settings", "--model", str(fx.model), "--settings", str(d / "settings.json"), str(fx.frame)]

    def bad_fingerprint(d: Path) -> list[str]:
        settings = json.loads(fx.settings.read_text())
        settings["model"] = ["not", "hex"]
        (d / "settings.json").write_text(json.dumps(settings))
        return ["settings", "--model", str(fx.model), "--settings", str(d / "settings.json"), str(fx.frame)]

    def capture(save: Callable[[Path], None], command: str = "settings") -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            (d / "registered").mkdir()
            (d / "depth").mkdir()
            flat = np.full((424, 512), 700, "<f4")
            flat[150:250, 200:300] -= 40
            flat.tofile(d / "depth" / "0")
            save(d / "registered" / "0.jpg")
            if command == "settings":
                return ["settings", "--model", str(fx.model), "--settings", str(fx.settings), str(d / "registered" / "0.jpg")]
            return ["predict", "--model", str(fx.model), str(d / "registered" / "0.jpg")]
        return build

    colour = np.random.default_rng(3).integers(0, 255, (424, 512, 3), dtype=np.uint8)

    def exif(orientation: int, shape=(424, 512)):
        def save(path: Path) -> None:
            exif = Image.Exif()
            exif[0x0112] = orientation
            Image.fromarray(colour[:shape[0], :shape[1]] if shape == (424, 512) else
                            np.ascontiguousarray(np.transpose(colour, (1, 0, 2)))).save(path, exif=exif.tobytes())
        return save

    def grey_jpeg(path: Path) -> None:
        Image.fromarray(colour[..., 0]).save(path)

    def grey_png(path: Path) -> None:
        cv2.imwrite(str(path.with_suffix(".png")), colour[..., 0])
        path.with_suffix(".png").rename(path)

    def link_to_foreign(d: Path) -> list[str]:
        (d / "out" / "notes").mkdir(parents=True)
        (d / "out" / "notes" / "draft.txt").write_text("mine")
        (d / "out" / "twin").symlink_to(d / "out" / "notes")
        return ["synth", "--profile", "ci", "--out", str(d / "out" / "twin")]

    def dangling_link(d: Path) -> list[str]:
        (d / "out").mkdir()
        (d / "out" / "twin").symlink_to(d / "out" / "nowhere")
        return ["synth", "--profile", "ci", "--out", str(d / "out" / "twin")]

    def draft_kept(d: Path) -> str | None:
        return None if (d / "out" / "notes" / "draft.txt").read_text() == "mine" else "the linked folder was changed"

    return [
        Case("model/a-json-file", model(write("settings.json", fx.settings.read_bytes())), BAD,
             r"a JSON file, not a model", True),
        Case("model/a-json-file-for-settings", model(write("model.json", b'{"model": "x"}'), "settings"), BAD,
             r"a JSON file, not a model", True),
        Case("model/cut-in-half", model(write("model.pt", whole[:len(whole) // 2])), BAD,
             r"cut short or damaged", True),
        Case("model/cut-100-bytes-short", model(write("model.pt", whole[:-100])), BAD, r"cut short or damaged", True),
        Case("model/a-csv-file", model(write("model.pt", fx.samples.read_bytes())), BAD, r"a text file, not a model", True),
        Case("model/an-image", model(write("model.pt", fx.frame.read_bytes())), BAD, r"an unknown format, not a model",
             True),
        Case("settings-pair/from-two-trainings", other_training, BAD, r"was learned with another model", True),
        Case("settings-pair/fingerprint-not-hex", bad_fingerprint, BAD, r"model: expected the model file's fingerprint",
             True),
        Case("capture/exif-quarter-turn", capture(exif(6)), frozenset({1}), r"EXIF orientation \(6: turned a quarter"),
        Case("capture/exif-half-turn", capture(exif(3)), frozenset({1}), r"EXIF orientation \(3: turned half a turn"),
        Case("capture/exif-turned-to-fit", capture(exif(8, (512, 424))), frozenset({1}), r"EXIF orientation \(8"),
        Case("capture/greyscale-jpeg", capture(grey_jpeg), frozenset({1}), r"a greyscale image"),
        Case("capture/greyscale-png", capture(grey_png), frozenset({1}), r"a greyscale image"),
        Case("capture/greyscale-to-predict", capture(grey_jpeg, "predict"), frozenset({1}), r"a greyscale image"),
        Case("capture/grey-in-three-channels", capture(lambda path: cv2.imwrite(str(path), np.repeat(colour[..., :1], 3, axis=2))),
             frozenset({1}), r"a greyscale image \(its three channels are equal\)"),
        Case("capture/grey-in-three-channels-to-predict",
             capture(lambda path: cv2.imwrite(str(path), np.repeat(colour[..., :1], 3, axis=2)), "predict"),
             frozenset({1}), r"a greyscale image \(its three channels are equal\)"),
        Case("synth/out-a-link-to-a-foreign-folder", link_to_foreign, BAD,
             r"out/notes: refusing to replace a folder handoverlib did not generate", True, draft_kept),
        Case("synth/out-a-dangling-link", dangling_link, BAD, r"a link to .*nowhere, which is no folder", True),
    ]


# ----------------------------------------------------------------------------- measurements
def measurement_cases(fx: Fixtures) -> list[Case]:
    """No silent measurement of another thing: a frame of another size than its session's is a
    rejection saying so; a giver who is also the receiver stops the extraction by name."""
    import cv2

    def extract(change: Callable[[Path], None]) -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            study = _study_copy(fx, d)
            change(study)
            return ["extract", str(study), "--out", str(d / "out"), "--workers", "1", "--filter", "thesis",
                    "--calibration", "fixed"]
        return build

    def odd_frame(width: int, height: int, name: str = "00002.jpg"):
        def change(study: Path) -> None:
            frame = cv2.imread(str(fx.frame))
            cv2.imwrite(str(study / "recordings" / "s1" / "rgb" / name), cv2.resize(frame, (width, height)))
        return change

    def rejected_for_size(names: set[str]):
        def check(d: Path) -> str | None:
            import pandas as pd
            rejections = pd.read_parquet(d / "out" / "rejections.parquet")
            odd = set(rejections.loc[rejections["reason"] == "frame-size-differs", "frame"])
            details = rejections.loc[rejections["reason"] == "frame-size-differs", "detail"].tolist()
            if odd != names or not all("among the session's frames of 1920x1080" in t for t in details):
                return f"frame-size-differs rejections {sorted(odd)}, expected {sorted(names)}: {details[:1]}"
            return None
        return check

    def session(text: str):
        return lambda study: (study / "recordings" / "s1" / "session.yaml").write_text(text)

    return [
        Case("measure/a-1280x720-frame-among-1080p", extract(odd_frame(1280, 720)), frozenset({0}),
             None, False, rejected_for_size({"00002.jpg"})),
        Case("measure/a-1920x1088-frame-among-1080p", extract(odd_frame(1920, 1088)), frozenset({0}),
             None, False, rejected_for_size({"00002.jpg"})),
        Case("measure/a-turned-frame-among-1080p", extract(odd_frame(1080, 1920)), frozenset({0}),
             None, False, rejected_for_size({"00002.jpg"})),
        Case("measure/giver-is-receiver-in-capitals", extract(session("giver: Ann\nreceiver: ann\n")), BAD,
             r"the giver and the receiver are the same person", True, _nothing_written),
        Case("measure/giver-is-receiver-with-spaces", extract(session("giver: p01\nreceiver: ' p01 '\n")), BAD,
             r"the giver and the receiver are the same person", True, _nothing_written),
        Case("measure/giver-is-receiver-as-number", extract(session("giver: 1\nreceiver: '01'\n")), BAD,
             r"the giver and the receiver are the same person", True, _nothing_written),
    ]


# ----------------------------------------------------------------------------- storage
def _no_temporary_files(d: Path) -> str | None:
    out = d / "out"
    left = [str(p) for p in out.rglob("*") if p.name.endswith((".tmp", ".new")) or ".write-probe" in p.name] \
        if out.exists() else []
    return f"temporary files left: {left[:3]}" if left else None


def storage_cases(fx: Fixtures) -> list[Case]:
    """An output that cannot be written is named before the work; a disk that fills up during the
    work is a named error (exit 2), nothing half-written left (``fsize`` makes every write past a
    size fail as a full disk's does)."""
    def extract_out(out: Callable[[Path], Path]) -> Callable[[Path], list[str]]:
        return lambda d: ["extract", str(fx.study), "--out", str(out(d)), "--workers", "1", "--filter", "thesis",
                          "--calibration", "fixed"]

    def no_table(d: Path) -> str | None:
        return _no_temporary_files(d) or (f"a table written: {sorted(p.name for p in (d / 'out').glob('*.parquet'))}"
                                         if list((d / "out").glob("*.parquet")) else None)

    def cluster_left(d: Path) -> str | None:
        tables = sorted(p.name for p in (d / "out").glob("*")) if (d / "out").exists() else []
        return _no_temporary_files(d) or (f"tables written: {tables[:3]}" if tables else None)

    unwritable = r"the output folder cannot be written"
    return [
        Case("storage/extract-into-sys", extract_out(lambda d: UNWRITABLE / "out"), BAD, unwritable, True),
        Case("storage/cluster-into-sys", lambda d: ["cluster", str(fx.samples), "--out", str(UNWRITABLE),
                                                    "--k-min", "2", "--k-max", "3"], BAD, unwritable, True),
        Case("storage/draw-into-sys", lambda d: ["settings", "--model", str(fx.model), "--settings", str(fx.settings),
                                                 "--draw", str(UNWRITABLE), str(fx.frame)], BAD,
             r"^.*cannot be written[^\n]*$", True),
        Case("storage/train-into-sys", lambda d: ["train", "--profile", "ci", "--out", str(UNWRITABLE / "model.pt")],
             BAD, unwritable, True),
        Case("storage/train-out-a-folder", lambda d: (os.makedirs(d / "out" / "m"),
                                                      ["train", "--profile", "ci", "--out", str(d / "out" / "m")])[1],
             BAD, r"--out is the model file to write .*not a folder", True),
        Case("storage/extract-disk-full", extract_out(lambda d: d / "out"), BAD,
             r"cannot write: the file would be larger than the device", True, no_table, fsize=4096),
        Case("storage/cluster-disk-full", lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"),
                                                     "--k-min", "2", "--k-max", "3"], BAD,
             r"cannot write the clustering tables .*none was changed", True, cluster_left, fsize=300),
        Case("storage/draw-disk-full", lambda d: _draw(fx, d), frozenset({1, 2}),
             r"cannot write: the file would be larger", False, _no_temporary_files, fsize=2000),
    ]


def _draw(fx: Fixtures, d: Path) -> list[str]:
    """``settings --draw`` of one capture the settings place (a bar on the table)."""
    import cv2

    (d / "registered").mkdir()
    (d / "depth").mkdir()
    colour = np.full((424, 512, 3), (40, 160, 90), np.uint8)
    colour[170:250, 140:380] = (30, 30, 200)
    cv2.imwrite(str(d / "registered" / "0.jpg"), cv2.flip(colour, 1))
    depth = np.full((424, 512), 700, "<f4")
    depth[170:250, 140:380] -= 40
    np.ascontiguousarray(depth[:, ::-1]).tofile(d / "depth" / "0")
    return ["settings", "--model", str(fx.model), "--settings", str(fx.settings), "--draw", str(d / "out"),
            str(d / "registered" / "0.jpg")]


# ----------------------------------------------------------------------------- one run at a time
class _Holder:
    """Another process holding an output's lock (:func:`handoverlib.files.output_lock`) for the case."""

    def __init__(self):
        self.process: subprocess.Popen | None = None

    def hold(self, path: Path) -> None:
        code = ("import sys, time\nfrom handoverlib.files import output_lock\n"
                f"with output_lock({str(path)!r}, 'a test'):\n    print('held', flush=True)\n    time.sleep(120)\n")
        self.process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        assert self.process.stdout.readline().strip() == "held"

    def release(self, d: Path) -> str | None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
        return None


def lock_cases(fx: Fixtures) -> list[Case]:
    """A second run on an output another run is writing refuses by name; a lock left by a run
    that is gone is taken over (the run ends well and leaves no lock file)."""
    from handoverlib.files import LOCK_NAME

    def busy_extract() -> Case:
        holder = _Holder()

        def build(d: Path) -> list[str]:
            holder.hold(d / "out" / LOCK_NAME)
            return ["extract", str(fx.study), "--out", str(d / "out"), "--workers", "1"]
        return Case("lock/extract-busy", build, BAD, r"the extraction .* is being written by another run \(process \d+",
                    True, lambda d: holder.release(d) or (None if not list((d / "out").glob("*.parquet"))
                                                          else "tables written"))

    def stale_extract() -> Case:
        def build(d: Path) -> list[str]:
            (d / "out").mkdir()
            (d / "out" / LOCK_NAME).write_text("process 999999 on a machine long gone\n")
            return ["extract", str(fx.study), "--out", str(d / "out"), "--workers", "1", "--filter", "thesis",
                    "--calibration", "fixed"]

        def check(d: Path) -> str | None:
            if (d / "out" / LOCK_NAME).exists():
                return "the lock file is still there"
            return None if (d / "out" / "samples.parquet").is_file() else "no samples written"
        return Case("lock/extract-stale-lock-taken-over", build, frozenset({0}), r"samples, \d+ rejections", False, check)

    def busy_twin() -> Case:
        holder = _Holder()

        def build(d: Path) -> list[str]:
            holder.hold(d / "out" / ".twin.lock")
            return ["synth", "--profile", "ci", "--out", str(d / "out" / "twin")]
        return Case("lock/synth-busy", build, BAD, r"the synthetic study .*twin is being written by another run", True,
                    lambda d: holder.release(d) or (None if not (d / "out" / "twin").exists() else "a twin written"))

    def busy_report(command: str) -> Case:
        holder = _Holder()

        def build(d: Path) -> list[str]:
            workspace = d / "out" / "workspace"
            os.environ["HANDOVER_WORKSPACE"] = str(workspace)
            (workspace / "notebooks").mkdir(parents=True)
            (workspace / "params").mkdir()
            (workspace / "params" / "mine.yaml").write_text(f"study_dir: {fx.study}\n")
            holder.hold(workspace / "reports" / "mine" / LOCK_NAME)
            if command == "train":
                return ["train", "--profile", "mine"]
            return ["figures", "--profile", "mine"]
        # the case's own workspace: HANDOVER_WORKSPACE is set by the build, and restored after the run
        return Case(f"lock/{command}-busy-report", build, BAD,
                    r"the report of profile 'mine' .* is being written by another run", True,
                    lambda d: holder.release(d), env={"HANDOVER_WORKSPACE": ""})

    def busy_folder(name: str, argv: Callable[[Path], list[str]], says: str) -> Case:
        holder = _Holder()

        def build(d: Path) -> list[str]:
            holder.hold(d / "out" / LOCK_NAME)
            return argv(d)
        return Case(f"lock/{name}-busy", build, BAD, says, True,
                    lambda d: holder.release(d) or (None if [p.name for p in (d / "out").iterdir()] == [LOCK_NAME]
                                                    else "something written beside the lock"))

    cluster = busy_folder("cluster", lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"), "--k-min", "2",
                                                "--k-max", "3"],
                          r"the clustering tables .*out is being written by another run \(process \d+")
    draw = busy_folder("settings-draw", lambda d: ["settings", "--model", str(fx.model), "--settings", str(fx.settings),
                                                   "--draw", str(d / "out"), str(fx.frame)],
                       r"the drawings .*out is being written by another run \(process \d+")
    return [busy_extract(), stale_extract(), busy_twin(), busy_report("figures"), busy_report("train"), cluster, draw]
