"""The fuzz suite: hostile inputs against every command, and property tests of the parsers.

``tests/hostile_inputs.py`` builds well over a hundred bad inputs (corrupt, truncated and huge images,
FIFOs, devices, symlink loops, broken objects.db lines, study and profile files, samples tables,
model files) and runs each through ``handover``'s ``main`` in one process under an address-space
limit, with a timeout per case. For every case this asserts: an allowed exit status (a named error
or a rejection), no traceback, no exception escaping, no hang, nothing written outside the output
folder; for a study extracted, every frame is in the samples or the rejections. The second round
(``tests/hostile_inputs_two.py``, issue 40) also asserts what each answer says, one line, and
nothing half-written; Ctrl-C during ``figures`` and ``extract`` is tested in a real process group.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import REPO
from handoverlib.errors import HandoverError, ObjectsDatabaseError

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hostile(tmp_path_factory) -> list[dict]:
    out = tmp_path_factory.mktemp("hostile") / "results.json"
    run = subprocess.run([sys.executable, str(REPO / "tests" / "hostile_inputs.py"), str(out)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(out.read_text())


def test_every_hostile_input_gets_a_named_answer(hostile):
    assert len(hostile) >= 250
    wrong = [r for r in hostile if r["status"] not in r["allowed"] or r["escaped"] or r["timed_out"]
             or r["traceback"] or r["written_outside"] or r["deleted"]]
    assert not wrong, "\n".join(f"{r['name']}: status {r['status']} (allowed {r['allowed']}), escaped {r['escaped']}, "
                                f"timed out {r['timed_out']}, outside {r['written_outside'][:3]}, deleted "
                                f"{r['deleted'][:3]}: {r['last_stderr']}" for r in wrong)


def test_the_second_round_says_what_is_wrong_and_leaves_nothing_half_written(hostile):
    """Issue 40's classes (``tests/hostile_inputs_two.py``): each answer says what it must, a named
    error is one short line, and what the run left passes its case's check."""
    second = [r for r in hostile if r["round_two"]]
    assert len(second) >= 100
    wrong = [r for r in second if not r["says_ok"] or not r["one_line_ok"] or r["after_problem"]
             or r["longest_line"] > 500]
    assert not wrong, "\n".join(f"{r['name']}: says {r['says_ok']}, one line {r['one_line_ok']}, left "
                                f"{r['after_problem']}, longest line {r['longest_line']}: {r['last_stderr'][:200]} "
                                f"{r['stdout_tail'][-150:]!r}" for r in wrong)


def test_bad_input_is_one_line_naming_the_problem(hostile):
    for r in hostile:
        if r["status"] == 2 and r["name"].split("/")[0] not in ("profile",) and r["last_stderr"]:
            assert r["last_stderr"].startswith("handover ") or "usage:" in r["last_stderr"] or "error:" in r["last_stderr"], r


def test_no_case_hangs_or_takes_long(hostile):
    slow = [(r["name"], r["seconds"]) for r in hostile if r["seconds"] > 20]
    assert not slow


def test_a_rejected_frame_says_why(hostile):
    frames = [r for r in hostile if r["name"].startswith("extract-frame/") and r["status"] == 1]
    assert len(frames) >= 20
    assert all(r["rejection"] for r in frames)
    unreadable = {r["name"].split("/")[1] for r in frames if r["rejection"] == "unreadable-image"}
    assert {"empty", "half-jpeg", "half-jpeg-with-end-marker", "jpeg-claims-30000x30000", "fifo", "dev-zero",
            "symlink-loop", "png-claims-100000x100000", "webp-10000x10000", "tiff-named-jpg", "bmp-claims-huge"} <= unreadable


def test_an_extracted_study_loses_no_frame(hostile):
    studies = [r for r in hostile if r["name"].startswith("study/") and r["status"] == 0]
    assert len(studies) >= 3
    for r in studies:
        assert r["frames_accounted"], r


# ----------------------------------------------------------------------------- property tests
_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                    st.text(alphabet="0123456789.eE+-x", max_size=8))


