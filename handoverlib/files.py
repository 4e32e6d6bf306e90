"""Files written whole or not at all: the package's one atomic write.

Every file the package writes for a later reader (a model, a settings file, a cached table, a
section's ``results.json``) is written to a temporary file beside it, then renamed over it: a
reader never sees half a file, and an interrupted or failed write leaves the previous file as it
was and no temporary file behind. The temporary name is unique (process id and random part), so
two runs writing the same file never share one.

The outputs around those writes: :func:`check_writable` checks an output folder (it can be
written, it has room) before a command's work; :func:`storage_error` names an ``OSError`` that is
the storage's fault (a full disk, a read-only folder) in one line; :func:`output_lock` lets one
run at a time write an output (a profile's report, an extraction, a twin).
"""
from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "wb", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file that becomes ``path`` when the block ends without an exception.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is made when missing.
    mode : {"wb", "w"}
        Binary or text.
    **open_kwargs
        Passed to :func:`open` (e.g. ``encoding``).

    Yields
    ------
    file object
        The temporary file, open for writing.

    Notes
    -----
    On any exception (``KeyboardInterrupt`` included) the temporary file is removed and ``path``
    is left untouched.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', not {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    # O_EXCL: a name no other writer holds; mode 0o666 less the umask, as a plain open() would give
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, mode, **open_kwargs) as file:
            yield file
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = str(path)            # a full disk's error names the file it was writing
        raise


def write_text_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_write`; returns the path."""
    with atomic_write(path, "w", encoding="utf-8") as file:
        file.write(text)
    return Path(path)


def write_bytes_atomically(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through :func:`atomic_write`; returns the path."""
    with atomic_write(path, "wb") as file:
        file.write(data)
    return Path(path)


# ----------------------------------------------------------------------------- outputs checked, storage errors named
#: What an ``OSError`` of a write means to a user, by errno: the storage, not a bug.
STORAGE_ERRNOS = {errno.ENOSPC: "no space left on the device", errno.EDQUOT: "the disk quota is used up",
                  errno.EFBIG: "the file would be larger than the device (or this process) allows",
                  errno.EROFS: "the file system is read-only", errno.EACCES: "permission denied",
                  errno.EPERM: "the operation is not permitted there"}


def storage_error(exc: BaseException) -> str | None:
    """A one-line message for an ``OSError`` that is the storage's fault (a full disk, a read-only
    or forbidden folder: :data:`STORAGE_ERRNOS`), naming the file; None for any other exception."""
    if not isinstance(exc, OSError):
        return None
    code = exc.errno
    if code is None:                   # pyarrow's write errors carry it in their text only
        import re

        found = re.search(r"\[Errno (\d+)\]", str(exc))
        code = int(found.group(1)) if found else None
    if code not in STORAGE_ERRNOS:
        return None
    where = f"{exc.filename}: " if exc.filename else ""
    if code in (errno.EACCES, errno.EPERM):
        return f"{where}{STORAGE_ERRNOS[code]} (give a file or folder this user may read, or an output it may write)"
    return (f"{where}cannot write: {STORAGE_ERRNOS[code]} (nothing was left half-written; free some space or "
            "choose a writable output)")


def check_writable(folder: str | Path, need_bytes: int = 0) -> Path:
    """Make ``folder`` (and its parents) and check that a file can be written in it and that it
    has ``need_bytes`` free, before any work; returns it.

    A probe file is created and removed (an ``access()`` test misses read-only mounts seen by root,
    and folders like ``/sys``); the folders made are removed again when the check fails.

    Raises
    ------
    OutputError
        ``folder`` or a parent is a file, the folder cannot be made or written, or it has less room
        than ``need_bytes``; the message names the folder and why.
    """
    from handoverlib.errors import OutputError

    folder = Path(folder)
    made = [p for p in (folder, *folder.parents) if not os.path.lexists(p)]
    for parent in (folder, *folder.parents):
        if os.path.lexists(parent):
            if not parent.is_dir():
                what = "the output folder" if parent == folder else f"a parent of the output folder {folder}"
                raise OutputError(f"{parent}: {what} is an existing file, not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-probe.{os.getpid()}.{secrets.token_hex(4)}"
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        os.unlink(probe)
        free = _free_bytes(folder)
    except OSError as exc:
        for path in made:                       # innermost first
            with contextlib.suppress(OSError):
                path.rmdir()
        reason = STORAGE_ERRNOS.get(exc.errno, exc.strerror or str(exc))
        raise OutputError(f"{folder}: the output folder cannot be written ({reason}); choose a writable one") from None
    if need_bytes and free is not None and free < need_bytes:
        raise OutputError(f"{folder}: needs about {need_bytes / 1e6:.0f} MB and has {free / 1e6:.0f} MB free; "
                          "free some space or choose another output folder")
    return folder


def _free_bytes(folder: Path) -> int | None:
    try:
        info = os.statvfs(folder)
    except (OSError, AttributeError):
        return None
    return info.f_bavail * info.f_frsize


# ----------------------------------------------------------------------------- one run at a time
LOCK_NAME = ".handoverlib.lock"


@contextlib.contextmanager
def output_lock(path: str | Path, what: str) -> Iterator[Path]:
    """Hold the lock file ``path`` for the block: one run at a time writes what it guards.

    The lock is an ``flock`` on the file, which the system releases when its process ends, however
    it ends: a lock left by a run that is gone (killed, its machine restarted) is taken over at once.
    The file names the holder (process, host, start) for the message of a run refused; it is
    removed when the block ends.

    Parameters
    ----------
    path : path-like
        The lock file (its folder is made when missing).
    what : str
        What the lock guards, for the message (``"the report of profile ci"``).

    Raises
    ------
    BusyError
        Another process holds the lock; the message names it and ``what``.
    """
    import fcntl
    import socket
    import time

    from handoverlib.errors import BusyError

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "another process"
            finally:
                os.close(fd)
            raise BusyError(f"{what} is being written by another run ({holder}; lock {path}): wait for it to end, "
                            "then run again") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except OSError:
            same = False
        if same:                                 # not a file its last holder removed meanwhile
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"process {os.getpid()} on {socket.gethostname()}, since {time.strftime('%H:%M:%S')}\n".encode())
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)                              # releases the flock


def file_fingerprint(path: str | Path) -> str:
    """A hash of a file's content (SHA-256, 32 hex digits): what binds a model file and the
    settings learned with it (``settings.json`` records its model's)."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as file:
        while chunk := file.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()[:32]


@contextlib.contextmanager
def atomic_writes(paths, mode: str = "wb", **open_kwargs) -> Iterator[list[IO]]:
    """Files that become ``paths`` together: each written to a temporary file (:func:`atomic_write`),
    flushed to the disk when the block ends, and only then renamed over its path, so that a write
    that fails (a full disk) or an interrupt leaves every previous file as it was."""
    with contextlib.ExitStack() as stack:
        files = [stack.enter_context(atomic_write(path, mode, **open_kwargs)) for path in paths]
        yield files
        for file in files:          # a full disk fails here, before any file is renamed
            file.flush()
            os.fsync(file.fileno())
