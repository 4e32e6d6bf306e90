"""Hostile inputs for every command of ``handover``, and a runner that tries them all in one process.

Each :class:`Case` builds its inputs in a folder of its own and names the command line and the exit
statuses a correct answer may have (0 done, 1 rejected frame / unreadable image, 2 bad input). The
runner (``python tests/hostile_inputs.py OUT.json``, started by ``tests/test_fuzz.py``) runs every
case through ``handoverlib.workflow.cli.main`` under an address-space limit, with a timeout per case,
and records for each: the exit status, whether an exception escaped or an internal error (status 3)
was reported, the time, the last stderr line and any file written outside the case's output folder.
The second round's cases (``tests/hostile_inputs_two.py``: bounds, YAML, options, misleading files,
measurements, full disks, locks) also record whether the answer says what it must, in one line,
and what their check of the files left found. ``HOSTILE_ONLY=prefix,...`` runs only some cases.
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import pickle
import resource
import signal
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

REPO = Path(__file__).resolve().parent.parent
#: Address-space limit of the runner (torch and OpenCV reserve about 3 GB of it on import).
MEMORY_LIMIT = 6 * 1024 ** 3
TIMEOUT_S = 60


@dataclass
class Case:
    """One hostile input: ``build(folder) -> argv`` (the folder is the case's own), allowed exit statuses.

    The second round's cases say more (each can fail on its own): ``says``, a pattern the answer
    (stderr, then stdout) must hold; ``one_line``, a named error is exactly one stderr line (a
    usage error: its ``error:`` line last); ``after(folder) -> problem or None``, a check of what
    the run left (nothing half-written, the right rejection); ``env``, variables set for the run;
    ``fsize``, a limit on the size of any file written (``RLIMIT_FSIZE``: a disk that fills up,
    every write past it failing with ``EFBIG``). ``build`` may return a callable instead of an
    argv: it is called, a :class:`~handoverlib.errors.HandoverError` being its named answer (status 2).
    """

    name: str
    build: Callable[[Path], list[str]]
    allowed: frozenset[int]
    says: str | None = None
    one_line: bool = False
    after: Callable[[Path], str | None] | None = None
    env: dict[str, str] | None = None
    fsize: int | None = None


# ----------------------------------------------------------------------------- shared fixtures
def tiny_settings():
    """Handover settings learned from four samples of two box-shaped objects (classes A and B)."""
    import pandas as pd

    from handoverlib.transfer import learn_settings
    masks = {}
    for name, (w, h) in {"hammer": (40, 200), "cup": (90, 100)}.items():
        mask = np.zeros((300, 300), np.uint8)
        mask[150 - h // 2:150 + h // 2, 150 - w // 2:150 + w // 2] = 255
        masks[name] = mask
    samples = pd.DataFrame([{"object": o, "rotation_deg": r, "rotation_z": r / 360, "grasp_cx": 150.0,
                             "grasp_cy": 110.0, "grasp_width": 30.0, "grasp_height": 20.0, "grasp_angle": 90.0,
                             "direction_x": 0.0, "direction_y": -1.0, "distance_ratio": 0.2}
                            for o, r in (("hammer", -90.0), ("hammer", -85.0), ("cup", 0.0), ("cup", 5.0))])
    return learn_settings(samples, masks, {"hammer": "A", "cup": "B"})


class Fixtures:
    """Valid inputs the cases start from, built once: an objects folder, a study, a model, frames."""

    def __init__(self, root: Path):
        from handoverlib.frames.objects import write_object_library
        from handoverlib.frames.tags import TagDetector
        from handoverlib.synth.render import bar_object

        self.root = root
        self.objects = root / "objects"
        with TagDetector() as detector:
            write_object_library(self.objects, {2: bar_object(2, body=(200, 440)), 3: bar_object(3, body=(180, 400))},
                                 detector)
        self.frame = self._frame(root / "frame.jpg")
        self.study = self._study(root / "study")
        self.samples = self._samples(root / "samples.csv")
        self.model = self._model(root / "model.pt")
        self.settings = self._settings(root / "settings.json")

    def _frame(self, path: Path) -> Path:
        import cv2

        from handoverlib.imageio import write_image
        image = np.full((1080, 1920, 3), 90, np.uint8)
        image += np.random.default_rng(0).integers(0, 20, image.shape, dtype=np.uint8)
        write_image(path, cv2.GaussianBlur(image, (0, 0), 2), mirrored=True)
        return path

    def _study(self, root: Path) -> Path:
        import shutil
        shutil.copytree(self.objects, root / "objects")
        (root / "study.yaml").write_text(yaml.safe_dump({"name": "hostile", "objects": {2: "hammer", 3: "pen"}}))
        session = root / "recordings" / "s1"
        (session / "rgb").mkdir(parents=True)
        (session / "session.yaml").write_text(yaml.safe_dump({"giver": "a", "receiver": "b"}))
        for k in range(2):
            shutil.copy(self.frame, session / "rgb" / f"{k:05d}.jpg")
        return root

    def _samples(self, path: Path) -> Path:
        import pandas as pd

        from handoverlib.frames.features import CLUSTERED_FEATURES
        rng = np.random.default_rng(1)
        rows = [{"object": f"obj{i % 6}", **{f: float(rng.normal(i % 3, 0.1)) for f in CLUSTERED_FEATURES}}
                for i in range(60)]
        pd.DataFrame(rows).to_csv(path, index=False)
        return path

    def _model(self, path: Path) -> Path:
        from handoverlib.classification.alexnet import AlexNet
        from handoverlib.classification.experiments import ClassificationConfig
        from handoverlib.classification.final import preprocessing_settings
        from handoverlib.classification.model_files import save_model
        save_model(path, AlexNet(n_classes=2), ["A", "B"], {"A": ["hammer"], "B": ["cup"]},
                   preprocessing_settings(ClassificationConfig()))
        return path


    def _settings(self, path: Path, model: Path | None = None) -> Path:
        from dataclasses import replace

        from handoverlib.files import file_fingerprint
        return replace(tiny_settings(), model=file_fingerprint(model or self.model)).save(path)


# ----------------------------------------------------------------------------- bad files
def jpeg_claiming(width: int, height: int) -> bytes:
    """A small valid JPEG whose frame header is rewritten to claim ``width`` x ``height``."""
    import cv2
    data = bytearray(cv2.imencode(".jpg", np.full((64, 64, 3), 120, np.uint8))[1].tobytes())
    i = 2
    while data[i + 1] not in (0xC0, 0xC2):
        i += 2 + struct.unpack(">H", data[i + 2:i + 4])[0]
    data[i + 5:i + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def png_claiming(width: int, height: int) -> bytes:
    import cv2
    import zlib
    data = bytearray(cv2.imencode(".png", np.full((8, 8, 3), 120, np.uint8))[1].tobytes())
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])))
    return bytes(data)


def _frame_variants(fx: Fixtures) -> dict[str, Callable[[Path], Path]]:
    """Name -> a function writing that kind of bad frame at a path (returns the path to pass)."""
    good = fx.frame.read_bytes()

    def writer(data: bytes):
        def write(path: Path) -> Path:
            path.write_bytes(data)
            return path
        return write

    def fifo(path: Path) -> Path:
        os.mkfifo(path)
        return path

    def loop(path: Path) -> Path:
        path.symlink_to(path.name)
        return path

    def folder(path: Path) -> Path:
        path.mkdir()
        return path

    import cv2
    return {
        "empty": writer(b""), "garbage": writer(os.urandom(5000)), "text": writer(b"hello, not an image\n" * 50),
        "html": writer(b"<!doctype html><html><body>404</body></html>"),
        "half-jpeg": writer(good[:len(good) // 2]), "half-jpeg-with-end-marker": writer(good[:len(good) // 2] + b"\xff\xd9"),
        "jpeg-cut-3-bytes": writer(good[:-3]), "jpeg-header-only": writer(good[:600]),
        "jpeg-claims-30000x30000": writer(jpeg_claiming(30000, 30000)),
        "jpeg-claims-65500x65500": writer(jpeg_claiming(65500, 65500)),
        "jpeg-claims-0x0": writer(jpeg_claiming(0, 0)), "png-claims-100000x100000": writer(png_claiming(100000, 100000)),
        "soi-then-garbage": writer(b"\xff\xd8" + os.urandom(3000)), "soi-eoi": writer(b"\xff\xd8\xff\xd9"),
        "tiny-10x10": writer(cv2.imencode(".jpg", np.zeros((10, 10, 3), np.uint8))[1].tobytes()),
        "grey-png": writer(cv2.imencode(".png", np.zeros((1080, 1920), np.uint8))[1].tobytes()),
        "16-bit-png": writer(cv2.imencode(".png", np.zeros((1080, 1920), np.uint16))[1].tobytes()),
        "png-named-jpg": writer(cv2.imencode(".png", np.full((1080, 1920, 3), 90, np.uint8))[1].tobytes()),
        "fifo": fifo, "symlink-loop": loop, "folder": folder, "missing": lambda p: p,
        "dev-zero": lambda p: Path("/dev/zero"), "dev-null": lambda p: Path("/dev/null"),
        "intact-with-trailer": writer(good + b"\0" * 200),
        "webp-10000x10000": writer(cv2.imencode(".webp", np.zeros((10000, 10000, 3), np.uint8))[1].tobytes()),
        "tiff-named-jpg": writer(cv2.imencode(".tiff", np.zeros((100, 100, 3), np.uint8))[1].tobytes()),
        "bmp-claims-huge": writer(b"BM" + b"\0" * 16 + (50000).to_bytes(4, "little") * 2 + b"\0" * 40),
    }


def _db_variants() -> dict[str, str | bytes]:
    corners = "(216.4,275.8)(276.2,273.6)(275.7,216.2)(216.6,218.5)"
    ok = f"2.jpg:2:{corners}:(246.2,245.9):(248,243)"
    return {
        "corner-1.2.3.4": "2.jpg:2:(1.2.3.4,2)(276.2,273.6)(275.7,216.2)(216.6,218.5):(246.2,245.9):(248,243)",
        "corner-(e,1)": "2.jpg:2:(e,1)(276.2,273.6)(275.7,216.2)(216.6,218.5):(246.2,245.9):(248,243)",
        "corner-inf": "2.jpg:2:(inf,1)(276.2,273.6)(275.7,216.2)(216.6,218.5):(246.2,245.9):(248,243)",
        "three-corners": "2.jpg:2:(276.2,273.6)(275.7,216.2)(216.6,218.5):(246.2,245.9):(248,243)",
        "path-traversal": ok.replace("2.jpg", "../../../../etc/passwd"),
        "absolute-path": ok.replace("2.jpg", "/etc/passwd"), "no-extension": ok.replace("2.jpg", "2"),
        "missing-image": ok.replace("2.jpg", "9.jpg"), "tag-not-integer": ok.replace(":2:", ":two:"),
        "duplicate-tag": ok + "\n" + ok, "empty": "", "only-spaces": "   \n\n",
        "non-utf8": b"\xff\xfe\x00garbage\x80\x81", "bom": "\ufeff" + ok, "binary-zeros": b"\0" * 4096,
        "huge-line": ok + "x" * 100_000, "too-big": "x" * (2 * 1024 * 1024),
        "crlf": ok + "\r\n", "negative-tag": ok.replace(":2:", ":-2:"),
    }


# ----------------------------------------------------------------------------- the cases
def cases(fx: Fixtures) -> list[Case]:
    out: list[Case] = []
    frames = _frame_variants(fx)
    for name, make in frames.items():
        allowed = frozenset({0, 1}) if name == "intact-with-trailer" else frozenset({1})
        out.append(Case(f"extract-frame/{name}", lambda d, make=make: ["extract-frame", str(make(d / "frame.jpg")),
                                                                        "--objects", str(fx.objects)], allowed))
    for name, text in _db_variants().items():
        def build(d: Path, text=text) -> list[str]:
            import shutil
            shutil.copytree(fx.objects, d / "objects")
            db = d / "objects" / "objects.db"
            db.write_bytes(text if isinstance(text, bytes) else text.encode())
            return ["extract-frame", str(fx.frame), "--objects", str(d / "objects")]
        out.append(Case(f"objects.db/{name}", build, frozenset({1, 2}) if name in ("crlf", "bom") else frozenset({2})))
    for name, make in (("objects-is-a-jpeg", lambda d: fx.frame), ("objects-fifo-db", None),
                       ("objects-missing", lambda d: d / "nothing"), ("objects-empty-folder", None),
                       ("objects-dev-zero", lambda d: Path("/dev/zero"))):
        def build(d: Path, make=make, name=name) -> list[str]:
            if name == "objects-fifo-db":
                (d / "objects").mkdir()
                os.mkfifo(d / "objects" / "objects.db")
                target = d / "objects"
            elif name == "objects-empty-folder":
                (d / "objects").mkdir()
                target = d / "objects"
            else:
                target = make(d)
            return ["extract-frame", str(fx.frame), "--objects", str(target)]
        out.append(Case(f"objects/{name}", build, frozenset({2})))
    out += _mask_cases(fx) + _study_cases(fx) + _cluster_cases(fx) + _profile_cases(fx) + _predict_cases(fx, frames)
    out += _settings_cases(fx, frames)
    from hostile_inputs_two import round_two_cases
    out += round_two_cases(fx)
    return out


def _mask_cases(fx: Fixtures) -> list[Case]:
    import cv2
    variants = {"mask-empty": np.zeros((500, 500), np.uint8), "mask-wrong-size": np.full((100, 80), 255, np.uint8),
                "mask-garbage": None}
    out = []
    for name, mask in variants.items():
        def build(d: Path, mask=mask) -> list[str]:
            import shutil
            shutil.copytree(fx.objects, d / "objects")
            target = d / "objects" / "2_mask.jpg"
            if mask is None:
                target.write_bytes(os.urandom(3000))
            else:
                cv2.imwrite(str(target), mask)
            return ["extract-frame", str(fx.frame), "--objects", str(d / "objects")]
        out.append(Case(f"objects/{name}", build, frozenset({2})))
    return out


def _study_copy(fx: Fixtures, d: Path) -> Path:
    import shutil
    shutil.copytree(fx.study, d / "study", symlinks=True)
    return d / "study"


def _study_cases(fx: Fixtures) -> list[Case]:
    def edit(change: Callable[[Path], None], allowed=frozenset({2}), extra: Callable[[Path], list[str]] = lambda d: []):
        def build(d: Path) -> list[str]:
            study = _study_copy(fx, d)
            change(study)
            return ["extract", str(study), "--out", str(d / "out"), "--workers", "1", "--filter", "thesis",
                    "--calibration", "fixed", *extra(d)]
        return build, allowed

    def write(rel: str, data: str | bytes):
        return lambda s: (s / rel).write_bytes(data if isinstance(data, bytes) else data.encode())

    def fifo_frame(s: Path) -> None:
        os.mkfifo(s / "recordings" / "s1" / "rgb" / "00009.jpg")

    def loop_frame(s: Path) -> None:
        (s / "recordings" / "s1" / "rgb" / "00008.jpg").symlink_to("00008.jpg")

    def out_is_file(d: Path) -> list[str]:
        (d / "out-file").write_text("not a folder")
        return ["--out", str(d / "out-file")]

    import shutil
    table = {
        "no-study-yaml": lambda s: (s / "study.yaml").unlink(),
        "study-yaml-malformed": write("study.yaml", "name: [unclosed\n  objects: {2: x"),
        "study-yaml-list": write("study.yaml", "- a\n- b\n"),
        "study-yaml-non-integer-tag": write("study.yaml", "name: x\nobjects: {two: hammer}\n"),
        "study-yaml-objects-list": write("study.yaml", "name: x\nobjects: [hammer, pen]\n"),
        "study-yaml-non-utf8": write("study.yaml", b"name: \xff\xfe\n"),
        "study-yaml-fifo": lambda s: ((s / "study.yaml").unlink(), os.mkfifo(s / "study.yaml")),
        "no-objects-folder": lambda s: shutil.rmtree(s / "objects"),
        "session-yaml-malformed": write("recordings/s1/session.yaml", "giver: [a\n"),
        "session-yaml-list": write("recordings/s1/session.yaml", "- giver\n"),
        "session-yaml-fifo": lambda s: ((s / "recordings/s1/session.yaml").unlink(),
                                        os.mkfifo(s / "recordings/s1/session.yaml")),
    }
    out = [Case(f"study/{name}", *edit(change)) for name, change in table.items()]
    out.append(Case("study/fifo-frame", *edit(fifo_frame, frozenset({0}))))
    out.append(Case("study/symlink-loop-frame", *edit(loop_frame, frozenset({0}))))
    out.append(Case("study/corrupt-frame", *edit(write("recordings/s1/rgb/00001.jpg", b"\xff\xd8garbage"), frozenset({0}))))
    out.append(Case("study/empty-recording", *edit(lambda s: shutil.rmtree(s / "recordings" / "s1" / "rgb"), frozenset({0}))))
    out.append(Case("study/out-is-a-file", *edit(lambda s: None, frozenset({2}), out_is_file)))
    out.append(Case("study/not-a-folder", lambda d: ["extract", str(fx.frame), "--out", str(d / "out")], frozenset({2})))
    return out


def _cluster_cases(fx: Fixtures) -> list[Case]:
    import pandas as pd

    def samples(make: Callable[[Path], Path], *extra: str) -> Callable[[Path], list[str]]:
        return lambda d: ["cluster", str(make(d)), "--out", str(d / "out"), "--k-min", "2", "--k-max", "3", *extra]

    def table(edit: Callable[[pd.DataFrame], pd.DataFrame], suffix: str = ".csv"):
        def make(d: Path) -> Path:
            frame = edit(pd.read_csv(fx.samples))
            path = d / f"samples{suffix}"
            frame.to_csv(path, index=False)
            return path
        return make

    def raw(data: bytes, name: str = "samples.parquet"):
        def make(d: Path) -> Path:
            (d / name).write_bytes(data)
            return d / name
        return make

    def with_truth(data: bytes):
        def build(d: Path) -> list[str]:
            (d / "truth.csv").write_bytes(data)
            return ["cluster", str(fx.samples), "--out", str(d / "out"), "--k-min", "2", "--k-max", "3",
                    "--truth", str(d / "truth.csv")]
        return build

    def out_file(d: Path) -> list[str]:
        (d / "out").write_text("a file")
        return ["cluster", str(fx.samples), "--out", str(d / "out"), "--k-min", "2", "--k-max", "3"]

    def strings(f):
        f = f.astype({"distance_ratio": object})
        f.loc[3, "distance_ratio"] = "lots"
        return f

    def huge(f):
        f.loc[0, "area_ratio"] = 1e300
        return f

    def nulls(f):
        f.loc[:9, "object"] = None
        return f

    def identical(f):
        return pd.DataFrame([f.iloc[0]] * 30)

    specs = {
        "csv-named-parquet": samples(lambda d: raw(fx.samples.read_bytes())(d)),
        "zero-bytes": samples(raw(b"")), "garbage-parquet": samples(raw(os.urandom(2000))),
        "garbage-csv": samples(raw(os.urandom(2000), "samples.csv")),
        "strings-in-a-feature": samples(table(strings)), "feature-1e300": samples(table(huge)),
        "null-objects": samples(table(nulls)), "thirty-identical": samples(table(identical)),
        "no-object-column": samples(table(lambda f: f.drop(columns="object"))),
        "missing-feature": samples(table(lambda f: f.drop(columns="direction_x"))),
        "k-min-0": lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"), "--k-min", "0"],
        "k-min-above-k-max": lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"), "--k-min", "9", "--k-max", "3"],
        "k-above-samples": lambda d: ["cluster", str(fx.samples), "--out", str(d / "out"), "--k", "500"],
        "truth-garbage": with_truth(os.urandom(1000)), "truth-wrong-columns": with_truth(b"a,b\n1,2\n"),
        "truth-empty": with_truth(b""), "out-is-a-file": out_file,
        "samples-fifo": samples(lambda d: (os.mkfifo(d / "s.csv"), d / "s.csv")[1]),
        "samples-missing": samples(lambda d: d / "none.parquet"),
    }
    return [Case(f"cluster/{name}", build, frozenset({2})) for name, build in specs.items()]


def _profile_cases(fx: Fixtures) -> list[Case]:
    def profile(text: str | bytes, command: str = "train") -> Callable[[Path], list[str]]:
        def build(d: Path) -> list[str]:
            path = d / "hostile.yaml"
            path.write_bytes(text if isinstance(text, bytes) else text.encode())
            extra = ["--out", str(d / "out")] if command in ("synth", "train") else []
            return [command, "--profile", str(path), *extra]
        return build

    base = f"extends: {REPO / 'params' / 'ci.yaml'}\n"
    train = {
        "n_components-7.5": "clustering: {n_components: 7.5}", "n_components-0": "clustering: {n_components: 0}",
        "batch_size-0": "classification: {batch_size: 0}", "dropout-5": "classification: {dropout: 5.0}",
        "epochs-minus-1": "classification: {epochs: -1}", "trainable-fc99": "classification: {trainable: [fc99]}",
        "device-cuda": "classification: {device: cuda}", "copies-0": "classification: {copies_per_photo: 0}",
        "learning-rate-negative": "classification: {learning_rate: -1.0}", "unknown-key": "classifcation: {epochs: 1}",
        "wrong-type": "classification: {epochs: many}",
    }
    synth = {
        "fetching-x": "study: {frames_per_phase: {fetching: 'x', approach: 1, moment: 1, exchange: 1, after: 1}}",
        "frame-size-one-number": "study: {frame_size: [1920]}", "frame-smaller-than-roi": "study: {frame_size: [320, 240]}",
        "participants-1": "study: {participants: 1}",
    }
    out = [Case(f"train/{name}", profile(base + text), frozenset({2})) for name, text in train.items()]
    out += [Case(f"synth/{name}", profile(base + text, "synth"), frozenset({2})) for name, text in synth.items()]
    out += [Case("profile/not-yaml", profile("a: [b\n"), frozenset({2})),
            Case("profile/non-utf8", profile(b"\xff\xfe: 1"), frozenset({2})),
            Case("profile/a-list", profile("- 1\n- 2\n"), frozenset({2})),
            Case("profile/extends-itself", profile("extends: hostile.yaml\n"), frozenset({2})),
            Case("profile/extends-missing", profile("extends: nothing-here\n"), frozenset({2})),
            Case("profile/dot-dot-name", lambda d: ["train", "--profile", str(_write(d / "..yaml", base))], frozenset({2})),
            Case("profile/unknown-name", lambda d: ["figures", "--profile", "no-such-profile"], frozenset({2})),
            Case("figures/only-unknown-notebook", lambda d: ["figures", "--profile", "ci", "--only", "../etc/passwd"],
                 frozenset({2})),
            Case("synth/out-foreign-folder", _foreign_out, frozenset({2}))]
    return out


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _foreign_out(d: Path) -> list[str]:
    (d / "out" / "notes").mkdir(parents=True)
    (d / "out" / "thesis-draft.tex").write_text("\\documentclass{article}")
    return ["synth", "--profile", str(REPO / "params" / "ci.yaml"), "--out", str(d / "out")]


def _predict_cases(fx: Fixtures, frames: dict) -> list[Case]:
    out = []
    for name in ("dev-zero", "fifo", "garbage", "half-jpeg-with-end-marker", "jpeg-claims-30000x30000", "missing",
                 "folder", "empty"):
        make = frames[name]
        out.append(Case(f"predict/{name}", lambda d, make=make: ["predict", "--model", str(fx.model),
                                                                 str(make(d / "image.jpg"))], frozenset({1})))

    class Planted:
        def __reduce__(self):
            return (os.system, ("touch planted-code-ran",))

    models = {"garbage": os.urandom(4000), "empty": b"", "malicious-pickle": pickle.dumps(Planted()),
              "text": b"not a model"}
    for name, data in models.items():
        def build(d: Path, data=data) -> list[str]:
            (d / "model.pt").write_bytes(data)
            return ["predict", "--model", str(d / "model.pt"), str(fx.frame)]
        out.append(Case(f"model/{name}", build, frozenset({2})))
    out.append(Case("model/fifo", lambda d: (os.mkfifo(d / "m.pt"), ["predict", "--model", str(d / "m.pt"), str(fx.frame)])[1],
                    frozenset({2})))
    return out


def _settings_cases(fx: Fixtures, frames: dict) -> list[Case]:
    """``handover settings``: hostile captures (a rejection line each, status 1) and hostile
    settings files (a named error, status 2)."""
    out = []
    command = ["settings", "--model", str(fx.model), "--settings", str(fx.settings)]
    for name in ("dev-zero", "fifo", "garbage", "jpeg-claims-30000x30000", "folder"):     # the others: predict's
        make = frames[name]

        def build(d: Path, make=make) -> list[str]:
            (d / "registered").mkdir()
            (d / "depth").mkdir()
            (d / "depth" / "0").write_bytes(np.full((424, 512), 700, "<f4").tobytes())
            return [*command, str(make(d / "registered" / "0.jpg"))]
        out.append(Case(f"settings/{name}", build, frozenset({1})))

    def capture(d: Path, depth: bytes | None) -> list[str]:
        import cv2
        (d / "registered").mkdir()
        (d / "depth").mkdir()
        cv2.imwrite(str(d / "registered" / "0.jpg"), np.full((424, 512, 3), 200, np.uint8))
        if depth is not None:
            (d / "depth" / "0").write_bytes(depth)
        return [*command, str(d / "registered" / "0.jpg")]
    flat = np.full((424, 512), 700, "<f4")
    two = flat.copy()
    two[100:160, 60:200] -= 40
    two[250:310, 300:450] -= 40
    for name, depth in {"no-depth-file": None, "depth-wrong-size": flat[:100].tobytes(),
                        "depth-all-missing": np.zeros((424, 512), "<f4").tobytes(), "depth-nan": np.full((424, 512), np.nan, "<f4").tobytes(),
                        "nothing-on-the-table": flat.tobytes(), "two-objects": two.tobytes()}.items():
        out.append(Case(f"settings/{name}", lambda d, depth=depth: capture(d, depth), frozenset({1})))
    valid = json.loads(fx.settings.read_text())
    broken = {"garbage": os.urandom(3000), "empty": b"", "text": b"not json", "nested": b"[" * 100000,
              "other-format": json.dumps({**valid, "format": "x"}).encode(),
              "nan-setting": json.dumps({**valid, "classes": {"A": {**valid["classes"]["A"], "along": float("nan")}, "B": valid["classes"]["B"]}}).encode(),
              "no-classes": json.dumps({**valid, "classes": {}}).encode(),
              "bad-end-rule": json.dumps({**valid, "ends": {"A": {"rule": "guess", "coef": [1.0]}}}).encode(),
              "huge-integer": json.dumps({**valid, "classes": {**valid["classes"], "A": {**valid["classes"]["A"], "along": 10 ** 400}}}).encode(),
              "short-template": json.dumps({**valid, "references": {**valid["references"], "cup": {**valid["references"]["cup"], "template": [1.0]}}}).encode()}
    for name, data in broken.items():
        def build_file(d: Path, data=data) -> list[str]:
            (d / "settings.json").write_bytes(data)
            return ["settings", "--model", str(fx.model), "--settings", str(d / "settings.json"), str(fx.frame)]
        out.append(Case(f"settings-file/{name}", build_file, frozenset({2})))
    out.append(Case("settings-file/fifo", lambda d: (os.mkfifo(d / "s.json"), ["settings", "--model", str(fx.model),
                    "--settings", str(d / "s.json"), str(fx.frame)])[1], frozenset({2})))
    return out


# ----------------------------------------------------------------------------- the runner
class CaseTimeout(BaseException):
    """Raised by the alarm: a case that hangs (BaseException, so no ``except Exception`` hides it)."""


def _on_alarm(signum, frame):
    raise CaseTimeout()


def _listing(root: Path, depth: int = 12) -> dict[str, tuple[int, int]]:
    """Every file and folder under ``root`` (to ``depth`` levels; the repository's data/ and reports/
    to 3, which is where a profile's twin, cache and report folders are) with size and mtime."""
    out = {}
    if root.parent == REPO and root.name in ("data", "reports"):
        depth = 3
    base = len(root.parts)
    for dirpath, dirs, files in os.walk(root):
        if len(Path(dirpath).parts) - base >= depth:
            dirs[:] = []
        for f in [*files, *dirs]:
            p = Path(dirpath) / f
            try:
                st = os.lstat(p)
            except OSError:
                continue
            out[str(p)] = (st.st_size, st.st_mtime_ns)
    return out


def run_case(case: Case, folder: Path, fixtures_root: Path) -> dict:
    import re

    from handoverlib.errors import HandoverError
    from handoverlib.files import LOCK_NAME
    from handoverlib.workflow import cli

    folder.mkdir(parents=True)
    saved_env = {k: os.environ.get(k) for k in (case.env or {})}
    os.environ.update(case.env or {})
    argv = case.build(folder)
    watched = [folder, fixtures_root, REPO / "params", REPO / "data", REPO / "reports"]
    before = {str(w): _listing(w) for w in watched}
    stdout, stderr = io.StringIO(), io.StringIO()
    status, escaped, timed_out = None, None, False
    start = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(folder)
    limit = resource.getrlimit(resource.RLIMIT_FSIZE)
    signal.alarm(TIMEOUT_S)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            if case.fsize is not None:
                resource.setrlimit(resource.RLIMIT_FSIZE, (case.fsize, limit[1]))
            if callable(argv):
                try:
                    argv()
                    status = 0
                except HandoverError as exc:
                    print(f"handover (python): {exc}", file=sys.stderr)
                    status = 2
            else:
                status = cli.main(argv)
    except SystemExit as exc:        # argparse
        status = exc.code if isinstance(exc.code, int) else 2
    except CaseTimeout:
        timed_out = True
    except BaseException as exc:     # noqa: BLE001 - an escaped exception is the finding
        escaped = f"{type(exc).__name__}: {exc}"[:300]
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, limit)
        signal.alarm(0)
        os.chdir(cwd)
    after_problem = None
    if case.after is not None:
        try:
            after_problem = case.after(folder)
        except Exception as exc:    # noqa: BLE001 - a check that cannot run is a finding too
            after_problem = f"the check of what the run left failed: {type(exc).__name__}: {exc}"[:300]
    for key, value in saved_env.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
    if callable(argv):
        argv = [f"(python: {case.name})"]
    written, deleted = [], []
    for w in watched:
        after = _listing(w)
        changed = [path for path, sig in after.items() if before[str(w)].get(path) != sig]
        if Path(w) in (REPO / "data", REPO / "reports"):
            changed = [path for path in changed if not Path(path).is_dir()]    # a folder's mtime moves with its files
        written += [path for path in changed if not path.startswith(str(folder / "out"))]
        deleted += [path for path in before[str(w)] if path not in after and not path.endswith(LOCK_NAME)]
    lines = [line for line in stderr.getvalue().splitlines() if line.strip()]
    said = "\n".join([*lines[-1:], stdout.getvalue()])
    return {**_outcome(argv, status, stdout.getvalue(), folder), "name": case.name, "argv": argv, "status": status,
            "allowed": sorted(case.allowed), "escaped": escaped,
            "timed_out": timed_out, "seconds": round(time.perf_counter() - start, 2),
            "traceback": "Traceback (most recent call last)" in stderr.getvalue(),
            "last_stderr": lines[-1][:300] if lines else "", "written_outside": written, "deleted": deleted,
            "round_two": case.says is not None or case.after is not None,
            "says_ok": case.says is None or re.search(case.says, said) is not None,
            "one_line_ok": not case.one_line or _one_line(lines),
            "longest_line": max((len(line) for line in lines), default=0),
            "after_problem": after_problem, "stdout_tail": stdout.getvalue()[-300:]}


def _one_line(lines: list[str]) -> bool:
    """A named error in one stderr line (``handover <command>: ...``), or a usage error: argparse's
    usage, then its one ``error:`` line (progress bars not counted)."""
    import re

    lines = [line for line in lines if not re.search(r"\d+%\|", line)]
    if len(lines) == 1:
        return lines[0].startswith("handover ")
    return bool(lines) and lines[0].startswith("usage:") and ": error: " in lines[-1] \
        and sum(": error: " in line for line in lines) == 1


def _outcome(argv: list[str], status, stdout: str, folder: Path) -> dict:
    """What the command left: the rejection reason of ``extract-frame``; for ``extract``, whether
    every frame of the study is in the samples or the rejections."""
    out: dict = {"rejection": None, "frames_accounted": None}
    if argv[0] == "extract-frame" and status == 1:
        try:
            out["rejection"] = json.loads(stdout).get("reason")
        except ValueError:
            pass
    if argv[0] == "extract" and status == 0:
        import pandas as pd
        result = Path(argv[argv.index("--out") + 1])
        seen = set()
        for table in ("samples", "rejections"):
            frame = pd.read_parquet(result / f"{table}.parquet")
            seen |= set(zip(frame["session"], frame["frame"]))
        study = Path(argv[1])
        listed = {(p.parent.parent.name, p.name) for p in (study / "recordings").glob("*/rgb/*")
                  if p.suffix.lower() in (".jpg", ".jpeg", ".png", ".bmp")}
        empty = {(s.name, "") for s in (study / "recordings").iterdir() if not (s / "rgb").is_dir()}
        out["frames_accounted"] = listed | empty <= seen
    return out


def main(argv: list[str]) -> int:
    import tempfile

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    signal.signal(signal.SIGALRM, _on_alarm)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # a write past RLIMIT_FSIZE fails (EFBIG), as on a full disk
    os.environ["HANDOVER_WORKSPACE"] = str(REPO)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        fx = Fixtures(root / "fixtures")
        only = os.environ.get("HOSTILE_ONLY")        # a prefix of case names, to run a few while working on them
        chosen = [c for c in cases(fx) if not only or c.name.startswith(tuple(only.split(",")))]
        results = [run_case(case, root / "cases" / f"{i:03d}", fx.root) for i, case in enumerate(chosen)]
    Path(argv[0]).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO / "tests"))
    sys.exit(main(sys.argv[1:]))
