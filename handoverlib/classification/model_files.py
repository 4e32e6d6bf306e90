"""Trained models as files: the weights with their classes and preprocessing, read back safely.

:func:`save_model` writes plain data only (a state dict, lists, dicts, strings) with
``torch.save``, atomically; :func:`load_model` reads it with ``torch.load(weights_only=True)``, so
loading a model file runs no code from it, and checks every key and tensor against the schema
before it builds the network: a hostile or damaged file is a
:class:`~handoverlib.errors.WeightsError` naming the file and the key. A model file is also a
weights file for :func:`handoverlib.classification.weights.load_weights`.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import reprlib
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from handoverlib.classification.alexnet import INPUT_SIZE, AlexNet
from handoverlib.classification.compact import MAX_INPUT_SIZE, MAX_WIDTH, CompactNet
from handoverlib.classification.compact import state_dict_shapes as compact_shapes
from handoverlib.classification.descriptors import DESCRIPTOR_VERSION, DESCRIPTORS, DescriptorNet
from handoverlib.classification.weights import check_state_dict, state_dict_shapes
from handoverlib.errors import WeightsError

log = logging.getLogger(__name__)

MODEL_FORMAT = "handoverlib.classification.alexnet/1"
"""The ``format`` tag of an AlexNet model file (kept as written by earlier versions)."""

COMPACT_FORMAT = "handoverlib.classification.compact/1"
"""The ``format`` tag of a :class:`~handoverlib.classification.compact.CompactNet` model file."""

DESCRIPTOR_FORMAT = "handoverlib.classification.descriptors/1"
"""The ``format`` tag of a :class:`~handoverlib.classification.descriptors.DescriptorNet` model file."""


def atomic_torch_save(obj, path: str | Path) -> Path:
    """``torch.save(obj, path)`` through a temporary file in the same folder: a reader never sees
    half a file, an interrupted write leaves the old one (the folder is made when missing)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


@dataclass(frozen=True)
class SavedModel:
    """A trained model and what is needed to use it (see :func:`save_model`).

    Attributes
    ----------
    model : AlexNet
        The network, in evaluation mode.
    classes : list of str
        Class name of every output, in output order.
    class_objects : dict
        Class name to the training objects of that class.
    preprocessing : dict
        How an input image is made (size, channel order, mean, depth normalisation, ...).
    """

    model: AlexNet
    classes: list[str]
    class_objects: dict[str, list[str]]
    preprocessing: dict


_PLAIN = (str, int, float, bool, type(None))
_MAX_DEPTH = 32      # lists and dicts in the preprocessing nest no deeper (a file could nest past Python's recursion)

MAX_CLASSES = 10_000
"""The most outputs a model file's head may have."""

MAX_FC_SIZE = 16_384
"""The widest fc6, fc7 or fc8 a model file may describe (four times AlexNet's 4096)."""

_ACTIVATIONS = ("relu", "softmax", "none")
_KEYS = ("format", "state_dict", "n_classes", "fc_sizes", "fc8_activation", "dropout", "classes", "class_objects",
         "preprocessing")
_COMPACT_KEYS = ("format", "state_dict", "n_classes", "widths", "input_size", "dropout", "classes", "class_objects",
                 "preprocessing")
_DESCRIPTOR_KEYS = ("format", "state_dict", "n_classes", "descriptors", "descriptor_version", "classes",
                    "class_objects", "preprocessing")
_UNSAVED = "num_batches_tracked"      # batch-norm step counters: not needed to predict, not float


class _Bad(ValueError):
    """A value of a model file outside its schema (the message names the key)."""


def _bad(key: str, expected: str, value) -> _Bad:
    """``<key> must be <expected>, not <type> <value>``."""
    return _Bad(f"{key} must be {expected}, not {_shown(value)}")


