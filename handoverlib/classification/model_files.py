"""Trained models as files: the weights with their classes and preprocessing, read back safely.

:func:`save_model` writes plain data only (a state dict, lists, dicts, strings) with
``torch.save``, atomically; :func:`load_model` reads it with ``torch.load(weights_only=True)``, so
loading a model file runs no code from it, and checks every key and tensor against the schema
before it builds the network: a hostile or damaged file is a
:class:`~handoverlib.errors.WeightsError` naming the file and the key. A model file is also a
weights file for :func:`handoverlib.classification.weights.load_weights`.

One save and one load serve every learner: each declares its file's format, keys, checks and
network in a :class:`~handoverlib.classification.model_schema.ModelSpec` (:data:`SPECS`).
"""
from __future__ import annotations

import logging
import reprlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from handoverlib.classification import alexnet, compact, descriptors
from handoverlib.classification.constants import INPUT_SIZE
from handoverlib.classification.model_schema import (MAX_CLASSES, UNSAVED, ModelSpec, SchemaError, bad, is_int,
                                                     is_number, is_str_list)
from handoverlib.errors import WeightsError
from handoverlib.files import atomic_write

log = logging.getLogger(__name__)

SPECS: tuple[ModelSpec, ...] = (alexnet.MODEL_SPEC, compact.MODEL_SPEC, descriptors.MODEL_SPEC)
"""The model files this handoverlib reads and writes, one per learner."""

MODEL_FORMAT, COMPACT_FORMAT, DESCRIPTOR_FORMAT = (spec.format for spec in SPECS)
FORMATS = tuple(spec.format for spec in SPECS)
MAX_FC_SIZE = alexnet.MAX_FC_SIZE

_PLAIN = (str, int, float, bool, type(None))
_MAX_DEPTH = 32      # lists and dicts in the preprocessing nest no deeper (a file could nest past Python's recursion)


@dataclass(frozen=True)
class SavedModel:
    """A trained model and what is needed to use it (see :func:`save_model`).

    Attributes
    ----------
    model : torch.nn.Module
        The network (:class:`~handoverlib.classification.alexnet.AlexNet`, ``CompactNet`` or
        ``DescriptorNet``), in evaluation mode.
    classes : list of str
        Class name of every output, in output order.
    class_objects : dict
        Class name to the training objects of that class.
    preprocessing : dict
        How an input image is made (size, channel order, mean, depth normalisation, ...).
    """

    model: torch.nn.Module
    classes: list[str]
    class_objects: dict[str, list[str]]
    preprocessing: dict


def _name(prefix: str, key) -> str:
    """``prefix.key``, or ``prefix[<repr cut short>]`` for a key that is not a short printable string."""
    if isinstance(key, str) and len(key) <= 40 and key.isprintable():
        return f"{prefix}.{key}"
    return f"{prefix}[{reprlib.repr(key)}]"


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
    "size": (lambda v: is_int(v) and v == INPUT_SIZE, f"{INPUT_SIZE} (the network's input side)"),
    "mean_bgr": (lambda v: v is None or (isinstance(v, (list, tuple)) and len(v) == 3 and all(map(is_number, v))),
                 "null or a list of 3 finite numbers"),
    "channels": (lambda v: isinstance(v, str) or is_str_list(v), "a string or a list of strings"),
    "channel_order": (lambda v: isinstance(v, str), "a string"),
    "depth_normalisation": (lambda v: isinstance(v, str), "a string"),
    "prepared_images_mirrored": (lambda v: isinstance(v, bool), "true or false"),
    "augmentation_copies": (lambda v: is_int(v) and v >= 1, "an int >= 1"),
    "jpeg_quality": (lambda v: is_int(v) and 0 <= v <= 100, "an int from 0 (no JPEG round trip) to 100"),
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
        raise bad("preprocessing", "a mapping", preprocessing)
    for key, value in preprocessing.items():
        if not isinstance(key, (str, int)) or isinstance(key, bool):
            raise bad("preprocessing", "a mapping with string keys", key)
        if not _is_plain(value):
            raise bad(_name("preprocessing", key), "plain data: str, int, float, bool, None, lists and dicts "
                       f"(at most {_MAX_DEPTH} deep)", value)
        test, expected = PREPROCESSING_SCHEMA.get(key, (None, ""))
        if test is not None and not test(value):
            raise bad(_name("preprocessing", key), expected, value)
    return dict(preprocessing)


def _check_classes(classes, n_classes: int) -> list[str]:
    if not is_str_list(classes) or not classes:
        raise bad("classes", "a non-empty list of class names (strings)", classes)
    if len(classes) != n_classes:
        raise bad("classes", f"one name per output (n_classes is {n_classes})", list(classes))
    if len(set(classes)) != len(classes):
        raise bad("classes", "distinct names", list(classes))
    return list(classes)


