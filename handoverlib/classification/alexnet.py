"""The original AlexNet (Krizhevsky et al. 2012, caffe ``bvlc_alexnet``) plus the thesis's handover head.

The network of the thesis (section 3.4.2, Fig 3.8) is AlexNet run serially on one device with one new
fully connected layer, ``head``, whose size is the number of handover classes. The layers keep
the original sizes and the two-group structure of conv2, conv4 and conv5 (``groups=2``), so the
ImageNet weights of ``bvlc_alexnet`` load unchanged:

=====  ===========================================  ===============
layer  operation                                    output (227 in)
=====  ===========================================  ===============
conv1  96 x 11x11 stride 4, ReLU, LRN, maxpool 3/2  96 x 27 x 27
conv2  256 x 5x5 pad 2 groups 2, ReLU, LRN, pool    256 x 13 x 13
conv3  384 x 3x3 pad 1, ReLU                        384 x 13 x 13
conv4  384 x 3x3 pad 1 groups 2, ReLU               384 x 13 x 13
conv5  256 x 3x3 pad 1 groups 2, ReLU, maxpool      256 x 6 x 6 = 9216
fc6    4096, ReLU, dropout                          4096
fc7    4096, ReLU, dropout                          4096
fc8    1000, ReLU                                   1000
head   n_classes (logits; softmax in the loss)      n_classes
=====  ===========================================  ===============

LRN uses caffe's values (local_size 5, alpha 1e-4, beta 0.75, k 1); PyTorch's
:class:`~torch.nn.LocalResponseNorm` divides alpha by the size like caffe, which is the TF port's
``depth_radius=2, alpha=2e-5``.

The thesis text does not name the nonlinearity between fc8 and the head; the thesis author's final
training script (``src/classification/__main__.py`` of ``ximonsson/robot-human-handovers``) applies
a ReLU to the 1000 fc8 outputs before the new layer (an earlier version used a softmax there), and
the text says all layers use ReLU, so :class:`AlexNet` uses a ReLU (``fc8_activation="relu"``;
``"softmax"`` and ``"none"`` are switches for the other readings).

Two differences of the author's TF code from the original, *not* followed here: conv1 there uses
``SAME`` padding (57x57 instead of 55x55 after conv1), and its ``train_layers`` list does not
actually freeze the conv layers (TF1 ``get_variable(..., trainable=...)`` on a reused variable is
ignored), so all layers were trained although fc6, fc7, fc8 (and the head) were meant to be.

Input: float tensors (N, 3, 227, 227) made by :func:`images_to_tensor` from the uint8 RG-D images
of the dataset stage (OpenCV channel order: 0 = normalised depth in place of blue, 1 = green,
2 = red) with the caffe BGR mean subtracted at the same channel positions.

Reading pretrained weight files is :mod:`handoverlib.classification.weights`.
"""
from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import torch
from torch import nn

from handoverlib.classification.constants import (BVLC_MEAN_BGR, CONV_LAYERS, FC_LAYERS, FEATURES, INPUT_SIZE, LAYERS,
                                                  THESIS_TRAINABLE)
from handoverlib.classification.model_schema import ModelSpec, bad, check_dropout, check_n_classes, is_int
from handoverlib.classification.weights import check_state_dict, load_weights, state_dict_shapes
from handoverlib.errors import WeightsError

log = logging.getLogger(__name__)

#: Weight initialisations of :class:`AlexNet` (see :meth:`AlexNet.reset_parameters`).
INITS = ("krizhevsky", "he")
PIXEL_SPREAD = 50.0          # typical standard deviation of mean-subtracted 0-255 pixels


