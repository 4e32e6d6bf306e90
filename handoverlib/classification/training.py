"""Training, prediction and model files for the classification stage (thesis section 4.2.2).

:func:`train` fine-tunes an :class:`~handoverlib.classification.alexnet.AlexNet` the thesis's way: Adam, softmax
cross entropy, batch 128, learning rate 1e-4, 20 epochs, dropout 0.5 after fc6 and fc7, with only
fc6, fc7, fc8 and the new head trainable (:class:`TrainConfig` holds those defaults).

The cached-feature fast path
----------------------------
When every convolutional layer is frozen (the thesis's setting) and no augmentation function is
given, the output of the convolutional part for an image never changes during training. :func:`train`
then runs the conv layers once per image (no gradient, in batches) and trains fc6..head on the
cached 9216-d pool5 features. Dropout still applies in the fc layers, the shuffling and the dropout
masks come from the same seeded generators in the same order, so the result equals the plain path
up to float rounding (the test checks it). The cost of the conv layers is paid once instead of
once per epoch and their backward pass is never run. ``TrainConfig(cache_features=False)`` turns
the fast path off.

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
the fast path ``"auto"`` keeps float32. ``python benchmarks/bench.py train`` re-measures. The
default is ``"off"``: the thesis trained in float32.
"""
from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm.auto import tqdm

from handoverlib.classification.alexnet import (BVLC_MEAN_BGR, FEATURES, THESIS_TRAINABLE, AlexNet, features_frozen, images_to_tensor,
                      set_trainable)
from handoverlib.errors import DatasetError, WeightsError

log = logging.getLogger(__name__)

AugmentFn = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""``augment_fn(images, rng) -> images``: a batch (B, H, W, 3) in, a batch of the same shape out."""

CHECKPOINT_NAME = "checkpoint.pt"
MODEL_FORMAT = "handoverlib.classification.alexnet/1"


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run; the defaults are the thesis's (section 4.2.2).

    Parameters
    ----------
    batch_size : int
        Images per Adam step (128).
    learning_rate : float
        Adam's learning rate (1e-4).
    epochs : int
        Passes over the training set (20).
    dropout : float
        Drop probability of every dropout layer, set on the model at the start (0.5).
    seed : int
        Seeds the dropout masks (a forked torch RNG, the global one is left as it was), the
        shuffling generator and the augmentation generator.
    device : str
        ``"cpu"``, ``"cuda"`` (``"cuda:1"``, ...) or ``"auto"`` (CUDA when available).
    trainable : tuple of str or "all"
        Layers to train (:func:`handoverlib.classification.alexnet.set_trainable`).
    autocast : {"off", "bfloat16", "auto"}
        bfloat16 autocast of the forward passes; ``"auto"`` follows :func:`bfloat16_is_faster`.
    checkpoint_dir : path, optional
        When given, model, optimizer, RNG states and history are written there atomically after
        every epoch (one file, replaced), and a run with the same directory resumes from it.
    cache_features : bool
        Allow the cached-feature fast path (see the module docstring).
    drop_last : bool
        Skip the last incomplete batch of an epoch (the thesis author's code did).
    mean : tuple of 3 floats or None
        Per-channel mean subtracted from the images (:func:`handoverlib.classification.alexnet.images_to_tensor`).
    eval_batch_size : int
        Batch size of feature extraction and evaluation (no gradients, so it may be larger).
    """

    batch_size: int = 128
    learning_rate: float = 1e-4
    epochs: int = 20
    dropout: float = 0.5
    seed: int = 0
    device: str = "cpu"
    trainable: tuple[str, ...] | str = THESIS_TRAINABLE
    autocast: str = "off"
    checkpoint_dir: Path | None = None
    cache_features: bool = True
    drop_last: bool = False
    mean: tuple[float, float, float] | None = BVLC_MEAN_BGR
    eval_batch_size: int = 64

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.eval_batch_size < 1 or self.epochs < 0:
            raise ValueError("batch sizes must be positive and epochs non-negative")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.autocast not in ("off", "bfloat16", "auto"):
            raise ValueError(f"autocast must be 'off', 'bfloat16' or 'auto', got {self.autocast!r}")
        if not isinstance(self.trainable, str):
            object.__setattr__(self, "trainable", tuple(self.trainable))
        if self.checkpoint_dir is not None:
            object.__setattr__(self, "checkpoint_dir", Path(self.checkpoint_dir))


