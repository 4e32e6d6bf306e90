"""What a model file of each learner declares (:class:`ModelSpec`), and the checks its values pass.

Every learner (:mod:`~handoverlib.classification.alexnet`, :mod:`~handoverlib.classification.compact`,
:mod:`~handoverlib.classification.descriptors`) declares one spec: its ``format`` tag, the keys of its
file, how its architecture is written and read back (typed and bounded), and how its network is
built from a checked file. :mod:`~handoverlib.classification.model_files` serves all of them with one
save and one load. A leaf: the checks run on plain data, before any network exists.
"""
from __future__ import annotations

import math
import reprlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MAX_CLASSES = 10_000
"""The most outputs a model file's head may have."""

COMMON_KEYS = ("format", "state_dict", "n_classes", "classes", "class_objects", "preprocessing")
"""The keys every model file has, whatever its learner."""

UNSAVED = "num_batches_tracked"      # batch-norm step counters: not needed to predict, not float


class SchemaError(ValueError):
    """A value of a model file outside its schema (the message names the key)."""


def bad(key: str, expected: str, value) -> SchemaError:
    """``<key> must be <expected>, not <type> <value>``."""
    return SchemaError(f"{key} must be {expected}, not {shown(value)}")


def shown(value) -> str:
    """A value in a message: its type and a repr cut short (a file may hold huge strings)."""
    return f"{type(value).__name__} {reprlib.repr(value)}"


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value) -> bool:
    """An int or a finite float (not a bool)."""
    return is_int(value) or (isinstance(value, float) and math.isfinite(value))


def is_str_list(value) -> bool:
    return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)


def check_n_classes(n_classes) -> int:
    """``n_classes``: an int from 1 to :data:`MAX_CLASSES`."""
    if not is_int(n_classes) or not 1 <= n_classes <= MAX_CLASSES:
        raise bad("n_classes", f"an int from 1 to {MAX_CLASSES}", n_classes)
    return n_classes


def check_dropout(dropout) -> float:
    """``dropout``: a number from 0 to 1."""
    if not is_number(dropout) or not 0 <= dropout <= 1:
        raise bad("dropout", "a number from 0 to 1", dropout)
    return float(dropout)


@dataclass(frozen=True)
class ModelSpec:
    """How one learner's network is written to and read from a model file.

    Attributes
    ----------
    format : str
        The file's ``format`` tag.
    network : type
        The network class (a :class:`torch.nn.Module`) whose instances this spec writes.
    keys : tuple of str
        Every key of the file, :data:`COMMON_KEYS` and the architecture's, in the order an error lists them.
    describe : callable
        ``describe(model) -> dict``: the architecture's values to write beside the weights.
    check : callable
        ``check(payload) -> tuple``: the architecture's values read back, each typed and bounded,
        ``n_classes`` first; raises :class:`SchemaError` naming the key.
    build : callable
        ``build(path, payload, values) -> network``: the state dict checked against the
        architecture ``values`` describe, then the network built and loaded.
    upgrade : callable, optional
        ``upgrade(path, payload) -> payload``: a file of an earlier layout made readable (with a
        warning), before it is checked.
    """

    format: str
    network: type
    keys: tuple[str, ...]
    describe: Callable[[Any], dict]
    check: Callable[[Mapping], tuple]
    build: Callable[[Path, Mapping, tuple], Any]
    upgrade: Callable[[Path, dict], dict] | None = None
