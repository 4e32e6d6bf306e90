"""A small model on an object's shape descriptors (a baseline learner): :class:`DescriptorNet`.

A reviewer's first question to a network that predicts the handover class from a photograph:
does it beat the object's plain geometry? :class:`DescriptorNet` is a kernel classifier on the
standardised :func:`~handoverlib.rgbd.shape.shape_descriptors` of a prepared RG-D image, that
trains, saves and predicts like the networks (``classification.learner: descriptors``).
"""
from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import torch
from torch import nn

from handoverlib.classification.constants import BVLC_MEAN_BGR
from handoverlib.classification.model_schema import ModelSpec, bad, check_n_classes, is_int
from handoverlib.classification.weights import check_state_dict
from handoverlib.rgbd.shape import DESCRIPTOR_VERSION, DESCRIPTORS, descriptor_table

log = logging.getLogger(__name__)

KERNEL_FEATURES = 4096
"""The random Fourier features :class:`DescriptorNet` maps the descriptors to (its kernel's
approximation; chosen on the twin, ``docs/research-log.md``)."""


def _signed_log(values: np.ndarray) -> np.ndarray:
    """``sign(v) * log(1 + |v|)``: areas of thousands of px and ratios near 1 on one scale."""
    return np.sign(values) * np.log1p(np.abs(values))


class DescriptorNet(nn.Module):
    """A kernel classifier on standardised shape descriptors, as a network the training loop,
    the model files and ``handover predict`` take like the others.

    :meth:`forward_features` turns images into their descriptors (:func:`~handoverlib.rgbd.shape.shape_descriptors`,
    then ``sign * log1p``; fixed, nothing learns there, so the training loop computes them once);
    :meth:`forward_head` standardises them (:meth:`fit_scaler`), maps them to
    :data:`KERNEL_FEATURES` random Fourier features of a Gaussian (RBF) kernel, and applies one
    linear layer: a kernel logistic regression, trained with an L2 penalty (the training loop's
    ``weight_decay``). What separates a glass from a tool is not one side of a plane in the
    descriptors (a wide cloud is a glass when faint, a spatula's head when dark).

    Parameters
    ----------
    n_classes : int
    mean : tuple of 3 floats or None
        The per-channel mean the images arrive with subtracted
        (:func:`~handoverlib.classification.alexnet.images_to_tensor`); added back to get the
        ``uint8`` image the descriptors are measured on.
    seed : int, optional
        Seeds the random features and the linear layer's initialisation (None: unseeded, as
        when a model file's values replace them).

    Notes
    -----
    The features are ``sqrt(2 / K) * cos(z @ W + b)`` of the standardised descriptors ``z``,
    ``W`` normal with variance ``2 * gamma``, ``b`` uniform in ``[0, 2 pi)``: their dot products
    approximate ``exp(-gamma * |z - z'|^2)`` (Rahimi and Recht, 2007), here with ``gamma`` one
    over the number of descriptors (scikit-learn's ``gamma="scale"`` on standardised inputs).
    """

    fixed_features = True      # the descriptors are computed, not learned: cache them
    feature_name = "shape descriptors"     # what the progress bar of their computation says

    def __init__(self, n_classes: int, mean=BVLC_MEAN_BGR, *, seed: int | None = 0):
        super().__init__()
        self.n_classes = int(n_classes)
        n = len(DESCRIPTORS)
        draw = torch.Generator()
        if seed is None:
            draw.seed()
        else:
            draw.manual_seed(seed)
        self.register_buffer("frequencies", torch.randn(n, KERNEL_FEATURES, generator=draw) * math.sqrt(2.0 / n))
        self.register_buffer("phases", torch.rand(KERNEL_FEATURES, generator=draw) * (2 * math.pi))
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            self.linear = nn.Linear(KERNEL_FEATURES, self.n_classes)
        self.register_buffer("image_mean", torch.tensor(mean if mean is not None else (0.0, 0.0, 0.0),
                                                        dtype=torch.float32))
        self.register_buffer("centre", torch.zeros(n))
        self.register_buffer("scale", torch.ones(n))

    def descriptors(self, images: np.ndarray) -> torch.Tensor:
        """(N, len(DESCRIPTORS)) float32 signed-log descriptors of uint8 images (N, H, W, 3)."""
        return torch.from_numpy(_signed_log(descriptor_table(images).to_numpy(np.float64)).astype(np.float32))

    def fit_scaler(self, images: np.ndarray) -> DescriptorNet:
        """Set the standardisation to the descriptors' mean and std over ``images`` (uint8)."""
        return self.fit_scaler_to(self.descriptors(images))

    def fit_scaler_to(self, descriptors: torch.Tensor) -> DescriptorNet:
        """Set the standardisation to the mean and std of signed-log descriptors already computed
        (N, len(DESCRIPTORS)), e.g. the training loop's cached :meth:`forward_features`."""
        values = torch.as_tensor(descriptors, dtype=torch.float32).cpu()
        if values.ndim != 2 or values.shape[1] != len(DESCRIPTORS) or len(values) < 2:
            raise ValueError(f"expected descriptors of shape (N >= 2, {len(DESCRIPTORS)}), got {tuple(values.shape)}")
        self.centre.copy_(values.mean(0))
        self.scale.copy_(values.std(0).clamp_min(1e-3))
        return self

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        """Descriptors of images (N, 3, H, W), float with ``mean`` subtracted."""
        images = (x.detach().float().cpu() + self.image_mean.cpu().view(1, 3, 1, 1)).round().clamp(0, 255)
        images = images.to(torch.uint8).permute(0, 2, 3, 1).numpy()
        return self.descriptors(images).to(x.device)

    def kernel_features(self, standardised: torch.Tensor) -> torch.Tensor:
        """The random Fourier features (N, :data:`KERNEL_FEATURES`) of standardised descriptors
        (N, len(DESCRIPTORS)): see the class's notes. Float32 even under autocast: the cosine of
        a bfloat16 projection would be off by whole percent."""
        with torch.autocast(device_type=standardised.device.type, enabled=False):
            projection = standardised.float() @ self.frequencies + self.phases
        return math.sqrt(2.0 / KERNEL_FEATURES) * torch.cos(projection)

    def forward_head(self, features: torch.Tensor) -> torch.Tensor:
        """Logits (N, n_classes) of descriptors (N, len(DESCRIPTORS))."""
        return self.linear(self.kernel_features((features - self.centre) / self.scale))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_head(self.forward_features(x))



