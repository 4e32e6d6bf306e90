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

from handoverlib.engine import EngineError, map_tasks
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
