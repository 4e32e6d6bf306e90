"""Hostile model files and devices: every bad ``predict --model`` file and ``device: cuda`` without a
GPU is a named error (WeightsError / ProfileError) naming the file and the key, raised before any
network is built or any work is done."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from handoverlib.classification import alexnet
from handoverlib.classification.alexnet import AlexNet
from handoverlib.classification.devices import resolve_device
from handoverlib.classification.experiments import ClassificationConfig
from handoverlib.classification.final import preprocessing_settings
from handoverlib.classification.inference import predict_proba
from handoverlib.classification.model_files import load_model, save_model
from handoverlib.classification.weights import state_dict_shapes
from handoverlib.errors import ProfileError, WeightsError
from handoverlib.workflow.profiles import load_profile
from handoverlib.workflow.workspace import Workspace

pytestmark = pytest.mark.usefixtures("one_torch_thread")

FC_SIZES = (32, 16, 8)
CLASSES = ["A", "B"]
CLASS_OBJECTS = {"A": ["hammer", "knife"], "B": ["cup"]}
DROP = object()
"""A change that removes the key."""


def nested(depth: int) -> list:
    """``[[...[1]...]]``, ``depth`` lists deep."""
    value = [1]
    for _ in range(depth - 1):
        value = [value]
    return value


def tiny() -> AlexNet:
    """The real conv part with narrow fc layers (a model file of 15 MB, saved in a fraction of a second)."""
    return AlexNet(len(CLASSES), fc_sizes=FC_SIZES, seed=1)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A model file genuinely written by :func:`save_model`, with the preprocessing training writes."""
    path = tmp_path_factory.mktemp("model") / "model.pt"
    return save_model(path, tiny(), CLASSES, CLASS_OBJECTS, preprocessing_settings(ClassificationConfig()))


@pytest.fixture(scope="module")
def payload(good) -> dict:
    """The good file's contents, as plain data."""
    return torch.load(good, map_location="cpu", weights_only=True)


@pytest.fixture
def no_network(monkeypatch):
    """Fail the test if :func:`load_model` builds a network (bad files must be refused before)."""
    def refuse(*args, **kwargs):
        raise AssertionError(f"a network was built from a bad model file ({args}, {kwargs})")
    monkeypatch.setattr(alexnet, "AlexNet", refuse)      # what the AlexNet spec builds


def write(path: Path, payload: dict, **changes) -> Path:
    """``payload`` with top-level ``changes`` (``DROP`` removes a key) saved with ``torch.save``."""
    changed = {**payload, **changes}
    for key in [k for k, v in changes.items() if v is DROP]:
        del changed[key]
    torch.save(changed, path)
    return path


def with_preprocessing(payload: dict, **changes) -> dict:
    """The good preprocessing with ``changes``."""
    return {**payload["preprocessing"], **changes}


def with_state(payload: dict, drop: tuple[str, ...] = (), **changes) -> dict:
    """The good state dict without ``drop`` and with ``changes`` (``fc6__weight`` is ``fc6.weight``)."""
    state = {k: v for k, v in payload["state_dict"].items() if k not in drop}
    state.update({k.replace("__", "."): v for k, v in changes.items()})
    return state


# ----------------------------------------------------------------------------- the good file

def test_a_genuine_model_file_loads_and_predicts_like_its_network(good):
    saved = load_model(good)
    assert saved.classes == CLASSES and saved.class_objects == CLASS_OBJECTS
    assert saved.preprocessing == preprocessing_settings(ClassificationConfig())
    assert saved.model.fc_sizes == FC_SIZES and saved.model.pretrained and not saved.model.training
    image = np.random.default_rng(0).integers(0, 255, (1, 227, 227, 3), dtype=np.uint8)
    np.testing.assert_allclose(predict_proba(saved.model, image), predict_proba(tiny(), image), rtol=1e-5)


def test_the_computed_shapes_are_the_networks():
    net = AlexNet(3, fc_sizes=FC_SIZES, seed=0)
    assert state_dict_shapes(3, FC_SIZES) == {k: tuple(v.shape) for k, v in net.state_dict().items()}


# ----------------------------------------------------------------------------- metadata

