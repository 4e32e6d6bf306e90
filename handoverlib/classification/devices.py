"""Where the network runs and in which precision: devices and bfloat16 autocast.

Shared by training (:mod:`handoverlib.classification.training`) and inference
(:mod:`handoverlib.classification.inference`).

bfloat16 autocast
-----------------
``autocast="auto"`` runs the forward passes under ``torch.autocast(dtype=torch.bfloat16)`` only
where that is known to be faster (:func:`bfloat16_is_faster`): on CUDA when the GPU supports
bfloat16; on a CPU when oneDNN is available, the CPU has AMX bfloat16 tiles (``amx_bf16`` in
/proc/cpuinfo) and the conv layers run in the loop. The rule comes from measurements on the 2-core
development machine (Xeon with amx_bf16 and avx512_bf16, interleaved runs, shared load): the conv
forward pass of 32 images took 0.59 s in bfloat16 against 0.95 s in float32 (median of 5), a full
all-layer training step 4.3-6.5 s against 6.3-7.6 s; the fast path's fc layers and Adam update
of 58 M parameters are memory-bound and gained nothing (an fc step was slower in bfloat16), so on
the cached-feature fast path ``"auto"`` keeps float32. ``python benchmarks/bench.py train``
re-measures. The default of :class:`~handoverlib.classification.training.TrainConfig` is
``"off"``: the thesis trained in float32.
"""
from __future__ import annotations

import contextlib
from functools import lru_cache

import torch

from handoverlib.errors import DeviceError

AUTOCAST_MODES = ("off", "bfloat16", "auto")
"""The settings of ``autocast`` (:func:`resolve_autocast`)."""


@lru_cache(maxsize=1)
def cpu_flags() -> frozenset[str]:
    """The CPU feature flags of /proc/cpuinfo (empty where it cannot be read)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fp:
            for line in fp:
                if line.startswith("flags"):
                    return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def device_unavailable(device: str | torch.device) -> str | None:
    """Why a CUDA ``device`` cannot be used on this machine, or None (``"auto"``, CPU, a CUDA GPU present).

    Checked when a profile is loaded (:func:`handoverlib.workflow.profiles.check_data`), so that
    ``device: cuda`` on a machine without a GPU fails before any work, and by :func:`resolve_device`.
    """
    if str(device) == "auto":
        return None
    resolved = torch.device(device)
    if resolved.type != "cuda":
        return None
    if not torch.cuda.is_available():
        why = (f"torch {torch.__version__} is built without CUDA" if torch.version.cuda is None
               else "no CUDA GPU is visible")
        return f"device {str(device)!r} asked for but CUDA is not available ({why}); use 'cpu' or 'auto'"
    if resolved.index is not None and resolved.index >= torch.cuda.device_count():
        return f"device {str(device)!r} asked for but only {torch.cuda.device_count()} CUDA GPU(s) are visible"
    return None


def resolve_device(device: str | torch.device) -> torch.device:
    """``"auto"`` to CUDA when available else CPU; other names as given (CUDA checked).

    Raises
    ------
    DeviceError
        A CUDA device asked for where CUDA (or that GPU) is not available (:func:`device_unavailable`);
        a ``ValueError`` too.
    """
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    problem = device_unavailable(device)
    if problem:
        raise DeviceError(problem)
    return torch.device(device)


def bfloat16_is_faster(device: torch.device, *, full_network: bool = True) -> bool:
    """The documented rule behind ``autocast="auto"`` (see the module docstring).

    Parameters
    ----------
    device : torch.device
        Where the network runs.
    full_network : bool
        Whether conv layers run in the loop (False on the cached-feature fast path, where the
        memory-bound fc layers and Adam gain nothing from bfloat16).

    Returns
    -------
    bool
        CUDA: the GPU supports bfloat16. CPU: oneDNN is available, the CPU has AMX bfloat16
        (``amx_bf16``) and the conv layers run in the loop.
    """
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    if device.type == "cpu":
        return full_network and torch.backends.mkldnn.is_available() and "amx_bf16" in cpu_flags()
    return False


def resolve_autocast(autocast: str, device: torch.device, *, full_network: bool = True) -> torch.dtype | None:
    """The autocast dtype of a setting (one of :data:`AUTOCAST_MODES`): ``torch.bfloat16`` or
    ``None`` (float32)."""
    if autocast not in AUTOCAST_MODES:
        raise ValueError(f"autocast must be one of {AUTOCAST_MODES}, got {autocast!r}")
    if autocast == "bfloat16":
        return torch.bfloat16
    if autocast == "auto" and bfloat16_is_faster(device, full_network=full_network):
        return torch.bfloat16
    return None


def autocast_context(device: torch.device, dtype: torch.dtype | None):
    """``torch.autocast`` to ``dtype`` on ``device``; a no-op context for ``None`` (float32)."""
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=dtype)


__all__ = ["AUTOCAST_MODES", "autocast_context", "bfloat16_is_faster", "cpu_flags", "device_unavailable",
           "resolve_autocast", "resolve_device"]
