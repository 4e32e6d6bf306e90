"""Where a study's tasks run: this process, a pool of local processes, or the workers of a Dask cluster.

:func:`map_tasks` is the one place the extraction (chunks of frames) and the twin (sessions) hand
their work out. Each task is a plain picklable value and ``fn`` a module-level function; ``init``
prepares a process's state once (the reference objects, a tag detector) and is run again only when
a process is given work with other ``init_args``.

Engines
-------
``scheduler=None``, ``workers == 1``
    Every task in this process.
``scheduler=None``, ``workers > 1``
    A pool of ``workers`` spawned processes on this machine (the default: on 2 cores it extracted
    36 frames/s against 26 on a running 2-worker Dask ``LocalCluster``; ``bench.py scaling``).
``scheduler="tcp://HOST:PORT"``
    The workers of an existing Dask cluster (``dask scheduler`` + ``dask worker``, or
    ``dask-jobqueue`` on Slurm). The tasks' paths must be readable where the workers run. Dask
    schedules, retries and reassigns: a task whose worker dies is run again on another worker; a
    task that has killed ``distributed.scheduler.allowed-failures`` workers (3) is an error.
``scheduler="local"``
    A Dask ``LocalCluster`` of ``workers`` single-threaded processes started for the call.
"""
from __future__ import annotations

import hashlib
import logging
import multiprocessing as mp
import pickle
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from handoverlib.errors import HandoverError

log = logging.getLogger(__name__)

_current_init: list[str] = []          # the init a worker process last ran (one per process)


class EngineError(HandoverError):
    """A scheduler that cannot be reached, or a task the cluster gave up on (its workers died)."""


def _init_key(init: Callable, init_args: tuple) -> str:
    return hashlib.sha256(pickle.dumps((init.__module__, init.__qualname__, init_args))).hexdigest()


def _run_in_worker(task: Any, fn: Callable, init: Callable, init_args: tuple, init_key: str) -> Any:
    """A task on a Dask worker: the process's state prepared once per ``init_args``, then ``fn(task)``."""
    if _current_init != [init_key]:
        init(*init_args)
        _current_init[:] = [init_key]
    return fn(task)


def map_tasks(fn: Callable[[Any], Any], tasks: Iterable[Any], init: Callable[..., None], init_args: tuple, *,
              workers: int = 1, scheduler: str | None = None, ordered: bool = False) -> Iterator[Any]:
    """``fn(task)`` for every task on the engine chosen by ``workers`` and ``scheduler`` (module notes).

    Results come in task order when ``ordered``, else as they finish.

    Raises
    ------
    EngineError
        The scheduler cannot be reached, or Dask gave up on a task.
    """
    tasks = list(tasks)
    if not tasks:
        return
    if scheduler is not None:
        yield from _on_dask(fn, tasks, init, init_args, workers, scheduler, ordered)
    elif workers > 1:
        # spawn, not fork: a forked child can inherit a locked OpenCV thread pool and hang
        with mp.get_context("spawn").Pool(min(workers, len(tasks)), init, init_args) as pool:
            yield from (pool.imap if ordered else pool.imap_unordered)(fn, tasks)
    else:
        init(*init_args)
        yield from map(fn, tasks)


def _on_dask(fn, tasks, init, init_args, workers, scheduler, ordered) -> Iterator[Any]:
    from distributed import Client, LocalCluster, as_completed
    from distributed.scheduler import KilledWorker

    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise EngineError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc
    init_key = _init_key(init, init_args)
    try:
        futures = client.map(_run_in_worker, tasks, fn=fn, init=init, init_args=init_args, init_key=init_key,
                             pure=False)
        try:
            for future in (futures if ordered else as_completed(futures)):
                yield future.result()
        except KilledWorker as exc:
            raise EngineError(f"the Dask cluster at {scheduler} gave up on a task: its workers died ({exc})") from exc
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