@dataclass
class History:
    """Per-epoch curves of one run (Fig 4.7).

    Train loss and accuracy are averaged over the epoch's batches in training mode (dropout on);
    validation and test ones are measured after the epoch in evaluation mode. ``epoch_seconds``
    include the evaluation; ``feature_seconds`` is the one-off conv pass of the fast path.
    """

    train_loss: list[float] = field(default_factory=list)
    train_acc: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    val_acc: list[float] = field(default_factory=list)
    test_loss: list[float] = field(default_factory=list)
    test_acc: list[float] = field(default_factory=list)
    epoch_seconds: list[float] = field(default_factory=list)
    feature_seconds: float = 0.0
    fast_path: bool = False
    autocast: str = "off"
    device: str = "cpu"

    def to_frame(self) -> pd.DataFrame:
        """One row per epoch (1-based index ``epoch``); test columns only when measured."""
        columns = {k: v for k, v in asdict(self).items() if isinstance(v, list) and v}
        frame = pd.DataFrame(columns)
        frame.index = pd.RangeIndex(1, len(frame) + 1, name="epoch")
        return frame


# ------------------------------------------------------------------------------------ settings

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


def resolve_device(device: str) -> torch.device:
    """``"auto"`` to CUDA when available else CPU; other names as given (CUDA checked)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    resolved = torch.device(device)
    if resolved.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r} asked for but CUDA is not available")
    return resolved


def bfloat16_is_faster(device: torch.device, *, full_network: bool = True) -> bool:
    """The documented rule behind ``autocast="auto"``.

    Parameters
    ----------
    device : torch.device
        Where the network runs.
    full_network : bool
        Whether conv layers run in the training loop (False on the cached-feature fast path,
        where the memory-bound fc layers and Adam gain nothing from bfloat16).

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
    """The autocast dtype for a setting: ``torch.bfloat16`` or ``None`` (float32)."""
    if autocast == "bfloat16":
        return torch.bfloat16
    if autocast == "auto" and bfloat16_is_faster(device, full_network=full_network):
        return torch.bfloat16
    return None


def _autocast(device: torch.device, dtype: torch.dtype | None):
    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=dtype)


def set_dropout(model: nn.Module, p: float) -> None:
    """Set the drop probability of every :class:`~torch.nn.Dropout` in ``model``."""
    for module in model.modules():
        if isinstance(module, nn.Dropout):
            module.p = float(p)


# ------------------------------------------------------------------------------- batched passes

def _batches(n: int, size: int) -> Iterator[slice]:
    for start in range(0, n, size):
        yield slice(start, min(n, start + size))


def extract_features(model: AlexNet, images: np.ndarray, *, batch_size: int = 64,
                     mean: tuple[float, float, float] | None = BVLC_MEAN_BGR, device: str | torch.device = "cpu",
                     autocast: torch.dtype | None = None, progress: bool = False) -> torch.Tensor:
    """The flattened pool5 features (N, 9216), float32 on ``device``, of uint8 RG-D images.

    Parameters
    ----------
    model : AlexNet
        Its ``forward_features`` is run without gradients (the conv part has no dropout, so
        training and evaluation modes agree).
    images : ndarray
        (N, 227, 227, 3), see :func:`handoverlib.classification.alexnet.images_to_tensor`.
    batch_size, mean, device, autocast, progress
        Batch size, mean subtraction, device, autocast dtype (``None``: float32), a tqdm bar.
    """
    device = torch.device(device)
    out = torch.empty((len(images), 0), dtype=torch.float32, device=device)
    chunks = []
    with torch.no_grad(), tqdm(total=len(images), desc="conv features", unit="img", disable=not progress,
                               leave=False) as bar:
        for part in _batches(len(images), batch_size):
            x = images_to_tensor(images[part], mean).to(device)
            with _autocast(device, autocast):
                chunks.append(model.forward_features(x).float())
            bar.update(part.stop - part.start)
    return torch.cat(chunks) if chunks else out