# ----------------------------------------------------------------------------- model files
def _describe(model: DescriptorNet) -> dict:
    return {"descriptors": list(DESCRIPTORS), "descriptor_version": DESCRIPTOR_VERSION}


def _check_architecture(payload) -> tuple[int]:
    """``n_classes`` of a descriptor model file; its descriptors must be this version's."""
    n_classes = check_n_classes(payload["n_classes"])
    if not is_int(payload["descriptor_version"]) or payload["descriptor_version"] != DESCRIPTOR_VERSION:
        raise bad("descriptor_version", f"{DESCRIPTOR_VERSION}, the way this handoverlib computes the descriptors "
                  "and lays out the model on them (retrain the model: `handover train`)", payload["descriptor_version"])
    if payload["descriptors"] != list(DESCRIPTORS):
        raise bad("descriptors", f"this version's list {list(DESCRIPTORS)} (retrain the model: `handover train`)",
                  payload["descriptors"])
    return (n_classes,)


def _build(path: Path, payload, values) -> DescriptorNet:
    model = DescriptorNet(values[0], seed=None)
    check_state_dict(payload["state_dict"], {k: tuple(v.shape) for k, v in model.state_dict().items()}, path,
                     complete=True)
    model.load_state_dict(payload["state_dict"])
    return model


def _upgrade(path: Path, payload: dict) -> dict:
    """A file that records no version is read as this version's, with a warning."""
    if "descriptor_version" in payload:
        return payload
    log.warning("%s records no descriptor_version: it may have been trained on descriptors computed "
                "differently (the version is recorded since version 2); retrain it if its predictions look wrong", path)
    return {**payload, "descriptor_version": DESCRIPTOR_VERSION}


MODEL_SPEC = ModelSpec("handoverlib.classification.descriptors/1", DescriptorNet,
                       ("format", "state_dict", "n_classes", "descriptors", "descriptor_version", "classes",
                        "class_objects", "preprocessing"), _describe, _check_architecture, _build, _upgrade)
"""A :class:`DescriptorNet` model file."""
