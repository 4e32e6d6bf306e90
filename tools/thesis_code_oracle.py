"""The thesis author's own extractor and feature code, run as an oracle (never imported by the package).

``../shared/thesis-code`` holds the author's C++ extractor and Python (see its README). This
tool builds the extractor in a folder of the caller's (a temporary one), runs it one process per
frame as the author's ``extract.sh`` did, and runs the author's ``handover2sample`` on what it
wrote, under Debian's ``python3`` (``python3-opencv``, ``python3-numpy``), from a run folder that
holds ``data/objects`` the way the author's code expects it. Nothing of the author's is copied into
the project: the sources are read from ``thesis_code`` and built outside it.

Used by ``tests/test_thesis_code_oracle.py`` and ``benchmarks/bench.py author-extract``::

    python tools/thesis_code_oracle.py STUDY_DIR OUT_DIR   # writes OUT_DIR/author.json
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

#: Debian packages the build and the author's Python need (the thesis-code README's list).
DEBIAN_PACKAGES = ("libopencv-dev", "libapriltag-dev", "cmake", "g++", "pkg-config", "patch",
                   "python3-opencv", "python3-numpy")
#: The interpreter that runs the author's Python (Debian's, with python3-opencv).
AUTHOR_PYTHON = "/usr/bin/python3"

# Runs inside AUTHOR_PYTHON from the run folder: the author's modules read "data/objects/objects.db"
# relative to it. One JSON line per handover of the data file, in file order, as export_samples
# reads them (samples.py's module-level objects carry the first-sample centre over, as in the
# author's runs).
_FEATURES_DRIVER = r"""
import json, sys
sys.path[:0] = [sys.argv[1], sys.argv[1] + "/clustering"]
from handoverdata.data import read_data
from samples import handover2sample
with open(sys.argv[2]) as f:
    while True:
        h = read_data(f)
        if h is None:
            break
        print(json.dumps({"frame": h.filename, "sample": [float(v) for v in handover2sample(h)],
                          "grasp": [h.grasp.x, h.grasp.y, h.grasp.w, h.grasp.h, h.grasp.a]}))
"""


class OracleUnavailable(RuntimeError):
    """The author's extractor cannot be built or run here (a package or the sources are missing)."""


@dataclass(frozen=True)
class AuthorFrame:
    """What the author's pipeline made of one frame.

    ``returncode`` is the extractor's exit status (0 handover, 1 none, negative: it aborted, which
    ``extract.sh`` also counts as no handover); ``sample`` the 13 raw features of
    ``handover2sample`` (None when there was no handover); ``grasp`` the rectangle it printed.
    """

    frame: str
    returncode: int
    stderr: str
    sample: list[float] | None = None
    grasp: list[float] | None = None

    @property
    def handover(self) -> bool:
        return self.returncode == 0


def missing_packages() -> list[str]:
    """The Debian packages of :data:`DEBIAN_PACKAGES` that are not installed."""
    if shutil.which("dpkg-query") is None:
        return list(DEBIAN_PACKAGES)
    missing = []
    for package in DEBIAN_PACKAGES:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Status}", package], capture_output=True, text=True)
        if "install ok installed" not in out.stdout:
            missing.append(package)
    return missing


def build_extractor(thesis_code: Path, workdir: Path) -> Path:
    """Build ``extract_handover`` from ``thesis_code/src/extract`` (with its build patches) in ``workdir``.

    Returns the binary. Raises :class:`OracleUnavailable` naming what is missing.
    """
    thesis_code, workdir = Path(thesis_code), Path(workdir)
    if not (thesis_code / "src" / "extract" / "handover.cpp").is_file():
        raise OracleUnavailable(f"{thesis_code}: no src/extract/handover.cpp (the author's code)")
    missing = missing_packages()
    if missing:
        raise OracleUnavailable(f"Debian packages missing: {' '.join(missing)} (apt-get install -y ...)")
    source = workdir / "extract"
    shutil.rmtree(source, ignore_errors=True)
    shutil.copytree(thesis_code / "src" / "extract", source)
    steps = [["patch", "-p1", "-i", str(thesis_code / "build-patches.diff")],
             ["cmake", "-S", ".", "-B", "build", "-DCMAKE_BUILD_TYPE=Release"],
             ["make", "-C", "build", "extract_handover"]]
    for step in steps:
        out = subprocess.run(step, cwd=source, capture_output=True, text=True)
        if out.returncode != 0:
            raise OracleUnavailable(f"building the author's extractor failed at {' '.join(step)}:\n"
                                    f"{out.stdout[-2000:]}{out.stderr[-2000:]}")
    return source / "build" / "extract_handover"