def predict_proba(model: AlexNet, images: np.ndarray | None, batch_size: int = 64, *,
                  mean: tuple[float, float, float] | None = BVLC_MEAN_BGR, device: str | torch.device | None = None,
                  autocast: str = "off", progress: bool = False, features: torch.Tensor | None = None) -> np.ndarray:
    """Class probabilities (N, n_classes) of uint8 RG-D images (evaluation mode, softmax of the logits).

    Parameters
    ----------
    model : AlexNet
        The trained network (its training mode is restored afterwards).
    images : ndarray
        (N, 227, 227, 3) uint8, OpenCV channel order (depth, green, red).
    batch_size : int
        Images per forward pass.
    mean : tuple or None
        The mean subtraction the model was trained with.
    device : str, optional
        Default: where the model's parameters are.
    autocast : {"off", "bfloat16", "auto"}
        As in :class:`TrainConfig`.
    progress : bool
        Show a tqdm bar.
    features : torch.Tensor, optional
        Precomputed pool5 features (N, 9216) of the images (:func:`extract_features`); then
        ``images`` may be None and only the fully connected layers run.
    """
    device = next(model.parameters()).device if device is None else resolve_device(str(device))
    if features is not None:
        dtype = resolve_autocast(autocast, device, full_network=False)
        logits = _feature_logits(model, features.to(device), batch_size, device, dtype)
    else:
        dtype = resolve_autocast(autocast, device)
        logits = _logits(model, images, batch_size, mean, device, dtype, progress)
    return torch.softmax(logits, dim=1).cpu().numpy()


def predict(model: AlexNet, images: np.ndarray, batch_size: int = 64, **kwargs) -> np.ndarray:
    """Predicted class indices (N,) of uint8 RG-D images; ``kwargs`` as :func:`predict_proba`."""
    return predict_proba(model, images, batch_size, **kwargs).argmax(axis=1)


def _logits(model: AlexNet, images: np.ndarray, batch_size: int, mean, device: torch.device,
            dtype: torch.dtype | None, progress: bool = False) -> torch.Tensor:
    was_training = model.training
    model.eval()
    chunks = []
    try:
        with torch.no_grad(), tqdm(total=len(images), desc="predict", unit="img", disable=not progress,
                                   leave=False) as bar:
            for part in _batches(len(images), batch_size):
                with _autocast(device, dtype):
                    chunks.append(model(images_to_tensor(images[part], mean).to(device)).float())
                bar.update(part.stop - part.start)
    finally:
        model.train(was_training)
    return torch.cat(chunks) if chunks else torch.empty((0, model.n_classes), device=device)


def _feature_logits(model: AlexNet, features: torch.Tensor, batch_size: int, device: torch.device,
                    dtype: torch.dtype | None) -> torch.Tensor:
    """Logits of pool5 features in evaluation mode (the model's mode is restored)."""
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            chunks = [_head_logits(model, features[part], device, dtype) for part in _batches(len(features), batch_size)]
    finally:
        model.train(was_training)
    return torch.cat(chunks) if chunks else torch.empty((0, model.n_classes), device=device)


def _evaluate_head(model: AlexNet, features: torch.Tensor, labels: torch.Tensor, batch_size: int,
                   device: torch.device, dtype: torch.dtype | None) -> tuple[float, float]:
    return _loss_acc(_feature_logits(model, features, batch_size, device, dtype), labels)


def _head_logits(model: AlexNet, features: torch.Tensor, device: torch.device, dtype: torch.dtype | None):
    with _autocast(device, dtype):
        return model.forward_head(features).float()


def _loss_acc(logits: torch.Tensor, labels: torch.Tensor) -> tuple[float, float]:
    if len(labels) == 0:
        return math.nan, math.nan
    loss = nn.functional.cross_entropy(logits, labels.to(logits.device)).item()
    return loss, (logits.argmax(1).cpu() == labels.cpu()).float().mean().item()


