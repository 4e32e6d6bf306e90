"""The study engine: the same tables on local processes and on a Dask cluster, and a lost worker."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from handoverlib import engine as engine_module
from handoverlib.engine import Engine, EngineError, map_tasks
from handoverlib.study.extraction import extract_study

DASK = Path(sys.executable).parent / "dask"


def _square(x):
    return x * x


def _noop():
    pass


def test_every_engine_gives_the_same_results_in_order():
    expected = [x * x for x in range(20)]
    assert list(map_tasks(_square, range(20), _noop, (), workers=1)) == expected
    assert list(map_tasks(_square, range(20), _noop, (), workers=2, ordered=True)) == expected
    assert sorted(map_tasks(_square, range(20), _noop, (), workers=2)) == expected


def test_an_unreachable_scheduler_is_a_named_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(EngineError, match="cannot reach the Dask scheduler"):
        list(map_tasks(_square, [1], _noop, (), scheduler=f"tcp://127.0.0.1:{port}"))


def test_only_a_worker_process_changes_its_allocator(monkeypatch):
    """The caller's process keeps its malloc settings; any other (a pool's, a Dask worker's with
    a nanny or without) keeps frame buffers, once."""
    calls = []
    monkeypatch.setattr(engine_module, "keep_frame_buffers", lambda: calls.append(1))
    monkeypatch.setattr(engine_module, "_buffers_kept", [])
    engine_module._run_in_worker(3, _square, _noop, (), "a", caller=os.getpid())
    assert calls == []
    engine_module._run_in_worker(3, _square, _noop, (), "b", caller=os.getpid() + 1)
    engine_module._run_in_worker(3, _square, _noop, (), "c", caller=os.getpid() + 1)
    assert calls == [1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two single-threaded ``dask worker`` processes on 127.0.0.1; stopped by pid."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    logs = tmp_path_factory.mktemp("dask")
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], stdout=open(logs / "scheduler.log", "w"), stderr=subprocess.STDOUT,
                                 env=env)
    workers = [subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                 "--name", f"w{i}"], stdout=open(logs / f"worker{i}.log", "w"),
                                stderr=subprocess.STDOUT, env=env) for i in range(2)]
    from distributed import Client
    deadline = time.time() + 90
    while True:
        try:
            with Client(address, timeout="5s") as client:
                if len(client.scheduler_info()["workers"]) == 2:
                    break
        except OSError:
            pass
        if time.time() > deadline:
            raise RuntimeError(f"the Dask cluster did not start: {(logs / 'scheduler.log').read_text()[-2000:]}")
        time.sleep(1)
    yield {"address": address, "scheduler": scheduler, "workers": workers}
    for process in [*workers, scheduler]:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    for process in [*workers, scheduler]:
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()


@pytest.mark.slow
def test_a_study_on_a_dask_cluster_gives_the_local_tables(ci_study, ci_extraction, cluster, tmp_path):
    on_cluster = extract_study(ci_study, tmp_path / "dask", workers=2, progress=False, scheduler=cluster["address"])
    for table in ("samples", "rejections", "frames"):
        pd.testing.assert_frame_equal(getattr(on_cluster, table), getattr(ci_extraction, table))
    for table in ("samples", "rejections", "frames"):
        assert (tmp_path / "dask" / f"{table}.parquet").is_file()


@pytest.mark.slow
def test_results_come_as_their_tasks_finish_inside_a_callers_client(cluster):
    """Inside the caller's own ``with Client(...)`` (the current client, on another event loop)
    each result still comes as its task finishes: not at that client's next wake-up (0.5-2 s)."""
    from distributed import Client

    with Client(cluster["address"]):
        with Engine(2, cluster["address"]) as engine:         # (the workers import what the tasks name)
            list(engine.map(time.sleep, [0], time.sleep, (0,)))
            start = time.perf_counter()
            assert list(engine.map(time.sleep, [0.05] * 8, time.sleep, (0,))) == [None] * 8
            seconds = time.perf_counter() - start
    assert seconds < 1.0        # 0.2 s of sleeps on 2 workers; 1.8 s when the results waited


@pytest.mark.slow
def test_a_dask_worker_of_two_threads_gives_the_local_tables(ci_study, ci_extraction, tmp_path):
    """Each thread of a worker prepares its own state (tag detector): two tasks at once in one
    process measure what one process does."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as two_threads:
        result = extract_study(ci_study, tmp_path / "threads", progress=False, scheduler=two_threads.scheduler_address)
    for table in ("samples", "rejections", "frames"):
        pd.testing.assert_frame_equal(getattr(result, table), getattr(ci_extraction, table))


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_nothing(ci_study, ci_extraction, cluster, tmp_path):
    """Dask reruns the killed worker's tasks on the other; the tables are the same. The killed worker
    is restarted by its nanny (``dask worker`` keeps one), so the cluster stays whole for later tests."""
    from distributed import Client

    with Client(cluster["address"]) as client:
        pids = client.run(os.getpid)
    victim = sorted(pids.values())[0]

    out = tmp_path / "killed"
    killed = threading.Event()

    def kill_mid_run():                         # once the first session is done: the run is under way
        deadline = time.time() + 120
        while time.time() < deadline and not list((out / "cache").glob("*.parquet")):
            time.sleep(0.05)
        os.kill(victim, signal.SIGKILL)
        killed.set()

    threading.Thread(target=kill_mid_run, daemon=True).start()
    result = extract_study(ci_study, out, workers=2, progress=False, scheduler=cluster["address"])
    assert killed.wait(30)
    with Client(cluster["address"]) as client:
        assert victim not in client.run(os.getpid).values()          # it really died
    pd.testing.assert_frame_equal(result.samples, ci_extraction.samples)
    pd.testing.assert_frame_equal(result.rejections, ci_extraction.rejections)
