"""Trained models as files: the weights with their classes and preprocessing, read back safely.

:func:`save_model` writes plain data only (a state dict, lists, dicts, strings) with
``torch.save``, atomically; :func:`load_model` reads it with ``torch.load(weights_only=True)``, so
loading a model file runs no code from it. A model file is also a weights file for
:func:`handoverlib.classification.weights.load_weights`.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from handoverlib.classification.alexnet import AlexNet
from handoverlib.errors import WeightsError

MODEL_FORMAT = "handoverlib.classification.alexnet/1"
"""The ``format`` tag of a model file (kept as written by earlier versions)."""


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


def _is_plain(value) -> bool:
    if isinstance(value, _PLAIN):
        return True
    if isinstance(value, (list, tuple)):
        return all(_is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, (str, int)) and _is_plain(v) for k, v in value.items())
    return False


def save_model(path: str | Path, model: AlexNet, classes: Sequence[str], class_objects: Mapping[str, Sequence[str]],
               preprocessing: Mapping) -> Path:
    """Write a trained model as plain data (state dict, lists, dicts, strings), atomically.

    Parameters
    ----------
    path : path
        The file to write (``torch.save`` format).
    model : AlexNet
        The network; its architecture settings are stored beside the weights.
    classes : sequence of str
        Class name of every output, in output order.
    class_objects : mapping
        Class name to the training objects of that class.
    preprocessing : mapping
        Plain data describing the input (mean, channel order, size, depth normalisation, ...).

    Returns
    -------
    Path
        ``path``.
    """
    classes = [str(c) for c in classes]
    if len(classes) != model.n_classes:
        raise ValueError(f"{len(classes)} class names for a model with {model.n_classes} outputs")
    class_objects = {str(k): [str(o) for o in v] for k, v in class_objects.items()}
    preprocessing = dict(preprocessing)
    if not _is_plain(preprocessing):
        raise ValueError("preprocessing must hold only str, int, float, bool, None, lists and dicts")
    payload = {
        "format": MODEL_FORMAT, "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "n_classes": model.n_classes, "fc_sizes": list(model.fc_sizes), "fc8_activation": model.fc8_activation,
        "dropout": float(model.drop6.p), "classes": classes, "class_objects": class_objects,
        "preprocessing": preprocessing,
    }
    atomic_torch_save(payload, path)
    return Path(path)


def load_model(path: str | Path) -> SavedModel:
    """Read a :func:`save_model` file with ``torch.load(weights_only=True)``.

    Raises
    ------
    WeightsError
        A missing, unsafe or foreign file.
    """
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise WeightsError(f"{path}: cannot load the model file safely ({exc})") from exc
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise WeightsError(f"{path}: not a handoverlib model file (format {MODEL_FORMAT})")
    model = AlexNet(payload["n_classes"], payload["dropout"], fc_sizes=tuple(payload["fc_sizes"]),
                    fc8_activation=payload["fc8_activation"], seed=0)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise WeightsError(f"{path}: weights do not fit the stored architecture ({exc})") from exc
    model.pretrained, model.weights_source = True, str(path)
    model.eval()
    return SavedModel(model, list(payload["classes"]), dict(payload["class_objects"]), dict(payload["preprocessing"]))


__all__ = ["MODEL_FORMAT", "SavedModel", "atomic_torch_save", "load_model", "save_model"]
