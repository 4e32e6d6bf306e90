"""Running the network without gradients: conv features, the inputs of the trainable part, predictions.

The inputs of the trainable part
--------------------------------
With the thesis's setting (only fc6, fc7, fc8 and the head train) the output of the convolutional
part for an image never changes during training, so it needs computing once, not once per epoch.
:func:`network_inputs` is that one step: given a network and images it returns
:class:`NetworkInputs`, what the trainable part of that network consumes: the flattened pool5
features (N, 9216) when every conv layer is frozen, the images themselves otherwise (converted
batch by batch, so that augmentation can still act on them). :meth:`NetworkInputs.forward` runs
the network from there: the fully connected part on features, the whole network on images.
Training (:func:`~handoverlib.classification.training.train`), :func:`predict_proba` and the
experiments (:mod:`handoverlib.classification.experiments`) all take either, so none of them
branches on which it is.
"""
from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from handoverlib.classification.constants import BVLC_MEAN_BGR
from handoverlib.classification.alexnet import AlexNet, features_frozen, images_to_tensor
from handoverlib.classification.devices import autocast_context, resolve_autocast, resolve_device

log = logging.getLogger(__name__)

Mean = tuple[float, float, float] | None
AugmentFn = Callable[[np.ndarray, np.random.Generator], np.ndarray]
"""``augment_fn(images, rng) -> images``: a batch (B, H, W, 3) in, a batch of the same shape out."""


def batch_slices(n: int, size: int) -> Iterator[slice]:
    """Consecutive slices of at most ``size`` covering ``range(n)``."""
    for start in range(0, n, size):
        yield slice(start, min(n, start + size))


def _model_device(model: nn.Module, device: str | torch.device | None) -> torch.device:
    return next(model.parameters()).device if device is None else resolve_device(device)


def extract_features(model: AlexNet, images: np.ndarray, *, batch_size: int = 64, mean: Mean = BVLC_MEAN_BGR,
                     device: str | torch.device = "cpu", autocast: torch.dtype | None = None,
                     progress: bool = False) -> torch.Tensor:
    """The flattened pool5 features (N, 9216), float32 on ``device``, of uint8 RG-D images.

    Parameters
    ----------
    model : AlexNet
        On ``device``; its ``forward_features`` is run without gradients (the conv part has no
        dropout, so training and evaluation modes agree).
    images : ndarray
        (N, 227, 227, 3), see :func:`handoverlib.classification.alexnet.images_to_tensor`.
    batch_size, mean, device, autocast, progress
        Batch size, mean subtraction, device, autocast dtype (``None``: float32), a tqdm bar.
    """
    device = torch.device(device)
    out = torch.empty((len(images), 0), dtype=torch.float32, device=device)
    chunks = []
    label = getattr(model, "feature_name", "conv features")
    with torch.no_grad(), tqdm(total=len(images), desc=label, unit="img", disable=not progress, leave=False) as bar:
        for part in batch_slices(len(images), batch_size):
            x = images_to_tensor(images[part], mean).to(device)
            with autocast_context(device, autocast):
                chunks.append(model.forward_features(x).float())
            bar.update(part.stop - part.start)
    return torch.cat(chunks) if chunks else out


# ------------------------------------------------------------------------ the trainable part's inputs

@dataclass(frozen=True, eq=False)
class NetworkInputs:
    """What the trainable part of a network consumes for a set of images (see the module docstring).

    Made by :func:`network_inputs`; index it with rows (``inputs[rows]``) for a subset.

    Attributes
    ----------
    data : torch.Tensor or ndarray
        ``kind == "features"``: pool5 features (N, 9216), float32, on the device that computed
        them. ``kind == "images"``: uint8 RG-D images (N, H, W, 3), OpenCV channel order.
    kind : {"features", "images"}
        Which of the two ``data`` holds.
    mean : tuple of 3 floats or None
        The per-channel mean subtracted from the images (before the conv pass, for features).
    seconds : float
        Wall time of the conv pass that made the features, s (0 for images).
    """

    data: torch.Tensor | np.ndarray = field(repr=False)
    kind: Literal["features", "images"]
    mean: Mean = BVLC_MEAN_BGR
    seconds: float = 0.0

    @classmethod
    def of_images(cls, images: np.ndarray, mean: Mean = BVLC_MEAN_BGR) -> NetworkInputs:
        """Images as they are: the inputs of a network whose conv layers train."""
        return cls(np.asarray(images), "images", mean)

    @property
    def is_features(self) -> bool:
        """True when :attr:`data` holds conv features (the conv part is not run again)."""
        return self.kind == "features"

    def __len__(self) -> int:
        return len(self.data)

    def __getitem__(self, rows) -> NetworkInputs:
        """The inputs of the images at ``rows`` (int array, boolean mask or slice)."""
        return replace(self, data=self._take(rows))

    def to(self, device: str | torch.device) -> NetworkInputs:
        """Features moved to ``device`` (images stay where they are: they go batch by batch)."""
        if not self.is_features:
            return self
        return replace(self, data=self.data.to(device=device, dtype=torch.float32))

    def _take(self, rows):
        if isinstance(rows, slice):
            return self.data[rows]
        if self.is_features:
            return self.data[torch.as_tensor(rows, device=self.data.device)]
        return self.data[np.asarray(rows)]

    def forward(self, model: AlexNet, rows=slice(None), *, device: torch.device,
                augment_fn: AugmentFn | None = None, rng: np.random.Generator | None = None) -> torch.Tensor:
        """Logits (B, n_classes) of the images at ``rows``: the fully connected part of ``model``
        on their features, or the whole network on the images (augmented by ``augment_fn(batch,
        rng)`` when given), on ``device``. Gradients, mode and autocast are the caller's."""
        if self.is_features:
            if augment_fn is not None:
                raise ValueError("augment_fn needs images, not conv features")
            return model.forward_head(self._take(rows).to(device))
        batch = self._take(rows)
        if augment_fn is not None:
            batch = augment_fn(batch, rng)
        return model(images_to_tensor(batch, self.mean).to(device))