def _name(prefix: str, key) -> str:
    """``prefix.key``, or ``prefix[<repr cut short>]`` for a key that is not a short printable string."""
    if isinstance(key, str) and len(key) <= 40 and key.isprintable():
        return f"{prefix}.{key}"
    return f"{prefix}[{reprlib.repr(key)}]"


def _shown(value) -> str:
    """A value in a message: its type and a repr cut short (a file may hold huge strings)."""
    return f"{type(value).__name__} {reprlib.repr(value)}"


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    """An int or a finite float (not a bool)."""
    return _is_int(value) or (isinstance(value, float) and math.isfinite(value))


def _is_str_list(value) -> bool:
    return isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)


def _is_plain(value, depth: int = 0) -> bool:
    if depth > _MAX_DEPTH:
        return False
    if isinstance(value, _PLAIN):
        return True
    if isinstance(value, (list, tuple)):
        return all(_is_plain(v, depth + 1) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, (str, int)) and _is_plain(v, depth + 1) for k, v in value.items())
    return False


#: The preprocessing keys read back, each with its test and what it must be; other plain keys are kept.
PREPROCESSING_SCHEMA = {
    "size": (lambda v: _is_int(v) and v == INPUT_SIZE, f"{INPUT_SIZE} (the network's input side)"),
    "mean_bgr": (lambda v: v is None or (isinstance(v, (list, tuple)) and len(v) == 3 and all(map(_is_number, v))),
                 "null or a list of 3 finite numbers"),
    "channels": (lambda v: isinstance(v, str) or _is_str_list(v), "a string or a list of strings"),
    "channel_order": (lambda v: isinstance(v, str), "a string"),
    "depth_normalisation": (lambda v: isinstance(v, str), "a string"),
    "prepared_images_mirrored": (lambda v: isinstance(v, bool), "true or false"),
    "augmentation_copies": (lambda v: _is_int(v) and v >= 1, "an int >= 1"),
    "jpeg_quality": (lambda v: _is_int(v) and 0 <= v <= 100, "an int from 0 (no JPEG round trip) to 100"),
}
PREPROCESSING_SCHEMA["mean"] = PREPROCESSING_SCHEMA["mean_bgr"]


def check_preprocessing(preprocessing) -> dict:
    """The preprocessing of a model file checked against :data:`PREPROCESSING_SCHEMA` (a copy).

    Raises
    ------
    ValueError
        Not a mapping of plain data (str, int, float, bool, None, lists and dicts), or a known key
        of the wrong type or value; the message names the key.
    """
    if not isinstance(preprocessing, Mapping):
        raise _bad("preprocessing", "a mapping", preprocessing)
    for key, value in preprocessing.items():
        if not isinstance(key, (str, int)) or isinstance(key, bool):
            raise _bad("preprocessing", "a mapping with string keys", key)
        if not _is_plain(value):
            raise _bad(_name("preprocessing", key), "plain data: str, int, float, bool, None, lists and dicts "
                       f"(at most {_MAX_DEPTH} deep)", value)
        test, expected = PREPROCESSING_SCHEMA.get(key, (None, ""))
        if test is not None and not test(value):
            raise _bad(_name("preprocessing", key), expected, value)
    return dict(preprocessing)


def _check_classes(classes, n_classes: int) -> list[str]:
    if not _is_str_list(classes) or not classes:
        raise _bad("classes", "a non-empty list of class names (strings)", classes)
    if len(classes) != n_classes:
        raise _bad("classes", f"one name per output (n_classes is {n_classes})", list(classes))
    if len(set(classes)) != len(classes):
        raise _bad("classes", "distinct names", list(classes))
    return list(classes)


def _check_class_objects(class_objects) -> dict[str, list[str]]:
    if not isinstance(class_objects, Mapping):
        raise _bad("class_objects", "a mapping of class name to a list of object names", class_objects)
    for key, objects in class_objects.items():
        if not isinstance(key, str) or not _is_str_list(objects):
            raise _bad(_name("class_objects", key), "a list of object names (strings) under a class name", objects)
    return {k: list(v) for k, v in class_objects.items()}