METADATA_CASES = {
    "n_classes missing": (dict(n_classes=DROP), r"key 'n_classes' is missing"),
    "n_classes a word": (dict(n_classes="three"), r"n_classes must be an int from 1 to 10000, not str 'three'"),
    "n_classes negative": (dict(n_classes=-2), r"n_classes must be an int .*not int -2"),
    "n_classes a bool": (dict(n_classes=True), r"n_classes must be an int"),
    "n_classes huge": (dict(n_classes=10 ** 12), r"n_classes must be an int from 1 to 10000"),
    "n_classes not the classes": (dict(n_classes=3), r"classes must be one name per output \(n_classes is 3\)"),
    "classes empty": (dict(classes=[]), r"classes must be a non-empty list of class names"),
    "classes a dict": (dict(classes={"A": 0, "B": 1}), r"classes must be a non-empty list.*not dict"),
    "classes not names": (dict(classes=["A", 1]), r"classes must be a non-empty list of class names"),
    "classes repeated": (dict(classes=["A", "A"]), r"classes must be distinct names"),
    "class_objects a list": (dict(class_objects=["hammer"]), r"class_objects must be a mapping.*not list"),
    "class_objects a string": (dict(class_objects={"A": "hammer"}), r"class_objects\.A must be a list of object"),
    "preprocessing a list": (dict(preprocessing=[227]), r"preprocessing must be a mapping, not list"),
    "fc_sizes huge": (dict(fc_sizes=[2 ** 20, 2 ** 20, 2 ** 20]), r"fc_sizes must be a list of 3 ints from 1 to"),
    "fc_sizes a word": (dict(fc_sizes="big"), r"fc_sizes must be a list of 3 ints"),
    "fc_sizes too short": (dict(fc_sizes=[32, 16]), r"fc_sizes must be a list of 3 ints"),
    "fc_sizes floats": (dict(fc_sizes=[32.0, 16, 8]), r"fc_sizes must be a list of 3 ints"),
    "fc8_activation unknown": (dict(fc8_activation="gelu"), r"fc8_activation must be one of 'relu'"),
    "fc8_activation a list": (dict(fc8_activation=["relu"]), r"fc8_activation must be one of"),
    "dropout a word": (dict(dropout="half"), r"dropout must be a number from 0 to 1, not str"),
    "dropout above 1": (dict(dropout=2.0), r"dropout must be a number from 0 to 1"),
    "dropout NaN": (dict(dropout=math.nan), r"dropout must be a number from 0 to 1"),
    "state_dict missing": (dict(state_dict=DROP), r"key 'state_dict' is missing"),
    "unknown key": (dict(extra=1), r"unknown key 'extra'"),
    "another format": (dict(format="something/2"), r"not a handoverlib model file"),
}


@pytest.mark.parametrize("changes, message", METADATA_CASES.values(), ids=METADATA_CASES.keys())
def test_bad_metadata_is_refused_by_key_before_a_network_is_built(payload, tmp_path, no_network, changes, message):
    path = write(tmp_path / "bad.pt", payload, **changes)
    with pytest.raises(WeightsError, match=message) as caught:
        load_model(path)
    assert str(caught.value).startswith(f"{path}: ")


PREPROCESSING_CASES = {
    "size a word": (dict(size="227"), r"preprocessing\.size must be 227"),
    "size huge": (dict(size=10 ** 9), r"preprocessing\.size must be 227"),
    "mean of 2": (dict(mean_bgr=[104.0, 116.7]), r"preprocessing\.mean_bgr must be null or a list of 3"),
    "mean NaN": (dict(mean_bgr=[math.nan, 0.0, 0.0]), r"preprocessing\.mean_bgr must be null or a list of 3 finite"),
    "mirrored a word": (dict(prepared_images_mirrored="yes"), r"preprocessing\.prepared_images_mirrored must be"),
    "copies zero": (dict(augmentation_copies=0), r"preprocessing\.augmentation_copies must be an int >= 1"),
    "jpeg over 100": (dict(jpeg_quality=101), r"preprocessing\.jpeg_quality must be an int from 0"),
    "channels numbers": (dict(channels=[0, 1, 2]), r"preprocessing\.channels must be a string or a list of str"),
    "nested too deep": (dict(note=nested(40)), r"preprocessing\.note must be plain data"),
}


@pytest.mark.parametrize("changes, message", PREPROCESSING_CASES.values(), ids=PREPROCESSING_CASES.keys())
def test_bad_preprocessing_is_refused_by_key(payload, tmp_path, no_network, changes, message):
    path = write(tmp_path / "bad.pt", payload, preprocessing=with_preprocessing(payload, **changes))
    with pytest.raises(WeightsError, match=message):
        load_model(path)


def test_the_writer_refuses_what_the_reader_would(tmp_path):
    with pytest.raises(ValueError, match=r"preprocessing\.size must be 227"):
        save_model(tmp_path / "m.pt", tiny(), CLASSES, {}, {"size": 300})
    with pytest.raises(ValueError, match="distinct"):
        save_model(tmp_path / "m.pt", tiny(), ["A", "A"], {}, {})
    assert not (tmp_path / "m.pt").exists()


# ----------------------------------------------------------------------------- tensors