def _check_class_objects(class_objects) -> dict[str, list[str]]:
    if not isinstance(class_objects, Mapping):
        raise bad("class_objects", "a mapping of class name to a list of object names", class_objects)
    for key, objects in class_objects.items():
        if not isinstance(key, str) or not is_str_list(objects):
            raise bad(_name("class_objects", key), "a list of object names (strings) under a class name", objects)
    return {k: list(v) for k, v in class_objects.items()}


def _check_keys(payload: dict, keys: tuple[str, ...]) -> None:
    missing = [k for k in keys if k not in payload]
    if missing:
        raise SchemaError(f"key {missing[0]!r} is missing (a model file has the keys {', '.join(keys)})")
    unknown = [k for k in payload if not isinstance(k, str) or k not in keys]
    if unknown:
        raise SchemaError(f"unknown key {reprlib.repr(unknown[0])} (a model file has the keys {', '.join(keys)})")


def _spec_of(model: torch.nn.Module) -> ModelSpec:
    for spec in SPECS:
        if isinstance(model, spec.network):
            return spec
    raise ValueError(f"no model file format for a {type(model).__name__} (formats: {', '.join(FORMATS)})")


def save_model(path: str | Path, model: torch.nn.Module, classes: Sequence[str], class_objects: Mapping[str, Sequence[str]],
               preprocessing: Mapping) -> Path:
    """Write a trained model as plain data (state dict, lists, dicts, strings), atomically.

    Parameters
    ----------
    path : path
        The file to write (``torch.save`` format).
    model : torch.nn.Module
        The network of one of the :data:`SPECS`; its architecture settings are stored beside the weights.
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
    except SchemaError as exc:
        raise ValueError(str(exc)) from None
    spec = _spec_of(model)
    state = {k: v.detach().cpu() for k, v in model.state_dict().items() if not k.endswith(UNSAVED)}
    payload = {"format": spec.format, "state_dict": state, "n_classes": model.n_classes, "classes": classes,
               "class_objects": class_objects, "preprocessing": preprocessing, **spec.describe(model)}
    with atomic_write(path) as file:
        torch.save(payload, file)
    return Path(path)


_ZIP_MAGIC = b"PK\x03\x04"        # torch.save's archive
_PICKLE_MAGIC = b"\x80"           # an old torch.save (a bare pickle, protocol 2 or later)


def _check_container(path: Path) -> None:
    """What the file is, told from its first bytes before PyTorch reads it, so that a file of the
    wrong kind is named as such rather than in PyTorch's words (a JSON file as ``weights_only``'s
    advice, a cut file as an "internal miniz error").

    Raises
    ------
    WeightsError
        An empty file, a JSON or text file (a ``settings.json`` or ``model.json`` given for the
        model), a zip archive cut short (its directory at the end missing), or not a model archive.
    """
    import zipfile

    try:
        with open(path, "rb") as file:
            head = file.read(64)
    except OSError as exc:
        raise WeightsError(f"{path}: cannot read the model file ({exc.strerror or exc})") from None
    fix = "give the model.pt that `handover train` wrote"
    if not head:
        raise WeightsError(f"{path}: an empty file, not a model; {fix}")
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text[:1] in (b"{", b"["):
        raise WeightsError(f"{path}: a JSON file, not a model (a settings.json or model.json?); {fix} "
                           "(--settings takes the settings.json)")
    if head.startswith(_ZIP_MAGIC):
        if not zipfile.is_zipfile(path):
            raise WeightsError(f"{path}: the model file is cut short or damaged (its archive has no directory at "
                               "the end: an interrupted copy or download?); copy it again whole, or train again")
        return
    if not head.startswith(_PICKLE_MAGIC):
        kind = "a text file" if all(32 <= b < 127 or b in (9, 10, 13) for b in head) else "an unknown format"
        raise WeightsError(f"{path}: {kind}, not a model file (a handoverlib model is a PyTorch archive); {fix}")


def _read_payload(path: Path) -> dict:
    """The file's contents, read with ``torch.load(weights_only=True)``: a dict tagged :data:`MODEL_FORMAT`."""
    if not path.exists():
        raise WeightsError(f"model file {path} does not exist")
    if not path.is_file():
        raise WeightsError(f"model file {path} is not a regular file")
    _check_container(path)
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
    spec = next(spec for spec in SPECS if spec.format == payload["format"])
    if spec.upgrade is not None:
        payload = spec.upgrade(path, payload)
    values, (classes, class_objects, preprocessing) = _checked(path, payload, spec.keys, spec.check)
    model = spec.build(path, payload, values)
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
    except SchemaError as exc:
        raise WeightsError(f"{path}: {exc}") from None


__all__ = ["COMPACT_FORMAT", "DESCRIPTOR_FORMAT", "FORMATS", "MAX_CLASSES", "MAX_FC_SIZE", "MODEL_FORMAT",
           "PREPROCESSING_SCHEMA", "SPECS", "SavedModel", "check_preprocessing", "load_model", "save_model"]