def _check_architecture(payload: dict) -> tuple[int, tuple[int, int, int], str, float]:
    """``n_classes``, ``fc_sizes``, ``fc8_activation`` and ``dropout``, each typed and bounded."""
    n_classes, fc_sizes = payload["n_classes"], payload["fc_sizes"]
    if not _is_int(n_classes) or not 1 <= n_classes <= MAX_CLASSES:
        raise _bad("n_classes", f"an int from 1 to {MAX_CLASSES}", n_classes)
    if (not isinstance(fc_sizes, (list, tuple)) or len(fc_sizes) != 3
            or not all(_is_int(s) and 1 <= s <= MAX_FC_SIZE for s in fc_sizes)):
        raise _bad("fc_sizes", f"a list of 3 ints from 1 to {MAX_FC_SIZE} (fc6, fc7, fc8)", fc_sizes)
    if not isinstance(payload["fc8_activation"], str) or payload["fc8_activation"] not in _ACTIVATIONS:
        raise _bad("fc8_activation", "one of " + ", ".join(map(repr, _ACTIVATIONS)), payload["fc8_activation"])
    dropout = payload["dropout"]
    if not _is_number(dropout) or not 0 <= dropout <= 1:
        raise _bad("dropout", "a number from 0 to 1", dropout)
    return n_classes, tuple(fc_sizes), payload["fc8_activation"], float(dropout)


def _check_compact_architecture(payload: dict) -> tuple[int, tuple[int, ...], int, float]:
    """``n_classes``, ``widths``, ``input_size`` and ``dropout`` of a compact model file, typed and bounded."""
    n_classes, widths, size, dropout = (payload[k] for k in ("n_classes", "widths", "input_size", "dropout"))
    if not _is_int(n_classes) or not 1 <= n_classes <= MAX_CLASSES:
        raise _bad("n_classes", f"an int from 1 to {MAX_CLASSES}", n_classes)
    if (not isinstance(widths, (list, tuple)) or not 1 <= len(widths) <= 8
            or not all(_is_int(w) and 1 <= w <= MAX_WIDTH for w in widths)):
        raise _bad("widths", f"a list of 1 to 8 ints from 1 to {MAX_WIDTH}", widths)
    if not _is_int(size) or not 16 <= size <= MAX_INPUT_SIZE:
        raise _bad("input_size", f"an int from 16 to {MAX_INPUT_SIZE}", size)
    if not _is_number(dropout) or not 0 <= dropout <= 1:
        raise _bad("dropout", "a number from 0 to 1", dropout)
    return n_classes, tuple(widths), size, float(dropout)


def _check_keys(payload: dict, keys: tuple[str, ...] = _KEYS) -> None:
    missing = [k for k in keys if k not in payload]
    if missing:
        raise _Bad(f"key {missing[0]!r} is missing (a model file has the keys {', '.join(keys)})")
    unknown = [k for k in payload if not isinstance(k, str) or k not in keys]
    if unknown:
        raise _Bad(f"unknown key {reprlib.repr(unknown[0])} (a model file has the keys {', '.join(keys)})")