# ------------------------------------------------------------------------------------- training

def _check_set(name: str, images, labels, n_classes: int, required: bool) -> None:
    if images is None or labels is None:
        if required or (images is None) != (labels is None):
            raise DatasetError(f"{name}: images and labels are both required")
        return
    if len(images) != len(labels):
        raise DatasetError(f"{name}: {len(images)} images but {len(labels)} labels")
    if required and len(images) == 0:
        raise DatasetError(f"{name}: no images")
    if len(images) and (np.asarray(images).ndim != 4 or np.asarray(images).shape[-1] != 3):
        raise DatasetError(f"{name}: images must be (N, H, W, 3), got {np.asarray(images).shape}")
    labels = np.asarray(labels)
    if len(labels) and (labels.min() < 0 or labels.max() >= n_classes or not np.issubdtype(labels.dtype, np.integer)):
        raise DatasetError(f"{name}: labels must be integers in 0..{n_classes - 1}")


def train(model: AlexNet, train_images: np.ndarray, train_labels: np.ndarray, val_images: np.ndarray,
          val_labels: np.ndarray, config: TrainConfig = TrainConfig(), augment_fn: AugmentFn | None = None, *,
          test_images: np.ndarray | None = None, test_labels: np.ndarray | None = None,
          features: tuple[torch.Tensor | None, torch.Tensor | None, torch.Tensor | None] | None = None,
          progress: bool = True) -> History:
    """Fine-tune ``model`` with Adam and softmax cross entropy; returns the per-epoch curves.

    Parameters
    ----------
    model : AlexNet
        Changed in place (moved to the device, layers frozen as ``config.trainable`` says,
        dropout set to ``config.dropout``).
    train_images, val_images : ndarray
        uint8 RG-D images (N, 227, 227, 3), OpenCV channel order (depth, green, red).
    train_labels, val_labels : ndarray
        int class indices (N,).
    config : TrainConfig
        Hyper-parameters; the defaults are the thesis's.
    augment_fn : callable, optional
        ``augment_fn(batch, rng) -> batch`` applied to every training batch (seeded ``rng``); it
        turns the cached-feature fast path off.
    test_images, test_labels : ndarray, optional
        Objects never trained on, measured after every epoch like the thesis's Fig 4.7.
    features : tuple of 3 tensors (or None), optional
        Precomputed pool5 features (:func:`extract_features`) of the training, validation and test
        images, e.g. computed once and shared by the folds of a cross-validation. The images may
        then be None; the conv layers must be frozen and be the ones that made the features.
    progress : bool
        A tqdm bar per epoch.

    Returns
    -------
    History
        Train, validation (and test) loss and accuracy per epoch.

    Raises
    ------
    DatasetError
        Empty sets, mismatched lengths, labels outside 0..n_classes-1.
    """
    if features is not None:
        train_images, val_images, test_images = _check_features(features, train_labels, val_labels, test_labels)
    _check_set("training set", train_images, train_labels, model.n_classes, True)
    _check_set("validation set", val_images, val_labels, model.n_classes, False)
    _check_set("test set", test_images, test_labels, model.n_classes, False)
    device = resolve_device(config.device)
    model.to(device)
    set_trainable(model, config.trainable)
    set_dropout(model, config.dropout)
    if features is not None and (augment_fn is not None or not features_frozen(model)):
        raise ValueError("precomputed features need frozen conv layers and no augment_fn")
    fast = features is not None or (config.cache_features and augment_fn is None and features_frozen(model))
    if config.cache_features and not fast:
        log.info("cached-feature fast path off: %s", "augmentation per batch" if augment_fn is not None
                 else "conv layers are trainable")
    dtype = resolve_autocast(config.autocast, device, full_network=not fast)
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        raise ValueError("no trainable parameters: check config.trainable")
    optimizer = torch.optim.Adam(params, lr=config.learning_rate)
    history = History(fast_path=fast, autocast="bfloat16" if dtype is not None else "off", device=str(device))
    shuffle = torch.Generator().manual_seed(config.seed)
    augment_rng = np.random.default_rng(config.seed)
    rng_devices = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=rng_devices):
        torch.manual_seed(config.seed)
        start_epoch = _resume(config, model, optimizer, shuffle, augment_rng, history)
        if start_epoch >= config.epochs:
            model.eval()
            return history
        sets = {"train": (train_images, train_labels), "val": (val_images, val_labels),
                "test": (test_images, test_labels)}
        started = time.perf_counter()
        if features is not None:
            cached = {name: None if f is None else (f.to(device=device, dtype=torch.float32),
                                                    torch.as_tensor(np.array(sets[name][1]), dtype=torch.long))
                      for name, f in zip(("train", "val", "test"), features)}
        else:
            cached = _cache_sets(model, sets, config, device, dtype, progress) if fast else None
        history.feature_seconds = time.perf_counter() - started
        labels = torch.as_tensor(np.asarray(train_labels), dtype=torch.long)
        log.info("training %d images for %d epochs (batch %d, lr %g, %s, %s)", len(labels), config.epochs,
                 config.batch_size, config.learning_rate, "cached conv features" if fast else "full network",
                 history.autocast)
        for epoch in range(start_epoch, config.epochs):
            started = time.perf_counter()
            order = torch.randperm(len(labels), generator=shuffle)
            loss, acc = _train_epoch(model, optimizer, train_images, labels, order, config, augment_fn, augment_rng,
                                     cached, device, dtype, f"epoch {epoch + 1}/{config.epochs}", progress)
            history.train_loss.append(loss)
            history.train_acc.append(acc)
            for name, target_loss, target_acc in (("val", history.val_loss, history.val_acc),
                                                  ("test", history.test_loss, history.test_acc)):
                if sets[name][0] is not None:
                    l_, a_ = _evaluate(model, sets[name], cached[name] if cached else None, config, device, dtype)
                    target_loss.append(l_)
                    target_acc.append(a_)
            history.epoch_seconds.append(time.perf_counter() - started)
            log.info("epoch %d/%d: train loss %.4f acc %.3f, val loss %.4f acc %.3f (%.1f s)", epoch + 1,
                     config.epochs, loss, acc, history.val_loss[-1] if history.val_loss else math.nan,
                     history.val_acc[-1] if history.val_acc else math.nan, history.epoch_seconds[-1])
            if config.checkpoint_dir is not None:
                _write_checkpoint(config, model, optimizer, shuffle, history, epoch + 1, augment_rng)
    model.eval()
    return history