@st.composite
def db_lines(draw):
    point = st.builds(lambda a, b: f"({a},{b})", _number, _number)
    parts = [draw(st.sampled_from(["2.jpg", "a/b/3.png", "../x.jpg", "4", "", "5.JPG"])),
             draw(st.one_of(st.integers(-5, 10**9).map(str), st.text(max_size=4))),
             "".join(draw(st.lists(point, min_size=0, max_size=5))),
             draw(point), draw(point)]
    separator = draw(st.sampled_from([":", "::", ";"]))
    return separator.join(parts) + draw(st.sampled_from(["", " ", "\r", ":extra"]))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(line=st.one_of(db_lines(), st.text(max_size=200)))
def test_an_objects_db_line_parses_or_is_a_named_error(line):
    from handoverlib.frames.objects import parse_objects_line

    try:
        record = parse_objects_line(line)
    except ObjectsDatabaseError:
        return
    assert record.tag_corners.shape == (4, 2) and np.all(np.isfinite(record.tag_corners))
    assert record.tag_id >= 0 and np.all(np.isfinite(record.centre))


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=600), prefix=st.sampled_from([b"", b"\xff\xd8", b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff\xc0"]))
def test_any_bytes_decode_or_are_an_unreadable_image(data, prefix):
    from handoverlib.errors import UnreadableImageError
    from handoverlib.imageio import decode_image

    try:
        image = decode_image(prefix + data)
    except UnreadableImageError:
        return
    assert image.dtype == np.uint8 and image.size > 0


@settings(max_examples=60, deadline=None)
@given(columns=st.dictionaries(st.sampled_from(["object", "rotation_z", "distance_ratio", "area_ratio", "direction_x",
                                               "direction_y", "tag_id"]),
                               st.lists(st.one_of(st.floats(), st.integers(), st.text(max_size=3), st.none()),
                                        min_size=12, max_size=12), min_size=1))
def test_any_samples_table_clusters_or_is_a_named_error(columns):
    from handoverlib.clustering.settings import ClusteringConfig, cluster_samples

    table = pd.DataFrame(columns)
    try:
        checked = _checked_samples(table)
        cluster_samples(checked, ClusteringConfig(k_range=(2, 3)))
    except HandoverError:
        return


def _checked_samples(table: pd.DataFrame) -> pd.DataFrame:
    """The clustering stage's own check of a samples table when it has one, else the table."""
    import handoverlib.clustering as clustering

    check = getattr(clustering, "check_samples", None)
    return check(table) if check is not None else table


# ----------------------------------------------------------------------------- pipes and videos
def test_a_closed_pipe_is_quiet(tmp_path, synthetic_objects_dir):
    """``handover extract-frame ... | head``, the reader gone before the output is written: no
    BrokenPipeError traceback, status 141. The pipe's read end is closed before the child writes."""
    import cv2

    frame = tmp_path / "frame.jpg"
    cv2.imwrite(str(frame), np.full((1080, 1920, 3), 90, np.uint8))
    child = subprocess.Popen([sys.executable, "-m", "handoverlib.workflow.cli", "extract-frame", str(frame),
                              "--objects", str(synthetic_objects_dir)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()
    _, stderr = child.communicate(timeout=120)
    assert b"Traceback" not in stderr and b"BrokenPipe" not in stderr, stderr.decode()
    assert child.returncode == 141


def test_a_truncated_video_names_every_missing_frame(tmp_path):
    import cv2

    from handoverlib.study.sources import read_frames

    path = tmp_path / "session.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (640, 480))
    rng = np.random.default_rng(0)
    for _ in range(40):
        writer.write(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8))
    writer.release()
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * 0.6)])
    frames = list(read_frames(path))
    read = [name for name, frame in frames if not isinstance(frame, Exception)]
    assert read == [f"{i:05d}" for i in range(len(read))] and 10 <= len(read) < 40
    name, problem = frames[-1]
    assert name == f"{len(read):05d}-00039" and f"{40 - len(read)} missing" in str(problem)