def network_inputs(model: AlexNet, images: np.ndarray | NetworkInputs, *, cache: bool = True,
                   mean: Mean = BVLC_MEAN_BGR, batch_size: int = 64, device: str | torch.device | None = None,
                   autocast: torch.dtype | None = None, progress: bool = False) -> NetworkInputs:
    """Turn images into what the trainable part of ``model`` consumes, once.

    Parameters
    ----------
    model : AlexNet
        The network, on ``device``; its ``requires_grad`` flags say which layers train
        (:func:`~handoverlib.classification.alexnet.set_trainable`).
    images : ndarray or NetworkInputs
        uint8 RG-D images (N, 227, 227, 3), OpenCV channel order (depth, green, red). Inputs
        that already hold features are returned as they are (moved to ``device``); image inputs
        are treated as their images with their own ``mean``.
    cache : bool
        Allow the conv pass; False keeps the images (e.g. to augment every batch).
    mean : tuple of 3 floats or None
        Per-channel mean subtracted from the images (:func:`~handoverlib.classification.alexnet.images_to_tensor`).
    batch_size : int
        Images per conv forward pass.
    device : str or torch.device, optional
        Where the features are computed and kept; default: where the model's parameters are.
    autocast : torch.dtype, optional
        Autocast dtype of the conv pass (``None``: float32).
    progress : bool
        A tqdm bar over the conv pass.

    Returns
    -------
    NetworkInputs
        The conv features (``kind="features"``) when ``cache`` and every conv layer of ``model``
        is frozen; the images (``kind="images"``) otherwise.
    """
    device = _model_device(model, device)
    if isinstance(images, NetworkInputs):
        if images.is_features:
            return images.to(device)
        images, mean = images.data, images.mean
    if not (cache and features_frozen(model)):
        return NetworkInputs.of_images(images, mean)
    started = time.perf_counter()
    features = extract_features(model, images, batch_size=batch_size, mean=mean, device=device, autocast=autocast,
                                progress=progress)
    return NetworkInputs(features, "features", mean, time.perf_counter() - started)


def inputs_logits(model: AlexNet, inputs: NetworkInputs, batch_size: int, device: torch.device,
                  dtype: torch.dtype | None, progress: bool = False) -> torch.Tensor:
    """Logits (N, n_classes), float32, of ``inputs`` in evaluation mode without gradients (the
    model's mode is restored)."""
    was_training = model.training
    model.eval()
    chunks = []
    try:
        with torch.no_grad(), tqdm(total=len(inputs), desc="predict", unit="img", disable=not progress,
                                   leave=False) as bar:
            for part in batch_slices(len(inputs), batch_size):
                with autocast_context(device, dtype):
                    chunks.append(inputs.forward(model, part, device=device).float())
                bar.update(part.stop - part.start)
    finally:
        model.train(was_training)
    return torch.cat(chunks) if chunks else torch.empty((0, model.n_classes), device=device)


# ------------------------------------------------------------------------------------ prediction

def predict_proba(model: AlexNet, images: np.ndarray | NetworkInputs, batch_size: int = 64, *,
                  mean: Mean = BVLC_MEAN_BGR, device: str | torch.device | None = None, autocast: str = "off",
                  progress: bool = False) -> np.ndarray:
    """Class probabilities (N, n_classes) of images (evaluation mode, softmax of the logits).

    Parameters
    ----------
    model : AlexNet
        The trained network (its training mode is restored afterwards).
    images : ndarray or NetworkInputs
        (N, 227, 227, 3) uint8, OpenCV channel order (depth, green, red), or their
        :func:`network_inputs` (with features only the fully connected layers run).
    batch_size : int
        Images per forward pass.
    mean : tuple or None
        The mean subtraction the model was trained with (for an ndarray of images).
    device : str, optional
        Default: where the model's parameters are.
    autocast : {"off", "bfloat16", "auto"}
        As in :class:`~handoverlib.classification.training.TrainConfig`.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    ndarray
        float32, (N, n_classes), rows summing to 1.
    """
    inputs = images if isinstance(images, NetworkInputs) else NetworkInputs.of_images(images, mean)
    device = _model_device(model, device)
    dtype = resolve_autocast(autocast, device, full_network=not inputs.is_features)
    logits = inputs_logits(model, inputs.to(device), batch_size, device, dtype, progress)
    return torch.softmax(logits, dim=1).cpu().numpy()


def predict(model: AlexNet, images: np.ndarray | NetworkInputs, batch_size: int = 64, **kwargs) -> np.ndarray:
    """Predicted class indices (N,) of images; ``kwargs`` as :func:`predict_proba`."""
    return predict_proba(model, images, batch_size, **kwargs).argmax(axis=1)


__all__ = ["AugmentFn", "NetworkInputs", "batch_slices", "extract_features", "inputs_logits", "network_inputs",
           "predict", "predict_proba"]
