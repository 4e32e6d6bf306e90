"""Pretrained AlexNet weight files: ``bvlc_alexnet.npy`` (read safely) and torch state dicts.

Nothing is downloaded: :func:`load_weights` reads a local file into an
:class:`~handoverlib.classification.alexnet.AlexNet`. Two formats are recognised by their first
bytes:

* ``bvlc_alexnet.npy`` of the guerzhoy/kratzert TensorFlow port, a pickled dict
  ``layer -> [weights, biases]`` saved with ``np.save``. :func:`read_npy_weights` reads it with a
  restricted unpickler that admits only numpy's array-rebuilding helpers, so a file naming any
  other global is refused without running anything. TF's layouts are transposed to PyTorch's.
* a torch state dict (or a :func:`handoverlib.classification.model_files.save_model` file), read
  with ``torch.load(weights_only=True)``.
"""
from __future__ import annotations

import importlib
import logging
import pickle
from pathlib import Path

import numpy as np
import torch

from handoverlib.classification.constants import CONV_LAYERS, FEATURES, LAYERS
from handoverlib.errors import WeightsError


log = logging.getLogger(__name__)

_NPY_MAGIC = b"\x93NUMPY"
_ZIP_MAGIC = b"PK\x03\x04"


class _RestrictedUnpickler(pickle.Unpickler):
    """Admits only what a dict of numpy arrays needs; any other global is refused unexecuted.

    The allowed globals rebuild arrays and dtypes (``numpy.core.multiarray._reconstruct``,
    ``numpy.ndarray``, ``numpy.dtype``, ``scalar``) or bytes (``_codecs.encode``); none of them
    runs code named by the file."""

    ALLOWED = {
        ("numpy", "ndarray"), ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
        ("builtins", "dict"), ("builtins", "list"), ("__builtin__", "dict"), ("__builtin__", "list"),
        ("_codecs", "encode"),      # how Python 3 writes bytes (array buffers) in protocol-2 pickles; data only
    }

    def find_class(self, module: str, name: str):
        if (module, name) not in self.ALLOWED:
            raise WeightsError(f"refusing to load global {module}.{name} from a weights file "
                               "(only numpy arrays, dicts and lists are allowed)")
        if module == "numpy.core.multiarray" and hasattr(np, "_core"):
            module = "numpy._core.multiarray"          # numpy 1 pickles under numpy 2, without the shim's warning
        if module in ("builtins", "__builtin__"):
            return {"dict": dict, "list": list}[name]
        if module == "_codecs":
            import codecs
            return codecs.encode
        return getattr(importlib.import_module(module), name)

    def persistent_load(self, pid):
        raise WeightsError("refusing a persistent id in a weights file")


def read_npy_weights(path: str | Path) -> dict[str, list[np.ndarray]]:
    """The layer dict of a ``bvlc_alexnet.npy`` file, read with a restricted unpickler.

    Parameters
    ----------
    path : path
        An ``.npy`` file holding a 0-d object array with a dict (``np.save(path, dict,
        allow_pickle=True)``), as the guerzhoy/kratzert TF port of ``bvlc_alexnet`` ships it. Python 2
        pickles are read with ``encoding="latin1"``; bytes keys are decoded.

    Returns
    -------
    dict
        Layer name to ``[weights, biases]``.

    Raises
    ------
    WeightsError
        Not an ``.npy`` file, not a dict, or a pickle naming any global other than numpy's array
        reconstruction helpers (nothing in such a file is executed).
    """
    path = Path(path)
    try:
        with path.open("rb") as fp:
            if fp.read(6) != _NPY_MAGIC:
                raise WeightsError(f"{path}: not a .npy file")
            fp.seek(0)
            version = np.lib.format.read_magic(fp)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read_header(fp)
            if dtype.hasobject:
                payload = _RestrictedUnpickler(fp, encoding="latin1").load()
            else:
                raise WeightsError(f"{path}: a plain {dtype} array of shape {shape}, expected a dict of layers")
    except WeightsError:
        raise
    except (OSError, ValueError, EOFError, pickle.UnpicklingError, TypeError, AttributeError) as exc:
        raise WeightsError(f"{path}: cannot read weights ({exc})") from exc
    if isinstance(payload, np.ndarray) and payload.dtype.hasobject and payload.shape == ():
        payload = payload.item()
    if not isinstance(payload, dict):
        raise WeightsError(f"{path}: expected a dict of layers, found {type(payload).__name__}")
    layers = {}
    for key, value in payload.items():
        name = key.decode("latin1") if isinstance(key, bytes) else str(key)
        if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(isinstance(v, np.ndarray) for v in value):
            raise WeightsError(f"{path}: layer {name!r} must be [weights, biases] arrays")
        layers[name] = [value[0], value[1]]
    return layers