def save_model(path: str | Path, model: AlexNet | CompactNet, classes: Sequence[str], class_objects: Mapping[str, Sequence[str]],
               preprocessing: Mapping) -> Path:
    """Write a trained model as plain data (state dict, lists, dicts, strings), atomically.

    Parameters
    ----------
    path : path
        The file to write (``torch.save`` format).
    model : AlexNet or CompactNet
        The network; its architecture settings are stored beside the weights.
    classes : sequence of str
        Class name of every output, in output order (distinct).
    class_objects : mapping
        Class name to the training objects of that class.
    preprocessing : mapping
        Plain data describing the input (mean, channel order, size, depth normalisation, ...); the
        keys :func:`load_model` reads back are checked (:data:`PREPROCESSING_SCHEMA`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        What :func:`load_model` would refuse: class names that are not one per output or not
        distinct, or preprocessing that is not plain data or of the wrong type.
    """
    classes = [str(c) for c in classes]
    if len(classes) != model.n_classes:
        raise ValueError(f"{len(classes)} class names for a model with {model.n_classes} outputs")
    class_objects = {str(k): [str(o) for o in v] for k, v in class_objects.items()}
    try:
        classes = _check_classes(classes, model.n_classes)
        preprocessing = check_preprocessing(dict(preprocessing))
    except _Bad as exc:
        raise ValueError(str(exc)) from None
    state = {k: v.detach().cpu() for k, v in model.state_dict().items() if not k.endswith(_UNSAVED)}
    common = {"state_dict": state, "n_classes": model.n_classes, "classes": classes, "class_objects": class_objects,
              "preprocessing": preprocessing}
    if isinstance(model, DescriptorNet):
        payload = {"format": DESCRIPTOR_FORMAT, **common, "descriptors": list(DESCRIPTORS),
                   "descriptor_version": DESCRIPTOR_VERSION}
    elif isinstance(model, CompactNet):
        payload = {"format": COMPACT_FORMAT, **common, "widths": list(model.widths), "input_size": model.input_size,
                   "dropout": float(model.drop.p)}
    else:
        payload = {"format": MODEL_FORMAT, **common, "fc_sizes": list(model.fc_sizes),
                   "fc8_activation": model.fc8_activation, "dropout": float(model.drop6.p)}
    atomic_torch_save(payload, path)
    return Path(path)


