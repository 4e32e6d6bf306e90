"""Where a study's tasks run: this process, a pool of local processes, or the workers of a Dask cluster.

:func:`map_tasks` is the one place the extraction (chunks of frames) and the twin (sessions) hand
their work out. Each task is a plain picklable value naming its files (the frames are read where
it runs, never shipped) and ``fn`` a module-level function; ``init`` prepares a worker's state once
(the reference objects, a tag detector; each thread's own in a Dask worker of several threads) and
is run again only when it is given work with other ``init_args`` or by another :class:`Engine` (an
engine keeps its processes for several rounds: the study extraction's two passes share one).

Engines
-------
``scheduler=None``, ``workers == 1``
    Every task in this process.
``scheduler=None``, ``workers > 1``
    A pool of ``workers`` spawned processes on this machine (the default; it starts its processes
    every run: ``bench.py scaling`` compares it with a running Dask cluster at equal workers).
``scheduler="tcp://HOST:PORT"``
    The workers of an existing Dask cluster (``dask scheduler`` + ``dask worker``, or
    ``dask-jobqueue`` on Slurm). The tasks' paths must be readable where the workers run. Dask
    schedules, retries and reassigns: a task whose worker dies is run again on another worker; a
    task that has killed ``distributed.scheduler.allowed-failures`` workers (3) is an error.
``scheduler="local"``
    A Dask ``LocalCluster`` of ``workers`` single-threaded processes started for the call.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import hashlib
import importlib
import logging
import multiprocessing as mp
import os
import pickle
import threading
import uuid
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from handoverlib.errors import HandoverError

log = logging.getLogger(__name__)

# The init a worker thread last ran: a task's state is its thread's (a Dask worker of several
# threads prepares each of them, so no two tasks share a tag detector), kept for its later tasks.
_prepared = threading.local()
_buffers_kept: list[bool] = []         # this process keeps frame buffers (a worker's, set once)


class EngineError(HandoverError):
    """A scheduler that cannot be reached, or a task the cluster gave up on (its workers died)."""


#: The address schemes of a Dask scheduler (``distributed``'s comm backends a cluster is reached by).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def max_workers() -> int:
    """The most local processes an engine starts: four per core of this machine (a pool of more
    only waits on the same cores, and each process holds its own copy of the reference objects)."""
    return 4 * (os.cpu_count() or 1)


def check_workers(workers: int) -> int:
    """``workers`` checked: a whole number from 1 to :func:`max_workers`.

    Raises
    ------
    EngineError
        Anything else; the message gives the range.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= max_workers():
        shown = repr(workers) if isinstance(workers, (int, float)) and abs(workers) < 10 ** 12 else "that"
        raise EngineError(f"workers must be a whole number from 1 to {max_workers()} (four per core of this "
                          f"machine), not {shown}")
    return workers


def check_scheduler(address: str) -> str:
    """A scheduler option checked before any work: ``"local"`` or ``SCHEME://HOST:PORT`` with a
    scheme of :data:`SCHEDULER_SCHEMES`, a host and a port from 1 to 65535; returns it.

    Raises
    ------
    EngineError
        Anything else (``not a url``, ``http://...``, ``""``, ``tcp://[::1``); the message quotes
        at most 60 characters of it.
    """
    from urllib.parse import urlsplit

    shown = repr(address[:60] + ("..." if len(address) > 60 else "")) if isinstance(address, str) else "that"
    usage = "give 'local' or tcp://HOST:PORT (the address `dask scheduler` prints)"
    if not isinstance(address, str):
        raise EngineError(f"a scheduler is a text address, not {type(address).__name__}; {usage}")
    if address == "local":
        return address
    try:
        parts = urlsplit(address)
        port = parts.port
    except ValueError as exc:
        raise EngineError(f"{shown} is not a scheduler address ({exc}); {usage}") from None
    if parts.scheme not in SCHEDULER_SCHEMES:
        scheme = f"its scheme is {parts.scheme!r}" if parts.scheme else "it has no scheme"
        raise EngineError(f"{shown} is not a scheduler address ({scheme}, not one of "
                          f"{', '.join(SCHEDULER_SCHEMES)}); {usage}")
    if not parts.hostname or port is None or not 1 <= port <= 65535 or parts.path not in ("", "/") \
            or parts.query or parts.fragment or parts.username:
        raise EngineError(f"{shown} is not a scheduler address (it needs a host and a port from 1 to 65535, and "
                          f"nothing after them); {usage}")
    return address


def _init_key(init: Callable, init_args: tuple) -> str:
    return hashlib.sha256(pickle.dumps((init.__module__, init.__qualname__, init_args))).hexdigest()


# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def keep_frame_buffers() -> bool:
    """Let this process's allocator keep frame-sized buffers (glibc; elsewhere nothing changes).

    A 1080p frame is a 6 MB buffer, allocated and freed for every frame. Dask starts its workers
    with ``MALLOC_TRIM_THRESHOLD_=65536``, which makes glibc map, zero and unmap every such buffer:
    the extraction ran 1.37x slower in a Dask worker than in a pool process (5.0 against 6.8 s on
    a session). Serving buffers up to 64 MiB from the heap and trimming it above 256 MiB removes
    that (4.7 s). Returns whether the setting was applied.
    """
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, 64 << 20)) and bool(mallopt(_M_TRIM_THRESHOLD, 256 << 20))


