"""Files written whole or not at all: the package's one atomic write.

Every file the package writes for a later reader (a model, a settings file, a cached table, a
section's ``results.json``) is written to a temporary file beside it, then renamed over it: a
reader never sees half a file, and an interrupted or failed write leaves the previous file as it
was and no temporary file behind. The temporary name is unique (process id and random part), so
two runs writing the same file never share one.
"""
from __future__ import annotations

import contextlib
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
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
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
