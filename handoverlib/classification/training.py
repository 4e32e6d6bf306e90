"""Training the classifier (thesis section 4.2.2): the loop, its settings, its checkpoints.

:func:`train` fine-tunes an :class:`~handoverlib.classification.alexnet.AlexNet` the thesis's way:
Adam, softmax cross entropy, batch 128, learning rate 1e-4, 20 epochs, dropout 0.5 after fc6 and
fc7, with only fc6, fc7, fc8 and the new head trainable (:class:`TrainConfig` holds those
defaults). Devices and bfloat16 autocast are :mod:`handoverlib.classification.devices`;
prediction is :mod:`handoverlib.classification.inference`; model files are
:mod:`handoverlib.classification.model_files`.

The cached-feature fast path
----------------------------
:func:`train` first turns every set into what the trainable layers consume,
:func:`~handoverlib.classification.inference.network_inputs`: when every convolutional layer is
frozen (the thesis's setting) and no augmentation function is given, that is the conv part's
output, computed once per image (no gradient, in batches), and fc6..head train on the cached
9216-d pool5 features. Dropout still applies in the fc layers, the shuffling and the dropout
masks come from the same seeded generators in the same order, so the result equals the plain
path up to float rounding (the test checks it). The cost of the conv layers is paid once instead
of once per epoch and their backward pass is never run. Inputs made beforehand (e.g. shared by
the folds of a cross-validation) are passed in place of the images; ``TrainConfig(cache_features=False)``
keeps the images.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm.auto import tqdm

from handoverlib.classification.constants import BVLC_MEAN_BGR, FEATURES, THESIS_TRAINABLE
from handoverlib.classification.alexnet import AlexNet, features_frozen, set_trainable
from handoverlib.classification.devices import AUTOCAST_MODES, autocast_context, resolve_autocast, resolve_device
from handoverlib.classification.inference import AugmentFn, NetworkInputs, batch_slices, inputs_logits, network_inputs
from handoverlib.config import MAX_INTEGER, Validated, bounded
from handoverlib.errors import DatasetError, SettingsError, WeightsError
from handoverlib.files import atomic_write

log = logging.getLogger(__name__)

CHECKPOINT_NAME = "checkpoint.pt"
SCHEDULES = ("constant", "one-cycle")

Images = np.ndarray | NetworkInputs
"""A set to train or evaluate on: uint8 RG-D images (N, H, W, 3) or their network inputs."""


@dataclass(frozen=True)
class TrainConfig(Validated):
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
        Layers to train (:func:`~handoverlib.classification.alexnet.set_trainable`).
    autocast : {"off", "bfloat16", "auto"}
        bfloat16 autocast of the forward passes; ``"auto"`` follows
        :func:`~handoverlib.classification.devices.bfloat16_is_faster`.
    checkpoint_dir : path, optional
        When given, model, optimizer, RNG states and history are written there atomically after
        every epoch (one file, replaced), and a run with the same directory resumes from it.
    cache_features : bool
        Allow the cached-feature fast path (see the module docstring).
    drop_last : bool
        Skip the last incomplete batch of an epoch (the thesis author's code did).
    mean : tuple of 3 floats or None
        Per-channel mean subtracted from the images (:func:`~handoverlib.classification.alexnet.images_to_tensor`).
    eval_batch_size : int
        Batch size of feature extraction and evaluation (no gradients, so it may be larger).
    schedule : {"constant", "one-cycle"}
        The learning rate: constant (the thesis), or one cycle (warm up to ``learning_rate``
        over the first 30% of the steps, then cosine annealing to ~0; the compact network's).
    weight_decay : float
        Adam's L2 penalty on every trained parameter, biases included (0: none, the thesis; the
        descriptor model's kernel head needs one).
    """

    batch_size: int = bounded(128, min=1, max=65536)
    learning_rate: float = bounded(1e-4, above=0, max=1)
    epochs: int = bounded(20, min=0, max=10_000)
    dropout: float = bounded(0.5, min=0, below=1)
    seed: int = bounded(0, min=0, max=MAX_INTEGER)
    device: str = "cpu"
    trainable: tuple[str, ...] | str = THESIS_TRAINABLE
    autocast: str = "off"
    checkpoint_dir: Path | None = None
    cache_features: bool = True
    drop_last: bool = False
    mean: tuple[float, float, float] | None = bounded(BVLC_MEAN_BGR, min=0, max=255)
    eval_batch_size: int = bounded(64, min=1, max=65536)
    schedule: str = "constant"
    weight_decay: float = bounded(0.0, min=0, max=10)

    def __post_init__(self) -> None:
        if not isinstance(self.trainable, str):
            object.__setattr__(self, "trainable", tuple(self.trainable))
        if self.checkpoint_dir is not None:
            object.__setattr__(self, "checkpoint_dir", Path(self.checkpoint_dir))
        super().__post_init__()

    def check(self) -> None:
        if self.batch_size < 1 or self.eval_batch_size < 1 or self.epochs < 0:
            raise SettingsError("batch sizes must be positive and epochs non-negative")
        if (isinstance(self.weight_decay, bool) or not isinstance(self.weight_decay, (int, float))
                or not 0.0 <= self.weight_decay < math.inf):
            raise SettingsError(f"weight_decay must be a finite number >= 0, got {self.weight_decay!r}")
        if not 0.0 <= self.dropout < 1.0:
            raise SettingsError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.schedule not in SCHEDULES:
            raise SettingsError(f"schedule must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if self.autocast not in AUTOCAST_MODES:
            raise SettingsError(f"autocast must be 'off', 'bfloat16' or 'auto', got {self.autocast!r}")


@dataclass
class History:
    """Per-epoch curves of one run (Fig 4.7).

    Train loss and accuracy are averaged over the epoch's batches in training mode (dropout on);
    validation and test ones are measured after the epoch in evaluation mode. ``epoch_seconds``
    include the evaluation; ``feature_seconds`` is the one-off conv pass of the fast path (0 when
    the features were given). ``fast_path`` is True when fc6..head trained on conv features.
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



def set_dropout(model: nn.Module, p: float) -> None:
    """Set the drop probability of every :class:`~torch.nn.Dropout` in ``model``."""
    for module in model.modules():
        if isinstance(module, nn.Dropout):
            module.p = float(p)


# ------------------------------------------------------------------------------------- training

def _check_set(name: str, images: Images | None, labels, n_classes: int, required: bool) -> None:
    if images is None or labels is None:
        if required or (images is None) != (labels is None):
            raise DatasetError(f"{name}: images and labels are both required")
        return
    rows = "feature rows" if isinstance(images, NetworkInputs) and images.is_features else "images"
    if len(images) != len(labels):
        raise DatasetError(f"{name}: {len(images)} {rows} but {len(labels)} labels")
    if required and len(images) == 0:
        raise DatasetError(f"{name}: no images")
    shape = tuple(images.data.shape if isinstance(images, NetworkInputs) else np.shape(images))
    if rows == "feature rows" and len(shape) != 2:
        raise DatasetError(f"{name}: features must be (N, {FEATURES}), got {shape}")
    if rows == "images" and len(images) and (len(shape) != 4 or shape[-1] != 3):
        raise DatasetError(f"{name}: images must be (N, H, W, 3), got {shape}")
    labels = np.asarray(labels)
    if len(labels) and (labels.min() < 0 or labels.max() >= n_classes or not np.issubdtype(labels.dtype, np.integer)):
        raise DatasetError(f"{name}: labels must be integers in 0..{n_classes - 1}")


def _uses_features(model: AlexNet, sets: dict, config: TrainConfig, augment_fn: AugmentFn | None) -> bool:
    """Whether the loop runs on conv features: inputs given as features, or the fast path allowed."""
    given = any(isinstance(x, NetworkInputs) and x.is_features for x, _ in sets.values())
    if given and (augment_fn is not None or not features_frozen(model)):
        raise ValueError("precomputed features need frozen conv layers and no augment_fn")
    fast = given or (config.cache_features and augment_fn is None and features_frozen(model))
    if config.cache_features and not fast:
        log.info("cached-feature fast path off: %s", "augmentation per batch" if augment_fn is not None
                 else "conv layers are trainable")
    return fast


def train(model: AlexNet, train_images: Images, train_labels: np.ndarray, val_images: Images | None,
          val_labels: np.ndarray | None, config: TrainConfig = TrainConfig(), augment_fn: AugmentFn | None = None,
          *, test_images: Images | None = None, test_labels: np.ndarray | None = None,
          progress: bool = True) -> History:
    """Fine-tune ``model`` with Adam and softmax cross entropy; returns the per-epoch curves.

    Parameters
    ----------
    model : AlexNet
        Changed in place (moved to the device, layers frozen as ``config.trainable`` says,
        dropout set to ``config.dropout``).
    train_images, val_images : ndarray or NetworkInputs
        uint8 RG-D images (N, 227, 227, 3), OpenCV channel order (depth, green, red), or their
        :func:`~handoverlib.classification.inference.network_inputs` made beforehand with this
        network (features need frozen conv layers, as ``config.trainable`` leaves them, and no
        ``augment_fn``). ``val_images`` may be None.
    train_labels, val_labels : ndarray
        int class indices (N,).
    config : TrainConfig
        Hyper-parameters; the defaults are the thesis's.
    augment_fn : callable, optional
        ``augment_fn(batch, rng) -> batch`` applied to every training batch (seeded ``rng``); it
        turns the cached-feature fast path off.
    test_images, test_labels : ndarray or NetworkInputs, optional
        Objects never trained on, measured after every epoch like the thesis's Fig 4.7.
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
    ValueError
        Features given with trainable conv layers or an ``augment_fn``; nothing to train.
    """
    sets = {"train": (train_images, train_labels), "val": (val_images, val_labels),
            "test": (test_images, test_labels)}
    for (name, (images, labels)), title in zip(sets.items(), ("training set", "validation set", "test set")):
        _check_set(title, images, labels, model.n_classes, name == "train")
    device = resolve_device(config.device)
    model.to(device)
    if isinstance(model, AlexNet):             # another network (the compact one) trains whole
        set_trainable(model, config.trainable)
    set_dropout(model, config.dropout)
    fast = _uses_features(model, sets, config, augment_fn)
    dtype = resolve_autocast(config.autocast, device, full_network=not fast)
    params = [p for p in model.parameters() if p.requires_grad]
    if not params:
        raise ValueError("no trainable parameters: check config.trainable")
    optimizer = torch.optim.Adam(params, lr=config.learning_rate, weight_decay=config.weight_decay)
    steps = config.epochs * _batches(len(train_images), config)
    scheduler = (torch.optim.lr_scheduler.OneCycleLR(optimizer, config.learning_rate, total_steps=max(steps, 1))
                 if config.schedule == "one-cycle" else None)
    history = History(fast_path=fast, autocast="bfloat16" if dtype is not None else "off", device=str(device))
    shuffle = torch.Generator().manual_seed(config.seed)
    augment_rng = np.random.default_rng(config.seed)
    rng_devices = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=rng_devices):
        torch.manual_seed(config.seed)
        start_epoch = _resume(config, model, optimizer, shuffle, augment_rng, history, scheduler)
        if start_epoch >= config.epochs:
            model.eval()
            return history
        started = time.perf_counter()
        inputs = {name: _prepare(model, images, labels, fast, config, device, dtype, progress)
                  for name, (images, labels) in sets.items()}
        history.feature_seconds = time.perf_counter() - started
        log.info("training %d images for %d epochs (batch %d, lr %g, %s, %s)", len(inputs["train"][1]),
                 config.epochs, config.batch_size, config.learning_rate,
                 "cached conv features" if fast else "full network", history.autocast)
        for epoch in range(start_epoch, config.epochs):
            started = time.perf_counter()
            order = torch.randperm(len(inputs["train"][1]), generator=shuffle)
            loss, acc = _train_epoch(model, optimizer, *inputs["train"], order, config, augment_fn, augment_rng,
                                     device, dtype, f"epoch {epoch + 1}/{config.epochs}", progress, scheduler)
            history.train_loss.append(loss)
            history.train_acc.append(acc)
            _evaluate_sets(model, inputs, config, device, dtype, history)
            history.epoch_seconds.append(time.perf_counter() - started)
            log.info("epoch %d/%d: train loss %.4f acc %.3f, val loss %.4f acc %.3f (%.1f s)", epoch + 1,
                     config.epochs, loss, acc, history.val_loss[-1] if history.val_loss else math.nan,
                     history.val_acc[-1] if history.val_acc else math.nan, history.epoch_seconds[-1])
            if config.checkpoint_dir is not None:
                _write_checkpoint(config, model, optimizer, shuffle, history, epoch + 1, augment_rng, scheduler)
    model.eval()
    return history


def _batches(n: int, config: TrainConfig) -> int:
    """Optimisation steps of one epoch over ``n`` images."""
    return n // config.batch_size if config.drop_last else math.ceil(n / config.batch_size)


def _prepare(model, images: Images | None, labels, fast: bool, config: TrainConfig, device: torch.device,
             dtype: torch.dtype | None, progress: bool) -> tuple[NetworkInputs, torch.Tensor] | None:
    """A set's network inputs (conv features on the fast path) and its labels as a tensor."""
    if images is None:
        return None
    made = network_inputs(model, images, cache=fast, mean=config.mean, batch_size=config.eval_batch_size,
                          device=device, autocast=dtype, progress=progress)
    return made, torch.as_tensor(np.array(labels), dtype=torch.long)


def _train_epoch(model, optimizer, inputs: NetworkInputs, labels: torch.Tensor, order: torch.Tensor, config,
                 augment_fn, augment_rng, device, dtype, desc, progress, scheduler=None) -> tuple[float, float]:
    model.train()
    total_loss, correct, seen = 0.0, 0, 0
    n = len(order) - len(order) % config.batch_size if config.drop_last else len(order)
    with tqdm(total=n, desc=desc, unit="img", disable=not progress, leave=False) as bar:
        for part in batch_slices(n, config.batch_size):
            index = order[part]
            y = labels[index].to(device)
            with autocast_context(device, dtype):
                logits = inputs.forward(model, index, device=device, augment_fn=augment_fn, rng=augment_rng)
            loss = nn.functional.cross_entropy(logits.float(), y)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            if scheduler is not None:
                scheduler.step()
            total_loss += loss.item() * len(index)
            correct += int((logits.argmax(1) == y).sum())
            seen += len(index)
            bar.update(len(index))
            bar.set_postfix(loss=f"{loss.item():.4f}")
    return (total_loss / seen, correct / seen) if seen else (math.nan, math.nan)


def _evaluate_sets(model, inputs: dict, config: TrainConfig, device: torch.device, dtype: torch.dtype | None,
                   history: History) -> None:
    """Loss and accuracy of the validation and test sets (evaluation mode) appended to ``history``."""
    for name, losses, accuracies in (("val", history.val_loss, history.val_acc),
                                     ("test", history.test_loss, history.test_acc)):
        if inputs[name] is not None:
            made, labels = inputs[name]
            loss, acc = _loss_acc(inputs_logits(model, made, config.eval_batch_size, device, dtype), labels)
            losses.append(loss)
            accuracies.append(acc)


def _loss_acc(logits: torch.Tensor, labels: torch.Tensor) -> tuple[float, float]:
    if len(labels) == 0:
        return math.nan, math.nan
    loss = nn.functional.cross_entropy(logits, labels.to(logits.device)).item()
    return loss, (logits.argmax(1).cpu() == labels.cpu()).float().mean().item()


# ---------------------------------------------------------------------------------- checkpoints

def _config_key(config: TrainConfig) -> dict:
    """The settings a checkpoint must share with a run to be resumed by it."""
    key = asdict(config)
    for name in ("checkpoint_dir", "epochs", "eval_batch_size"):
        key.pop(name)
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in key.items()}