def _start_pool_process(preload: tuple[str, ...] = ()) -> None:
    """A pool process leaves Ctrl-C to its parent, which stops the pool (no traceback of each
    worker), and imports ``preload`` while the parent is still listing its tasks."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for module in preload:
        importlib.import_module(module)


def _run_in_worker(task: Any, fn: Callable, init: Callable, init_args: tuple, init_key: str,
                   caller: int | None = None) -> Any:
    """A task in a worker process (or this one): the thread's state prepared once per
    ``init_args``, then ``fn(task)``. ``caller``: the pid of the process that handed the task
    out; any other process (a pool's, a Dask worker's, with a nanny or without) is a worker and
    keeps frame buffers."""
    if getattr(_prepared, "key", None) != init_key:
        if not _buffers_kept and caller is not None and os.getpid() != caller:
            keep_frame_buffers()
            _buffers_kept.append(True)
        init(*init_args)
        _prepared.key = init_key
    return fn(task)


class Engine:
    """An engine kept open for several rounds of tasks (a study's two extraction passes): one
    pool of processes, one Dask client (and ``LocalCluster``), started once.

    Use it as a context manager; :meth:`map` runs a round. ``workers`` and ``scheduler`` are
    :func:`map_tasks`'s. ``preload``: modules the pool's processes import as they start (the
    modules of the tasks' functions), so that the pool is started on entering and its processes'
    imports overlap the caller's own work before the first round (the extraction's hashing of
    every frame).

    Raises
    ------
    EngineError
        On entering: the scheduler cannot be reached.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None, *, preload: tuple[str, ...] = ()):
        check_workers(workers)
        if scheduler is not None:
            check_scheduler(scheduler)
        self.workers, self.scheduler, self.preload = workers, scheduler, tuple(preload)
        self._pool = self._client = self._cluster = None
        # a process prepared by another engine (a long-lived Dask worker, this process) prepares
        # itself again: the files behind the same arguments may have changed since
        self._token = uuid.uuid4().hex

    def __enter__(self) -> "Engine":
        if self.scheduler is not None:
            self._client, self._cluster = _dask_client(self.scheduler, self.workers)
        else:
            self.start_processes()
        return self

    def start_processes(self) -> None:
        """Start the local pool now, when it has ``preload`` and more than one worker (no Dask
        scheduler), so that its processes' imports overlap what the caller does next."""
        if self.scheduler is None and self.workers > 1 and self.preload and self._pool is None:
            self._start_pool()

    def _start_pool(self) -> None:
        # spawn, not fork: a forked child can inherit a locked OpenCV thread pool and hang
        self._pool = mp.get_context("spawn").Pool(self.workers, initializer=_start_pool_process,
                                                  initargs=(self.preload,))

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the pool and close the Dask client (and the cluster started for it)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._pool = self._client = self._cluster = None

    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any], init: Callable[..., None], init_args: tuple, *,
            ordered: bool = False) -> Iterator[Any]:
        """``fn(task)`` for every task, each process prepared by ``init(*init_args)`` once; results
        in task order when ``ordered``, else as they finish."""
        tasks = list(tasks)
        if not tasks:
            return
        key = _init_key(init, init_args) + self._token
        if self._client is not None:
            yield from _on_dask(self._client, fn, tasks, init, init_args, key, self.scheduler, ordered)
        elif self.workers > 1:
            if self._pool is None:
                self._start_pool()
            run = functools.partial(_run_in_worker, fn=fn, init=init, init_args=init_args, init_key=key,
                                    caller=os.getpid())
            yield from (self._pool.imap if ordered else self._pool.imap_unordered)(run, tasks)
        else:
            yield from (_run_in_worker(task, fn, init, init_args, key) for task in tasks)


def map_tasks(fn: Callable[[Any], Any], tasks: Iterable[Any], init: Callable[..., None], init_args: tuple, *,
              workers: int = 1, scheduler: str | None = None, ordered: bool = False) -> Iterator[Any]:
    """``fn(task)`` for every task on the engine chosen by ``workers`` and ``scheduler`` (module notes).

    Results come in task order when ``ordered``, else as they finish. One round on an
    :class:`Engine` of its own.

    Raises
    ------
    EngineError
        The scheduler cannot be reached, or Dask gave up on a task.
    """
    tasks = list(tasks)
    if not tasks:
        return
    with Engine(min(workers, len(tasks)), scheduler) as engine:
        yield from engine.map(fn, tasks, init, init_args, ordered=ordered)


def _dask_client(scheduler: str, workers: int):
    from distributed import Client, LocalCluster

    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
            return Client(cluster), cluster
        return Client(scheduler, timeout="20s"), None
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise EngineError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from exc


def _on_dask(client, fn, tasks, init, init_args, init_key, scheduler, ordered) -> Iterator[Any]:
    """The tasks on ``client``'s cluster, each result as soon as its task is done.

    ``as_completed`` is given this client's event loop: by default it waits on the *current*
    client's, and inside a caller's ``with Client(...)`` that is another loop, which noticed the
    finished tasks only on its own periodic wake-ups: results came 0.5-1.7 s late, every pass
    ended up to 3 s after its last task. ``with_results``: the next results travel while the
    caller handles one.
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    futures = client.map(_run_in_worker, tasks, fn=fn, init=init, init_args=init_args, init_key=init_key,
                         caller=os.getpid(), pure=False)
    try:
        if ordered:
            for future in futures:
                yield future.result()
        else:
            for future, result in as_completed(futures, loop=client.loop, with_results=True):
                if future.status != "finished":
                    future.result()                 # cancelled (an error is raised by as_completed)
                yield result
    except KilledWorker as exc:
        raise EngineError(f"the Dask cluster at {scheduler} gave up on a task: its workers died ({exc})") from exc
    finally:
        client.cancel(futures)