def _npy_to_torch(name: str, weights: np.ndarray, layout: str) -> np.ndarray:
    """One layer's weights from the file's layout to PyTorch's (out, in, kh, kw) / (out, in)."""
    if layout == "caffe":
        return weights
    if name in CONV_LAYERS:                               # TF: (kh, kw, in/groups, out)
        return weights.transpose(3, 2, 0, 1) if weights.ndim == 4 else weights
    if weights.ndim != 2:
        return weights
    if name == "fc6" and weights.shape[0] == FEATURES:    # TF flattens pool5 as (h, w, c), torch as (c, h, w)
        return weights.reshape(6, 6, 256, -1).transpose(3, 2, 0, 1).reshape(weights.shape[1], FEATURES)
    return weights.T


def load_weights(model: torch.nn.Module, path: str | Path, *, layout: str = "tf") -> list[str]:
    """Load pretrained weights from a local file into ``model`` (nothing is downloaded).

    Parameters
    ----------
    model : AlexNet
        Changed in place; ``model.pretrained`` becomes True.
    path : path
        Either

        * a ``bvlc_alexnet.npy`` (the guerzhoy/kratzert TF port: a pickled dict
          ``layer -> [weights, biases]`` saved with ``np.save``), read with a restricted unpickler
          (:func:`read_npy_weights`). With ``layout="tf"`` (that file) conv weights are
          (kh, kw, in/groups, out), fc weights (in, out) and fc6's rows follow TF's (h, w, c)
          flattening of pool5; they are transposed (and fc6 reordered) to PyTorch's layout. With
          ``layout="caffe"`` the arrays already are (out, in/groups, kh, kw) and (out, in). A
          ``head`` entry in such a file is ignored: the head is a new layer.
        * a torch state dict (or a :func:`handoverlib.classification.model_files.save_model` file), read with
          ``torch.load(weights_only=True)``; the head is loaded from it when present.
    layout : {"tf", "caffe"}
        Array layout of an ``.npy`` file.

    Returns
    -------
    list of str
        The layers that were loaded.

    Raises
    ------
    WeightsError
        An unreadable or unsafe file, an unknown layer name, or an array whose shape does not fit
        (the message names the layer and both shapes).
    """
    if layout not in ("tf", "caffe"):
        raise ValueError(f"layout must be 'tf' or 'caffe', got {layout!r}")
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"weights file {path} does not exist")
    with path.open("rb") as fp:
        magic = fp.read(6)
    if magic == _NPY_MAGIC:
        state = _npy_state(model, read_npy_weights(path), layout, path)
    elif magic[:4] == _ZIP_MAGIC or magic[:1] == b"\x80":
        state = _torch_state(path)
    else:
        raise WeightsError(f"{path}: neither a .npy weights dict nor a torch state dict")
    loaded = _assign(model, state, path)
    model.pretrained = True
    model.weights_source = str(path)
    log.info("loaded %s from %s", ", ".join(loaded), path)
    return loaded


def _npy_state(model: torch.nn.Module, layers: dict[str, list[np.ndarray]], layout: str, path: Path) -> dict[str, torch.Tensor]:
    state = {}
    for name, (weights, biases) in layers.items():
        if name == "head":
            log.warning("%s: ignoring the 'head' entry (the head is a new layer, never loaded from .npy)", path)
            continue
        if name not in LAYERS:
            raise WeightsError(f"{path}: unknown layer {name!r}; the network's layers are {', '.join(LAYERS)}")
        for array, part in ((weights, "weights"), (biases, "biases")):
            if array.dtype.kind not in "fiu":
                raise WeightsError(f"{path}: layer {name!r} {part} are {array.dtype} values, not numbers")
        try:
            weights = _npy_to_torch(name, weights, layout)
        except ValueError as exc:
            raise WeightsError(f"{path}: layer {name!r} weights of shape {weights.shape} do not fit ({exc})") from exc
        state[f"{name}.weight"] = torch.from_numpy(np.ascontiguousarray(weights, dtype=np.float32))
        state[f"{name}.bias"] = torch.from_numpy(np.ascontiguousarray(biases, dtype=np.float32))
    return state