# ----------------------------------------------------------------------------- Ctrl-C
def _interruptible(argv: list[str], env: dict | None = None) -> subprocess.Popen:
    """``handover ARGV`` in a session of its own, Ctrl-C not ignored (as a terminal starts it)."""
    import os
    import signal

    return subprocess.Popen([sys.executable, "-m", "handoverlib.workflow.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, env={**os.environ, **(env or {})},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _ctrl_c(child: subprocess.Popen) -> tuple[int, list[str]]:
    """Ctrl-C to the child's whole process group, as a terminal sends it; its status and stderr lines."""
    import os
    import signal

    os.killpg(child.pid, signal.SIGINT)
    _, stderr = child.communicate(timeout=120)
    return child.returncode, [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]


def test_ctrl_c_during_figures_is_one_quiet_line(tmp_path):
    """A notebook running in its kernel, Ctrl-C: status 130, ``handover figures: interrupted`` and
    nothing else (no kernel ``ZMQError``, no traceback), the notebook not stamped done, no lock left."""
    import time

    workspace = tmp_path / "workspace"
    (workspace / "notebooks").mkdir(parents=True)
    (workspace / "params").mkdir()
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "study.yaml").write_text("name: empty\nobjects: {}\n")
    (workspace / "params" / "mine.yaml").write_text(f"study_dir: {tmp_path / 'study'}\n")
    (workspace / "notebooks" / "00_wait.py").write_text(
        '# %% tags=["parameters"]\nprofile = "mine"\n\n# %%\nimport time\nprint("waiting", flush=True)\n'
        'time.sleep(120)\n')
    child = _interruptible(["figures", "--profile", "mine"], {"HANDOVER_WORKSPACE": str(workspace)})
    assert "running 00_wait.py" in child.stdout.readline() + child.stdout.readline()
    time.sleep(4)                                     # the kernel started and in the cell
    status, lines = _ctrl_c(child)
    assert status == 130 and lines[-1] == "handover figures: interrupted", lines
    assert not any("Traceback" in line or "ZMQError" in line or "Error" in line for line in lines), lines
    report = workspace / "reports" / "mine"
    assert not (report / ".stamps" / "00_wait.json").exists() and not (report / ".handoverlib.lock").exists()


def _busy_study(root, objects_dir, sessions: int = 3, frames: int = 100):
    """A study of ``sessions`` sessions of ``frames`` 1080p frames each (links to one noise frame)."""
    import shutil

    import cv2

    shutil.copytree(objects_dir, root / "objects")
    (root / "study.yaml").write_text("name: busy\nobjects: {2: bar, 3: green bar}\n")
    frame = root / "frame.jpg"
    cv2.imwrite(str(frame), np.random.default_rng(0).integers(0, 255, (1080, 1920, 3), dtype=np.uint8))
    for s in range(sessions):
        rgb = root / "recordings" / f"s{s}" / "rgb"
        rgb.mkdir(parents=True)
        (rgb.parent / "session.yaml").write_text(f"giver: p{s}\nreceiver: p{s + 1}\n")
        for k in range(frames):
            (rgb / f"{k:05d}.jpg").hardlink_to(frame)
    frame.unlink()
    return root


def test_ctrl_c_during_extraction_leaves_no_half_file(tmp_path, synthetic_objects_dir):
    """Extraction on two processes, Ctrl-C once a session is cached: status 130, the one line last
    (no pool worker's traceback, no progress bar drawn after it), no temporary file, no table and
    no lock left."""
    import time

    out = tmp_path / "out"
    study = _busy_study(tmp_path / "study", synthetic_objects_dir)
    child = _interruptible(["extract", str(study), "--out", str(out), "--workers", "2", "--calibration", "fixed"])
    deadline = time.monotonic() + 120
    while not list((out / "cache").glob("*.parquet")) and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert child.poll() is None, "the extraction ended before it could be interrupted"
    status, lines = _ctrl_c(child)
    assert status == 130 and lines[-1] == "handover extract: interrupted", lines[-5:]
    assert not any("Traceback" in line or "SpawnPoolWorker" in line for line in lines), lines[-10:]
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    assert not (out / "samples.parquet").exists() and not (out / ".handoverlib.lock").exists()