def prepare_run_folder(objects_dir: Path, run_dir: Path) -> Path:
    """A folder laid out as the author's code expects: ``data/objects`` with its ``objects.db``.

    The images are copied; each db path is rewritten to ``data/objects/<file name>`` (the author's
    Python opens the db paths relative to its working folder; the binary opens ``<tag>_mask.jpg``).
    """
    objects = Path(run_dir) / "data" / "objects"
    shutil.rmtree(objects, ignore_errors=True)
    objects.mkdir(parents=True)
    for image in Path(objects_dir).glob("*.jpg"):
        shutil.copy2(image, objects / image.name)
    lines = []
    for line in (Path(objects_dir) / "objects.db").read_text().splitlines():
        if line.strip():
            path, rest = line.split(":", 1)
            lines.append(f"data/objects/{Path(path).name}:{rest}")
    (objects / "objects.db").write_text("".join(line + "\n" for line in lines))
    return Path(run_dir)


def run_extractor(binary: Path, run_dir: Path, frames: list[Path], processes: int = 1
                  ) -> tuple[list[AuthorFrame], Path, float]:
    """``extract.sh``'s loop: one ``extract_handover --image FRAME --flip`` process per frame,
    ``processes`` of them at a time (1, as ``extract.sh``, for timings; each frame's process is
    independent of the others, so more give the same results in the same order).

    Returns each frame's result, the data file (``#FRAME`` then the binary's output, for each
    handover) and the wall time of the loop in seconds.
    """
    data_file = Path(run_dir) / "data" / "training" / "raw"
    data_file.parent.mkdir(parents=True, exist_ok=True)

    def run(frame: Path) -> subprocess.CompletedProcess:
        return subprocess.run([str(binary), "--image", str(frame), "--flip"], cwd=run_dir,
                              capture_output=True, text=True)

    results, chunks = [], []
    start = time.perf_counter()
    with ThreadPoolExecutor(max(1, processes)) as pool:
        for frame, out in zip(frames, pool.map(run, frames)):
            results.append(AuthorFrame(str(frame), out.returncode, out.stderr.strip()))
            if out.returncode == 0:
                chunks.append(f"#{frame}\n{out.stdout.rstrip()}\n")
    elapsed = time.perf_counter() - start
    data_file.write_text("".join(chunks))
    return results, data_file, elapsed


def run_author_features(thesis_code: Path, run_dir: Path, data_file: Path) -> dict[str, dict]:
    """``handover2sample`` on every handover of the data file, in its order: frame -> record."""
    out = subprocess.run([AUTHOR_PYTHON, "-c", _FEATURES_DRIVER, str(Path(thesis_code) / "src"), str(data_file)],
                         cwd=run_dir, capture_output=True, text=True)
    if out.returncode != 0:
        raise OracleUnavailable(f"the author's Python failed:\n{out.stderr[-3000:]}")
    records = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    return {r["frame"]: r for r in records}


def study_frames(study_dir: Path) -> list[Path]:
    """Every colour frame of a study in ``extract.sh``'s order (recordings, then frames, by name)."""
    return sorted(Path(study_dir).glob("recordings/*/rgb/*.jpg"))


def run_oracle(thesis_code: Path, study_dir: Path, workdir: Path, processes: int = 1) -> tuple[list[AuthorFrame], float]:
    """Build, run the extractor on every frame of ``study_dir`` (``processes`` at a time) and the
    author's features on its output.

    Returns the frames (in ``extract.sh``'s order, samples filled in for handovers) and the
    extractor loop's wall time, s.
    """
    binary = build_extractor(thesis_code, workdir)
    run_dir = prepare_run_folder(Path(study_dir) / "objects", Path(workdir) / "run")
    frames, data_file, elapsed = run_extractor(binary, run_dir, [f.resolve() for f in study_frames(study_dir)],
                                               processes)
    samples = run_author_features(thesis_code, run_dir, data_file)
    filled = [AuthorFrame(f.frame, f.returncode, f.stderr, samples.get(f.frame, {}).get("sample"),
                          samples.get(f.frame, {}).get("grasp")) for f in frames]
    return filled, elapsed