def _cache_sets(model, sets, config, device, dtype, progress) -> dict[str, tuple[torch.Tensor, torch.Tensor] | None]:
    cached = {}
    for name, (images, labels) in sets.items():
        if images is None:
            cached[name] = None
            continue
        feats = extract_features(model, images, batch_size=config.eval_batch_size, mean=config.mean, device=device,
                                 autocast=dtype, progress=progress)
        cached[name] = (feats, torch.as_tensor(np.asarray(labels), dtype=torch.long))
    return cached


def _check_features(features, train_labels, val_labels, test_labels) -> tuple:
    """Stand-ins for the images of precomputed feature sets (their lengths are checked like images')."""
    if len(features) != 3:
        raise ValueError("features must be (train, validation, test), each a tensor or None")
    stand_ins = []
    for name, f, labels in zip(("training", "validation", "test"), features, (train_labels, val_labels, test_labels)):
        if f is None:
            stand_ins.append(None)
            continue
        if f.ndim != 2:
            raise DatasetError(f"{name} features must be (N, {FEATURES}), got {tuple(f.shape)}")
        if labels is None or len(f) != len(labels):
            raise DatasetError(f"{name} set: {len(f)} feature rows but {0 if labels is None else len(labels)} labels")
        stand_ins.append(np.zeros((len(f), 1, 1, 3), np.uint8))
    return tuple(stand_ins)