def _read_payload(path: Path) -> dict:
    """The file's contents, read with ``torch.load(weights_only=True)``: a dict tagged :data:`MODEL_FORMAT`."""
    if not path.exists():
        raise WeightsError(f"model file {path} does not exist")
    if not path.is_file():
        raise WeightsError(f"model file {path} is not a regular file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types; all mean "not loadable safely"
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WeightsError(f"{path}: cannot load the model file safely ({reason[:200]})") from exc
    if (not isinstance(payload, dict) or not isinstance(payload.get("format"), str)
            or payload["format"] not in FORMATS):
        raise WeightsError(f"{path}: not a handoverlib model file (format {', '.join(FORMATS)})")
    return payload


def load_model(path: str | Path) -> SavedModel:
    """Read a :func:`save_model` file with ``torch.load(weights_only=True)``, checked before use.

    Every key is checked against the schema before any tensor is built: the metadata's types and
    ranges (``n_classes`` an int from 1 to :data:`MAX_CLASSES` equal to the number of
    ``classes``, ``fc_sizes`` three ints from 1 to :data:`MAX_FC_SIZE`, the preprocessing of
    :data:`PREPROCESSING_SCHEMA`, ...), then every state dict tensor's name, shape, dtype and
    values against the network the metadata describes
    (:func:`~handoverlib.classification.weights.state_dict_shapes`). Only then is the network built.

    Raises
    ------
    WeightsError
        A missing, unsafe or foreign file, or one outside the schema; the message names the file
        and the key.
    """
    path = Path(path)
    payload = _read_payload(path)
    if payload["format"] == COMPACT_FORMAT:
        return _load_compact(path, payload)
    if payload["format"] == DESCRIPTOR_FORMAT:
        return _load_descriptors(path, payload)
    (n_classes, fc_sizes, fc8_activation, dropout), (classes, class_objects, preprocessing) = _checked(
        path, payload, _KEYS, _check_architecture)
    check_state_dict(payload["state_dict"], state_dict_shapes(n_classes, fc_sizes), path, complete=True)
    model = AlexNet(n_classes, dropout, fc_sizes=fc_sizes, fc8_activation=fc8_activation, seed=0)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise WeightsError(f"{path}: weights do not fit the stored architecture ({exc})") from exc
    model.pretrained, model.weights_source = True, str(path)
    model.eval()
    return SavedModel(model, classes, class_objects, preprocessing)


def _checked(path: Path, payload: dict, keys: tuple[str, ...], architecture) -> tuple[tuple, tuple]:
    """The architecture values (``architecture(payload)``, its first one ``n_classes``) and the
    classes, class objects and preprocessing of a model file, each checked; a WeightsError naming
    the file and the key otherwise."""
    try:
        _check_keys(payload, keys)
        values = architecture(payload)
        return values, (_check_classes(payload["classes"], values[0]), _check_class_objects(payload["class_objects"]),
                        check_preprocessing(payload["preprocessing"]))
    except _Bad as exc:
        raise WeightsError(f"{path}: {exc}") from None


def _check_descriptor_architecture(payload: dict) -> tuple[int]:
    """``n_classes`` of a descriptor model file; its descriptors must be this version's."""
    n_classes = payload["n_classes"]
    if not _is_int(n_classes) or not 1 <= n_classes <= MAX_CLASSES:
        raise _bad("n_classes", f"an int from 1 to {MAX_CLASSES}", n_classes)
    if not _is_int(payload["descriptor_version"]) or payload["descriptor_version"] != DESCRIPTOR_VERSION:
        raise _bad("descriptor_version", f"{DESCRIPTOR_VERSION}, the way this handoverlib computes the descriptors "
                   "and lays out the model on them (retrain the model: `handover train`)", payload["descriptor_version"])
    if payload["descriptors"] != list(DESCRIPTORS):
        raise _bad("descriptors", f"this version's list {list(DESCRIPTORS)} (retrain the model: `handover train`)",
                   payload["descriptors"])
    return (n_classes,)


def _load_descriptors(path: Path, payload: dict) -> SavedModel:
    """:func:`load_model` for a descriptor model's file: its descriptors must be this version's."""
    if "descriptor_version" not in payload:
        log.warning("%s records no descriptor_version: it may have been trained on descriptors computed "
                    "differently (the version is recorded since version 2); retrain it if its predictions look wrong",
                    path)
        payload = {**payload, "descriptor_version": DESCRIPTOR_VERSION}
    (n_classes,), (classes, class_objects, preprocessing) = _checked(path, payload, _DESCRIPTOR_KEYS,
                                                                     _check_descriptor_architecture)
    model = DescriptorNet(n_classes, seed=None)
    check_state_dict(payload["state_dict"], {k: tuple(v.shape) for k, v in model.state_dict().items()}, path,
                     complete=True)
    model.load_state_dict(payload["state_dict"])
    model.eval()
    return SavedModel(model, classes, class_objects, preprocessing)


def _load_compact(path: Path, payload: dict) -> SavedModel:
    """:func:`load_model` for a compact network's file: the same checks, its own architecture keys."""
    (n_classes, widths, size, dropout), (classes, class_objects, preprocessing) = _checked(
        path, payload, _COMPACT_KEYS, _check_compact_architecture)
    expected = {k: v for k, v in compact_shapes(n_classes, widths).items() if not k.endswith(_UNSAVED)}
    check_state_dict(payload["state_dict"], expected, path, complete=True)
    model = CompactNet(n_classes, dropout, widths=widths, input_size=size, seed=None)
    missing, _ = model.load_state_dict(payload["state_dict"], strict=False)
    if any(not k.endswith(_UNSAVED) for k in missing):
        raise WeightsError(f"{path}: weights do not fit the stored architecture (missing {missing[:3]})")
    model.eval()
    return SavedModel(model, classes, class_objects, preprocessing)


FORMATS = (MODEL_FORMAT, COMPACT_FORMAT, DESCRIPTOR_FORMAT)

__all__ = ["COMPACT_FORMAT", "DESCRIPTOR_FORMAT", "FORMATS", "MAX_CLASSES", "MAX_FC_SIZE", "MODEL_FORMAT",
           "PREPROCESSING_SCHEMA", "SavedModel", "atomic_torch_save", "check_preprocessing", "load_model", "save_model"]