def _write_checkpoint(config, model, optimizer, shuffle, history, epochs_done, augment_rng, scheduler=None) -> None:
    state = {
        "scheduler": scheduler.state_dict() if scheduler is not None else {},
        "format": "handoverlib.checkpoint/1", "epochs_done": epochs_done, "config": _config_key(config),
        "model": model.state_dict(), "optimizer": optimizer.state_dict(),
        "torch_rng": torch.get_rng_state(), "shuffle_rng": shuffle.get_state(),
        "augment_rng": _plain(augment_rng.bit_generator.state),
        "history": {k: v for k, v in asdict(history).items() if isinstance(v, list)},
    }
    with atomic_write(config.checkpoint_dir / CHECKPOINT_NAME) as file:
        torch.save(state, file)
    log.debug("checkpoint after epoch %d written to %s", epochs_done, config.checkpoint_dir)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.integer):
        return int(value)
    return value


def _resume(config, model, optimizer, shuffle, augment_rng, history, scheduler=None) -> int:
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
    if scheduler is not None and state.get("scheduler"):
        scheduler.load_state_dict(state["scheduler"])
    torch.set_rng_state(state["torch_rng"])
    shuffle.set_state(state["shuffle_rng"])
    augment_rng.bit_generator.state = state["augment_rng"]
    for name, values in state["history"].items():
        getattr(history, name).extend(values)
    log.info("resuming from %s after epoch %d", path, state["epochs_done"])
    return int(state["epochs_done"])


__all__ = ["CHECKPOINT_NAME", "History", "TrainConfig", "set_dropout", "train"]