def _train_epoch(model, optimizer, images, labels, order, config, augment_fn, augment_rng, cached, device, dtype,
                 desc, progress) -> tuple[float, float]:
    model.train()
    total_loss, correct, seen = 0.0, 0, 0
    n = len(order) - len(order) % config.batch_size if config.drop_last else len(order)
    with tqdm(total=n, desc=desc, unit="img", disable=not progress, leave=False) as bar:
        for part in _batches(n, config.batch_size):
            index = order[part]
            y = labels[index].to(device)
            with _autocast(device, dtype):
                if cached is not None:
                    logits = model.forward_head(cached["train"][0][index.to(device)])
                else:
                    batch = images[index.numpy()]
                    if augment_fn is not None:
                        batch = augment_fn(batch, augment_rng)
                    logits = model(images_to_tensor(batch, config.mean).to(device))
            loss = nn.functional.cross_entropy(logits.float(), y)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            total_loss += loss.item() * len(index)
            correct += int((logits.argmax(1) == y).sum())
            seen += len(index)
            bar.update(len(index))
            bar.set_postfix(loss=f"{loss.item():.4f}")
    return (total_loss / seen, correct / seen) if seen else (math.nan, math.nan)


def _evaluate(model, images_labels, cached, config, device, dtype) -> tuple[float, float]:
    images, labels = images_labels
    labels = torch.as_tensor(np.asarray(labels), dtype=torch.long)
    if cached is not None:
        return _evaluate_head(model, cached[0], cached[1], config.eval_batch_size, device, dtype)
    return _loss_acc(_logits(model, images, config.eval_batch_size, config.mean, device, dtype), labels)


# ---------------------------------------------------------------------------------- checkpoints

def _atomic_torch_save(obj, path: Path) -> None:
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


def _config_key(config: TrainConfig) -> dict:
    """The settings a checkpoint must share with a run to be resumed by it."""
    key = asdict(config)
    for name in ("checkpoint_dir", "epochs", "eval_batch_size"):
        key.pop(name)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in key.items()}


def _write_checkpoint(config, model, optimizer, shuffle, history, epochs_done, augment_rng) -> None:
    state = {
        "format": "handoverlib.checkpoint/1", "epochs_done": epochs_done, "config": _config_key(config),
        "model": model.state_dict(), "optimizer": optimizer.state_dict(),
        "torch_rng": torch.get_rng_state(), "shuffle_rng": shuffle.get_state(),
        "augment_rng": _plain(augment_rng.bit_generator.state),
        "history": {k: v for k, v in asdict(history).items() if isinstance(v, list)},
    }
    _atomic_torch_save(state, config.checkpoint_dir / CHECKPOINT_NAME)
    log.debug("checkpoint after epoch %d written to %s", epochs_done, config.checkpoint_dir)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.integer):
        return int(value)
    return value


def _resume(config, model, optimizer, shuffle, augment_rng, history) -> int:
    if config.checkpoint_dir is None or not (config.checkpoint_dir / CHECKPOINT_NAME).is_file():
        return 0
    path = config.checkpoint_dir / CHECKPOINT_NAME
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise WeightsError(f"{path}: cannot load the checkpoint safely ({exc})") from exc
    if state.get("config") != _config_key(config):
        raise WeightsError(f"{path}: the checkpoint was written with other settings; use another checkpoint_dir")
    model.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    torch.set_rng_state(state["torch_rng"])
    shuffle.set_state(state["shuffle_rng"])
    augment_rng.bit_generator.state = state["augment_rng"]
    for name, values in state["history"].items():
        getattr(history, name).extend(values)
    log.info("resuming from %s after epoch %d", path, state["epochs_done"])
    return int(state["epochs_done"])


# ---------------------------------------------------------------------------------- model files

@dataclass(frozen=True)
class SavedModel:
    """A trained model and what is needed to use it (see :func:`save_model`)."""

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
    _atomic_torch_save(payload, Path(path))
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


__all__ = ["History", "SavedModel", "TrainConfig", "bfloat16_is_faster", "cpu_flags", "extract_features",
           "load_model", "predict", "predict_proba", "resolve_autocast", "resolve_device", "save_model",
           "set_dropout", "train"]