def _state_cases(payload: dict) -> dict:
    fc6 = payload["state_dict"]["fc6.weight"]
    return {
        "a list": ([1, 2], r"expected a state dict of tensors, found list"),
        "a parameter missing": (with_state(payload, drop=("head.bias",)), r"lacks 'head.bias'"),
        "an unknown layer": (with_state(payload, fc9__weight=torch.zeros(2)), r"unknown layer 'fc9'"),
        "a key not a name": ({**payload["state_dict"], 5: torch.zeros(1)}, r"unknown layer 5"),
        "head for 3 classes": (with_state(payload, head__weight=torch.zeros(3, 8)),
                               r"'head' parameter 'head.weight' has shape \(3, 8\) in the file, the network "
                               r"expects \(2, 8\)"),
        "integers": (with_state(payload, fc7__bias=torch.zeros(16, dtype=torch.int64)),
                     r"'fc7.bias' holds torch.int64"),
        "NaN": (with_state(payload, fc8__bias=torch.full((8,), math.nan)), r"'fc8.bias' holds NaN or infinite"),
        "not a tensor": (with_state(payload, conv1__bias=[0.0] * 96), r"'conv1.bias' is list"),
        "sparse": (with_state(payload, fc6__weight=fc6.to_sparse()), r"'fc6.weight' is a torch.sparse_coo tensor"),
    }


STATE_CASES = ("a list", "a parameter missing", "an unknown layer", "a key not a name", "head for 3 classes",
               "integers", "NaN", "not a tensor", "sparse")


@pytest.mark.parametrize("case", STATE_CASES)
def test_bad_tensors_are_refused_by_name_before_a_network_is_built(payload, tmp_path, no_network, case):
    state, message = _state_cases(payload)[case]
    path = write(tmp_path / "bad.pt", payload, state_dict=state)
    with pytest.raises(WeightsError, match=message) as caught:
        load_model(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_sizes_that_do_not_match_the_tensors_are_refused_before_allocation(payload, tmp_path, no_network):
    # AlexNet's own sizes are within bounds; the file's tensors are not that network's
    path = write(tmp_path / "big.pt", payload, fc_sizes=[4096, 4096, 1000])
    with pytest.raises(WeightsError, match=r"'fc6' parameter 'fc6.weight' has shape \(32, 9216\) in the file, "
                                           r"the network expects \(4096, 9216\)"):
        load_model(path)


# ----------------------------------------------------------------------------- unsafe or missing files

class _Exploit:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_with_code_is_refused_unexecuted(payload, tmp_path):
    marker = tmp_path / "pwned"
    path = write(tmp_path / "evil.pt", payload, preprocessing={"size": _Exploit(marker)})
    with pytest.raises(WeightsError, match="cannot load the model file safely"):
        load_model(path)
    assert not marker.exists()


def test_missing_and_foreign_files(tmp_path):
    with pytest.raises(WeightsError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    torch.save([1, 2, 3], tmp_path / "list.pt")
    with pytest.raises(WeightsError, match="not a handoverlib model file"):
        load_model(tmp_path / "list.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match="a text file, not a model file"):
        load_model(tmp_path / "junk.pt")
    (tmp_path / "pickle.pt").write_bytes(b"\x80\x04garbage")          # an old torch.save: PyTorch says why
    with pytest.raises(WeightsError, match="cannot load the model file safely"):
        load_model(tmp_path / "pickle.pt")


def test_predict_command_says_which_file_and_key_on_one_line(payload, tmp_path, capsys):
    from handoverlib.workflow.cli import main

    path = write(tmp_path / "bad.pt", payload, n_classes="three")
    assert main(["predict", "--model", str(path), str(tmp_path / "image.jpg")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(path) in err and "n_classes" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- devices

def _profile(tmp_path: Path, device: str) -> Path:
    path = tmp_path / f"on-{device}.yaml"
    path.write_text(f"description: runs on {device}\nclassification: {{device: {device}}}\n")
    return path


def test_device_cuda_without_a_gpu_is_a_profile_error_naming_the_key(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    path = _profile(tmp_path, "cuda")
    with pytest.raises(ProfileError, match=r"classification\.device: device 'cuda' asked for but CUDA is not "
                                           r"available .*use 'cpu' or 'auto'") as caught:
        load_profile(path, Workspace.at(tmp_path))
    assert str(path) in str(caught.value)
    # commands that never run the network (clustering, the explorer) load it unchecked
    assert load_profile(path, Workspace.at(tmp_path), check=False).settings.classification.device == "cuda"
    for device in ("cpu", "auto"):
        assert load_profile(_profile(tmp_path, device), Workspace.at(tmp_path)).settings.classification.device == device
    with pytest.raises(ValueError, match="CUDA is not available"):
        resolve_device("cuda")


def test_device_cuda_with_a_gpu_loads(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    profile = load_profile(_profile(tmp_path, "cuda"), Workspace.at(tmp_path))
    assert profile.settings.classification.device == "cuda"