def _torch_state(path: Path) -> dict[str, torch.Tensor]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types; all mean "not loadable safely"
        raise WeightsError(f"{path}: cannot load as a torch state dict safely ({exc})") from exc
    if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
        state = state["state_dict"]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise WeightsError(f"{path}: expected a state dict of tensors")
    return state


def state_dict_shapes(n_classes: int, fc_sizes: tuple[int, int, int]) -> dict[str, tuple[int, ...]]:
    """The state dict shapes of ``AlexNet(n_classes, fc_sizes=fc_sizes)``, computed without building it.

    Lets a file's tensors be checked against the network its metadata describes before that
    network is allocated (``tests/test_model_files_hostile.py`` checks them against a real one).
    """
    f6, f7, f8 = fc_sizes
    weights = {"conv1": (96, 3, 11, 11), "conv2": (256, 48, 5, 5), "conv3": (384, 256, 3, 3),
               "conv4": (384, 192, 3, 3), "conv5": (256, 192, 3, 3), "fc6": (f6, FEATURES), "fc7": (f7, f6),
               "fc8": (f8, f7), "head": (n_classes, f8)}
    shapes = {}
    for name in LAYERS:
        shapes[f"{name}.weight"], shapes[f"{name}.bias"] = weights[name], weights[name][:1]
    return shapes


def check_state_dict(state, expected: dict[str, tuple[int, ...]], path: Path, *, complete: bool) -> None:
    """Refuse a state dict that does not fit a network, naming the parameter (nothing is copied).

    Parameters
    ----------
    state : object
        What the file holds in place of a state dict.
    expected : dict
        Parameter name to shape of the network (:func:`state_dict_shapes`).
    path : Path
        The file, for the messages.
    complete : bool
        Every parameter of ``expected`` must be in ``state`` (a model file); otherwise layers
        missing from the file keep their initialisation (a pretrained weights file).

    Raises
    ------
    WeightsError
        Not a mapping; a key that is not a parameter of the network; a value that is not a dense
        floating-point tensor of the expected shape with finite values; a missing parameter
        (with ``complete``).
    """
    if not isinstance(state, dict):
        raise WeightsError(f"{path}: expected a state dict of tensors, found {type(state).__name__}")
    for key, value in state.items():
        if not isinstance(key, str) or key not in expected:
            layer = key.split(".")[0] if isinstance(key, str) else key
            raise WeightsError(f"{path}: unknown layer {layer!r} (parameter {key!r}); "
                               f"the network's layers are {', '.join(LAYERS)}")
        _check_tensor(key, value, expected[key], path)
    missing = [key for key in expected if key not in state]
    if complete and missing:
        raise WeightsError(f"{path}: the state dict lacks {', '.join(map(repr, missing))}")


def _check_tensor(key: str, value, shape: tuple[int, ...], path: Path) -> None:
    layer = key.split(".")[0]
    if not isinstance(value, torch.Tensor) or value.layout != torch.strided or value.is_meta:
        kind = f"a {value.layout} tensor" if isinstance(value, torch.Tensor) else type(value).__name__
        raise WeightsError(f"{path}: layer {layer!r} parameter {key!r} is {kind}, not a dense tensor")
    if tuple(value.shape) != tuple(shape):
        raise WeightsError(f"{path}: layer {layer!r} parameter {key!r} has shape "
                           f"{tuple(value.shape)} in the file, the network expects {tuple(shape)}")
    if not value.is_floating_point():
        raise WeightsError(f"{path}: layer {layer!r} parameter {key!r} holds {value.dtype}, not floating-point values")
    if not bool(torch.isfinite(value).all()):
        raise WeightsError(f"{path}: layer {layer!r} parameter {key!r} holds NaN or infinite values")


def _assign(model: torch.nn.Module, state: dict[str, torch.Tensor], path: Path) -> list[str]:
    own = model.state_dict()
    check_state_dict(state, {k: tuple(v.shape) for k, v in own.items()}, path, complete=False)
    with torch.no_grad():
        for key, value in state.items():
            own[key].copy_(value.to(own[key].dtype))
    loaded = sorted({k.split(".")[0] for k in state}, key=LAYERS.index)
    missing = [name for name in LAYERS if name not in loaded]
    if missing:
        log.info("%s: layers not in the file keep their initialisation: %s", path, ", ".join(missing))
    return loaded


__all__ = ["check_state_dict", "load_weights", "read_npy_weights", "state_dict_shapes"]
