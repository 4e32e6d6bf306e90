"""The command line's option types (argparse ``type=``): each option parsed and checked when the
command line is read, before any work, its bad value quoted short in a usage error (exit 2)."""
from __future__ import annotations

import argparse


def whole_number(text: str) -> int:
    """An argparse type: a whole number from -10000 to 10000 (what each stage checks it against
    is its own; a value past that, or a 5000-digit one, is refused here, quoted short)."""
    try:
        value = int(text) if len(text) <= 20 else None
    except ValueError:
        value = None
    if value is None or abs(value) > 10_000:
        raise argparse.ArgumentTypeError(f"must be a whole number from -10000 to 10000, not {text[:20]!r}")
    return value


def workers(text: str) -> int:
    """An argparse type: local processes, 1 to four per core (:func:`handoverlib.engine.check_workers`)."""
    from handoverlib.engine import EngineError, check_workers, max_workers

    try:
        return check_workers(int(text) if text.strip().isdigit() and len(text) <= 6 else 0)
    except EngineError:
        raise argparse.ArgumentTypeError(f"must be a whole number from 1 to {max_workers()} (four per core of "
                                         f"this machine), not {text[:20]!r}") from None


def scheduler(text: str) -> str:
    """An argparse type: 'local' or tcp://HOST:PORT (:func:`handoverlib.engine.check_scheduler`)."""
    from handoverlib.engine import EngineError, check_scheduler

    try:
        return check_scheduler(text)
    except EngineError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def share(text: str) -> float:
    """An argparse type: a finite number from 0 to 1."""
    import math

    try:
        value = float(text) if len(text) <= 40 else math.nan
    except ValueError:
        value = math.nan
    if not 0 <= value <= 1:                  # NaN fails too
        raise argparse.ArgumentTypeError(f"must be a number from 0 to 1, not {text[:20]!r}")
    return value


def port(text: str) -> int:
    """An argparse type: a TCP port, 1 to 65535."""
    try:
        value = int(text) if len(text) <= 10 else 0
    except ValueError:
        value = 0
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port from 1 to 65535, not {text[:20]!r}")
    return value


def listen_address(text: str) -> str:
    """An argparse type: an IP address, or a host name this machine resolves (``localhost``)."""
    import ipaddress
    import re
    import socket

    try:
        ipaddress.ip_address(text)
        return text
    except ValueError:
        pass
    shown = repr(text[:40] + ("..." if len(text) > 40 else ""))
    if (not text or len(text) > 253 or re.fullmatch(r"[0-9.]+", text)
            or not re.fullmatch(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}"
                                r"[A-Za-z0-9])?)*\.?", text)):
        raise argparse.ArgumentTypeError(f"must be an IP address (127.0.0.1, 0.0.0.0, ::1) or a host name, not {shown}")
    try:
        socket.getaddrinfo(text, None)
    except (socket.gaierror, UnicodeError, OSError) as exc:
        raise argparse.ArgumentTypeError(f"{shown} is no address of this machine ({exc}); give an IP address "
                                         f"(127.0.0.1, 0.0.0.0) or localhost") from None
    return text


def object_name(text: str) -> str:
    """An object's name for ``study.yaml``: 1-60 printable characters, no colon or newline."""
    name = text.strip()
    if not 0 < len(name) <= 60 or not name.isprintable() or ":" in name:
        raise argparse.ArgumentTypeError(f"an object's name is 1 to 60 printable characters without ':', "
                                         f"not {text[:30]!r}")
    return name


def url(text: str) -> str:
    """An argparse type: an ``http(s)://HOST/...`` or ``file:///...`` address of a folder."""
    from urllib.parse import urlsplit

    shown = repr(text[:60] + ("..." if len(text) > 60 else ""))
    try:
        parts = urlsplit(text)
        parts.port                              # noqa: B018 - a bad port raises here
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{shown} is not an address ({exc})") from None
    if parts.scheme not in ("http", "https", "file") or (parts.scheme != "file" and not parts.hostname) \
            or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"{shown} is not an http(s):// or file:// address of the assets' folder")
    return text


def image_file(text: str) -> "Path":
    """A path for an image to write: a ``.jpg``, ``.jpeg`` or ``.png`` file name, not a folder."""
    from pathlib import Path

    path = Path(text)
    if path.suffix.lower() not in (".jpg", ".jpeg", ".png") or path.is_dir():
        raise argparse.ArgumentTypeError(f"an image file name ending .jpg, .jpeg or .png, not {text[:60]!r}")
    return path