# ----------------------------------------------------------------------------- the comparison
#: Tolerances of the acceptance: angles within 0.1 degree, everything else within 1 %.
ANGLE_TOLERANCE_DEG = 0.1
RELATIVE_TOLERANCE = 0.01
#: Degrees per unit of each angle feature in the thesis-code convention.
_DEGREES_PER_UNIT = {"rotation_z": 180.0, "direction_angle": 360.0, "grasp_angle": 1.0}


def compare_frames(author: list[AuthorFrame], frames: "pd.DataFrame") -> "pd.DataFrame":
    """One row per frame: whether each side found a handover, and both sides' 13 features.

    ``frames`` is :func:`~handoverlib.study.extraction.extract_study`'s frames table (thesis-code
    convention). The author's grasp rectangle is normalised like handoverlib's
    (:func:`~handoverlib.frames.grasp.normalise_rectangle`): OpenCV 4.6 reports an axis-aligned
    rectangle as 0 or 90 degrees depending on the contour, the same rectangle either way.
    """
    import numpy as np
    import pandas as pd

    from handoverlib.frames.features import RAW_FEATURES
    from handoverlib.frames.grasp import normalise_rectangle

    ours = frames.set_index(["session", "frame"])
    rows = []
    for a in author:
        path = Path(a.frame)
        key = (path.parent.parent.name, path.name)
        row = ours.loc[key]
        sample = list(a.sample) if a.sample else [np.nan] * len(RAW_FEATURES)
        if a.sample:
            sample[9], sample[10], sample[8] = normalise_rectangle(sample[9], sample[10], sample[8])
        rows.append({"session": key[0], "frame": key[1], "author_handover": a.handover,
                     "handover": row["status"] == "observation", "author_stderr": a.stderr[-80:],
                     "reason": row["reason"],
                     **{f"author_{n}": v for n, v in zip(RAW_FEATURES, sample)},
                     **{n: row.get(n, np.nan) for n in RAW_FEATURES}})
    return pd.DataFrame(rows)


def feature_agreement(comparison: "pd.DataFrame") -> "pd.DataFrame":
    """Per feature, on the frames where both found a handover: the share within tolerance, the
    median and largest difference (degrees for angles, relative otherwise)."""
    import numpy as np
    import pandas as pd

    from handoverlib.frames.features import RAW_FEATURES

    both = comparison[comparison["author_handover"] & comparison["handover"]]
    rows = []
    for name in RAW_FEATURES:
        theirs, ours = both[f"author_{name}"].astype(float), both[name].astype(float)
        if name in _DEGREES_PER_UNIT:
            diff = (theirs - ours).abs() * _DEGREES_PER_UNIT[name]
            within, unit = diff <= ANGLE_TOLERANCE_DEG, "deg"
        else:
            diff = (theirs - ours).abs() / np.maximum(theirs.abs(), 1e-12)
            within, unit = diff <= RELATIVE_TOLERANCE, "relative"
        rows.append({"feature": name, "frames": len(both), "agree": float(within.mean()) if len(both) else np.nan,
                     "median_difference": float(diff.median()), "max_difference": float(diff.max()), "unit": unit})
    return pd.DataFrame(rows)


def main(argv: list[str]) -> int:
    from handoverlib.workflow.workspace import Workspace

    study_dir, out_dir = Path(argv[0]), Path(argv[1])
    out_dir.mkdir(parents=True, exist_ok=True)
    frames, elapsed = run_oracle(Workspace.find(Path(__file__).parent).thesis_code, study_dir, out_dir)
    (out_dir / "author.json").write_text(json.dumps({"seconds": elapsed, "frames": [f.__dict__ for f in frames]}))
    print(f"{sum(f.handover for f in frames)} handovers in {len(frames)} frames, {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