class AlexNet(nn.Module):
    """The original AlexNet with the thesis's extra fully connected layer.

    Parameters
    ----------
    n_classes : int
        Outputs of the new ``head`` layer (the number of handover classes, 2 in the thesis).
    dropout : float
        Drop probability after fc6 and fc7 (0.5 as in AlexNet and the thesis).
    fc_sizes : tuple of int
        Widths of fc6, fc7, fc8. The default is the original (4096, 4096, 1000); smaller values
        only serve fast tests (ImageNet weights then no longer fit).
    fc8_activation : {"relu", "softmax", "none"}
        What sits between fc8 and the head (see the module docstring).
    seed : int, optional
        Seed of the weight initialisation; ``None`` draws from torch's global generator.

    Attributes
    ----------
    pretrained : bool
        True once :func:`~handoverlib.classification.weights.load_weights` loaded weights into the network.
    weights_source : str or None
        The file the weights came from.

    Notes
    -----
    Initialisation follows Krizhevsky et al.: weights N(0, 0.01), biases 1 in conv2, conv4, conv5,
    fc6, fc7 and 0 elsewhere; the head gets Glorot-uniform weights and zero biases (TF's default,
    as in the thesis author's code).
    """

    def __init__(self, n_classes: int, dropout: float = 0.5, *, fc_sizes: tuple[int, int, int] = (4096, 4096, 1000),
                 fc8_activation: str = "relu", seed: int | None = None, init: str = "krizhevsky") -> None:
        super().__init__()
        if init not in INITS:
            raise ValueError(f"init must be one of {INITS}, got {init!r}")
        self.init = init
        if n_classes < 1:
            raise ValueError(f"n_classes must be at least 1, got {n_classes}")
        if fc8_activation not in ("relu", "softmax", "none"):
            raise ValueError(f"fc8_activation must be 'relu', 'softmax' or 'none', got {fc8_activation!r}")
        self.n_classes = int(n_classes)
        self.fc_sizes = tuple(int(s) for s in fc_sizes)
        self.fc8_activation = fc8_activation
        # torch's layer constructors draw a default initialisation from the global RNG; with a
        # seed that draw happens on a forked RNG, so building a seeded network changes no global state
        with torch.random.fork_rng(devices=[], enabled=seed is not None):
            self._build_layers(dropout)
        self.pretrained = False
        self.weights_source: str | None = None
        self.reset_parameters(seed)

    def _build_layers(self, dropout: float) -> None:
        self.conv1 = nn.Conv2d(3, 96, 11, stride=4)
        self.conv2 = nn.Conv2d(96, 256, 5, padding=2, groups=2)
        self.conv3 = nn.Conv2d(256, 384, 3, padding=1)
        self.conv4 = nn.Conv2d(384, 384, 3, padding=1, groups=2)
        self.conv5 = nn.Conv2d(384, 256, 3, padding=1, groups=2)
        self.norm = nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75, k=1.0)
        self.pool = nn.MaxPool2d(3, stride=2)
        f6, f7, f8 = self.fc_sizes
        self.fc6 = nn.Linear(FEATURES, f6)
        self.drop6 = nn.Dropout(dropout)
        self.fc7 = nn.Linear(f6, f7)
        self.drop7 = nn.Dropout(dropout)
        self.fc8 = nn.Linear(f7, f8)
        self.head = nn.Linear(f8, self.n_classes)

    def reset_parameters(self, seed: int | None = None) -> None:
        """Initialise every layer the way Krizhevsky et al. did (head: Glorot uniform), or, with
        ``init="he"``, He et al.'s N(0, 2 / fan_in) and zero biases.

        Krizhevsky's N(0, 0.01) shrinks the signal layer after layer: untrained, the pool5 features
        of every image are nearly the same, so frozen random conv layers (training from scratch
        with the thesis's trainable layers) carry nothing to learn from. He's scaling keeps them
        informative random features.

        Parameters
        ----------
        seed : int, optional
            Seed of a private generator; ``None`` uses torch's global generator.
        """
        gen = None if seed is None else torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            for name in CONV_LAYERS + FC_LAYERS:
                layer = getattr(self, name)
                if self.init == "he":
                    # inputs are pixels minus the mean (spread ~50), not unit-variance: conv1 takes that
                    # out so that every layer's output, the logits included, starts near unit scale
                    gain = 1.0 / PIXEL_SPREAD if name == "conv1" else 1.0
                    layer.weight.normal_(0.0, gain * math.sqrt(2.0 / layer.weight[0].numel()), generator=gen)
                    layer.bias.zero_()
                else:
                    layer.weight.normal_(0.0, 0.01, generator=gen)
                    layer.bias.fill_(1.0 if name in ("conv2", "conv4", "conv5", "fc6", "fc7") else 0.0)
            bound = math.sqrt(6.0 / (self.head.in_features + self.head.out_features))
            self.head.weight.uniform_(-bound, bound, generator=gen)
            self.head.bias.zero_()
        self.pretrained = False
        self.weights_source = None

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        """The convolutional part: images (N, 3, 227, 227) to flattened pool5 features (N, 9216)."""
        x = self.pool(self.norm(torch.relu(self.conv1(x))))
        x = self.pool(self.norm(torch.relu(self.conv2(x))))
        x = torch.relu(self.conv3(x))
        x = torch.relu(self.conv4(x))
        x = self.pool(torch.relu(self.conv5(x)))
        return torch.flatten(x, 1)

    def forward_head(self, features: torch.Tensor) -> torch.Tensor:
        """The fully connected part: pool5 features (N, 9216) to class logits (N, n_classes)."""
        x = self.drop6(torch.relu(self.fc6(features)))
        x = self.drop7(torch.relu(self.fc7(x)))
        x = self.fc8(x)
        if self.fc8_activation == "relu":
            x = torch.relu(x)
        elif self.fc8_activation == "softmax":
            x = torch.softmax(x, dim=1)
        return self.head(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Class logits (N, n_classes) of images (N, 3, 227, 227)."""
        return self.forward_head(self.forward_features(x))

    def layer(self, name: str) -> nn.Module:
        """The layer called ``name`` (one of :data:`LAYERS`)."""
        if name not in LAYERS:
            raise ValueError(f"unknown layer {name!r}; the layers are {', '.join(LAYERS)}")
        return getattr(self, name)


def images_to_tensor(images: np.ndarray, mean: tuple[float, float, float] | None = BVLC_MEAN_BGR) -> torch.Tensor:
    """uint8 RG-D images (N, H, W, 3) to the network's float input (N, 3, H, W).

    Parameters
    ----------
    images : ndarray
        (N, H, W, 3) or one (H, W, 3) image, uint8 or float in 0..255, OpenCV channel order
        (0 = depth in place of blue, 1 = green, 2 = red). The channel order is kept.
    mean : tuple of 3 floats or None
        Subtracted per channel position; the default is caffe's BGR ImageNet mean
        (:data:`BVLC_MEAN_BGR`), ``None`` subtracts nothing (the thesis author's code).

    Returns
    -------
    torch.Tensor
        float32, (N, 3, H, W), contiguous.
    """
    array = np.asarray(images)
    if array.ndim == 3:
        array = array[None]
    if array.ndim != 4 or array.shape[-1] != 3:
        raise ValueError(f"images must be (N, H, W, 3), got shape {array.shape}")
    tensor = torch.from_numpy(np.ascontiguousarray(array)).permute(0, 3, 1, 2).to(torch.float32)
    if mean is not None:
        tensor = tensor - torch.tensor(mean, dtype=torch.float32).view(1, 3, 1, 1)
    return tensor.contiguous()


def set_trainable(model: nn.Module, layers: Iterable[str] | str = THESIS_TRAINABLE) -> list[str]:
    """Freeze every layer except ``layers``.

    Parameters
    ----------
    model : AlexNet
        The network (changed in place: ``requires_grad`` of each parameter).
    layers : iterable of str or "all"
        Layer names out of :data:`LAYERS` to train, or ``"all"``.

    Returns
    -------
    list of str
        Names of the trainable parameters (``"fc6.weight"``, ...).
    """
    chosen = set(LAYERS) if layers == "all" else set([layers] if isinstance(layers, str) else layers)
    unknown = chosen - set(LAYERS)
    if unknown:
        raise ValueError(f"unknown layers {sorted(unknown)}; the layers are {', '.join(LAYERS)} (or 'all')")
    names = []
    for name, param in model.named_parameters():
        param.requires_grad_(name.split(".")[0] in chosen)
        if param.requires_grad:
            names.append(name)
    log.info("trainable layers: %s (%d parameters)", ", ".join(sorted(chosen, key=LAYERS.index)),
             sum(p.numel() for p in model.parameters() if p.requires_grad))
    return names


def features_frozen(model: nn.Module) -> bool:
    """True when the features ``model`` computes before its head do not learn: an AlexNet none of
    whose convolutional parameters requires a gradient, or a model with fixed features (the
    descriptor model's ``fixed_features``)."""
    if getattr(model, "fixed_features", False):
        return True
    if not all(hasattr(model, name) for name in CONV_LAYERS):
        return False
    return all(not p.requires_grad for name in CONV_LAYERS for p in getattr(model, name).parameters())


def build_alexnet(n_classes: int, weights: str | Path | None = None, *,
                  trainable: Iterable[str] | str = THESIS_TRAINABLE,
                  dropout: float = 0.5, seed: int | None = 0, **kwargs) -> AlexNet:
    """An :class:`AlexNet` with ImageNet weights loaded (when given) and the chosen layers trainable.

    Parameters
    ----------
    n_classes : int
        Number of handover classes.
    weights : path, optional
        A ``bvlc_alexnet.npy`` or a torch state dict (see
        :func:`handoverlib.classification.weights.load_weights`). Without it the
        network trains from scratch, which is logged as a warning.
    trainable : iterable of str or "all"
        Passed to :func:`set_trainable`.
    dropout, seed, **kwargs
        Passed to :class:`AlexNet`.
    """

    model = AlexNet(n_classes, dropout, seed=seed, **kwargs)
    if weights is None:
        log.warning("no pretrained weights given: AlexNet trains from scratch (the thesis fine-tuned "
                    "ImageNet weights)")
    else:
        load_weights(model, weights)
    set_trainable(model, trainable)
    return model


def count_parameters(model: nn.Module, trainable_only: bool = False) -> int:
    """Number of parameters of ``model`` (only those requiring a gradient with ``trainable_only``)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad or not trainable_only)


def describe(model: AlexNet) -> str:
    """One line: parameter counts and whether the weights are pretrained."""
    source = f"pretrained from {model.weights_source}" if model.pretrained else "from scratch"
    return (f"AlexNet({model.n_classes} classes): {count_parameters(model):,} parameters, "
            f"{count_parameters(model, True):,} trainable, {source}")


def scale_to_unit_variance(model: AlexNet, images: np.ndarray, mean: tuple[float, float, float] | None = BVLC_MEAN_BGR
                           ) -> dict[str, float]:
    """Rescale every layer, first to last, so that its output on ``images`` has unit spread.

    A data-dependent initialisation (Mishkin & Matas 2016, "All you need is a good init"): for a
    network trained from scratch it puts every layer, the logits included, at unit scale whatever
    the input's, so training starts from a loss near log(n_classes). Returns each layer's factor.
    Pretrained layers should not be rescaled: call it only on a network without loaded weights.
    """
    x = images_to_tensor(images, mean)
    factors = {}
    with torch.no_grad():
        for name in CONV_LAYERS + FC_LAYERS + ("head",):
            layer = getattr(model, name)
            captured = {}
            hook = layer.register_forward_hook(lambda _m, _i, out: captured.setdefault("out", out))
            model.eval()
            model(x)
            hook.remove()
            spread = float(captured["out"].std())
            if spread > 0:
                layer.weight.div_(spread)
                layer.bias.div_(spread)
            factors[name] = spread
    return factors


__all__ = ["AlexNet", "BVLC_MEAN_BGR", "CONV_LAYERS", "FC_LAYERS", "FEATURES", "INITS", "INPUT_SIZE", "LAYERS",
           "THESIS_TRAINABLE", "build_alexnet", "count_parameters", "describe", "features_frozen",
           "images_to_tensor", "scale_to_unit_variance", "set_trainable"]


# ----------------------------------------------------------------------------- model files
MAX_FC_SIZE = 16_384
"""The widest fc6, fc7 or fc8 a model file may describe (four times AlexNet's 4096)."""

_ACTIVATIONS = ("relu", "softmax", "none")


def _describe(model: AlexNet) -> dict:
    return {"fc_sizes": list(model.fc_sizes), "fc8_activation": model.fc8_activation, "dropout": float(model.drop6.p)}


def _check_architecture(payload) -> tuple[int, tuple[int, int, int], str, float]:
    """``n_classes``, ``fc_sizes``, ``fc8_activation`` and ``dropout``, each typed and bounded."""
    n_classes, fc_sizes = check_n_classes(payload["n_classes"]), payload["fc_sizes"]
    if (not isinstance(fc_sizes, (list, tuple)) or len(fc_sizes) != 3
            or not all(is_int(s) and 1 <= s <= MAX_FC_SIZE for s in fc_sizes)):
        raise bad("fc_sizes", f"a list of 3 ints from 1 to {MAX_FC_SIZE} (fc6, fc7, fc8)", fc_sizes)
    if not isinstance(payload["fc8_activation"], str) or payload["fc8_activation"] not in _ACTIVATIONS:
        raise bad("fc8_activation", "one of " + ", ".join(map(repr, _ACTIVATIONS)), payload["fc8_activation"])
    return n_classes, tuple(fc_sizes), payload["fc8_activation"], check_dropout(payload["dropout"])


def _build(path: Path, payload, values) -> AlexNet:
    n_classes, fc_sizes, fc8_activation, dropout = values
    check_state_dict(payload["state_dict"], state_dict_shapes(n_classes, fc_sizes), path, complete=True)
    model = AlexNet(n_classes, dropout, fc_sizes=fc_sizes, fc8_activation=fc8_activation, seed=0)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise WeightsError(f"{path}: weights do not fit the stored architecture ({exc})") from exc
    model.pretrained, model.weights_source = True, str(path)
    return model


MODEL_SPEC = ModelSpec("handoverlib.classification.alexnet/1", AlexNet,
                       ("format", "state_dict", "n_classes", "fc_sizes", "fc8_activation", "dropout", "classes",
                        "class_objects", "preprocessing"), _describe, _check_architecture, _build)
"""An AlexNet model file (its ``format`` tag kept as written by earlier versions)."""
