"""A compact CNN trained end to end on the CPU: a stronger learner than the thesis's AlexNet trained from scratch.

The thesis fine-tuned ImageNet's AlexNet; from scratch on a laptop's CPU only AlexNet's fully
connected layers can be trained, on random conv features, and those do not carry the shape of
a new object (see the classification report's methods table). :class:`CompactNet` is small
enough to train every layer in seconds: four convolution blocks at a quarter of the prepared
image's resolution, global max and mean pooling, one linear layer.

Input: the same RG-D images as AlexNet (``uint8`` (N, 227, 227, 3), OpenCV channel order: depth
where blue was, green, red), as float tensors with the training's per-channel mean subtracted
(:func:`~handoverlib.classification.alexnet.images_to_tensor`). The network first takes each
image's median off every channel, so the paper's tone, the exposure and the table's depth level
do not reach the filters, only what differs from the background does.

:func:`augment_batch` is the on-the-fly augmentation it trains with (rotation, flips, scale,
shift, the green and red channels swapped or merged, gain, offset, noise): each epoch sees other
images, which a frozen-feature network cannot use.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from handoverlib.classification.model_schema import UNSAVED, ModelSpec, bad, check_dropout, check_n_classes, is_int
from handoverlib.classification.weights import check_state_dict
from handoverlib.errors import WeightsError

DEFAULT_WIDTHS: tuple[int, ...] = (16, 32, 64, 96)
DEFAULT_INPUT_SIZE = 96
MAX_WIDTH = 1024
MAX_INPUT_SIZE = 512


class CompactNet(nn.Module):
    """Four convolution blocks, global max + mean pooling and a linear head.

    Parameters
    ----------
    n_classes : int
        Outputs.
    dropout : float
        Dropout before the head.
    widths : sequence of int
        Channels of each convolution block (the first is 5x5 with stride 2, the others 3x3,
        the middle ones followed by 2x2 max pooling).
    input_size : int
        Side the images are resized to (area averaging) before the first block, px.
    seed : int, optional
        Seeds the initialisation (the global torch RNG is left as it was).

    Attributes
    ----------
    n_classes, widths, input_size
        As given; a model file stores them.
    """

    def __init__(self, n_classes: int, dropout: float = 0.3, *, widths: Sequence[int] = DEFAULT_WIDTHS,
                 input_size: int = DEFAULT_INPUT_SIZE, seed: int | None = 0):
        super().__init__()
        if n_classes < 1 or not widths or min(widths) < 1 or input_size < 16:
            raise ValueError(f"CompactNet needs n_classes >= 1, widths >= 1 and input_size >= 16 "
                             f"(got {n_classes}, {list(widths)}, {input_size})")
        self.n_classes, self.widths, self.input_size = int(n_classes), tuple(int(w) for w in widths), int(input_size)
        with torch.random.fork_rng(devices=[]):
            if seed is not None:
                torch.manual_seed(seed)
            layers: list[nn.Module] = []
            channels = 3
            for i, width in enumerate(self.widths):
                first = i == 0
                layers += [nn.Conv2d(channels, width, 5 if first else 3, stride=2 if first else 1,
                                     padding=2 if first else 1, bias=False),
                           nn.BatchNorm2d(width), nn.ReLU(inplace=True)]
                if 0 < i < len(self.widths) - 1:
                    layers.append(nn.MaxPool2d(2))
                channels = width
            self.body = nn.Sequential(*layers)
            self.drop = nn.Dropout(dropout)
            self.head = nn.Linear(2 * channels, self.n_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (N, n_classes) of images (N, 3, H, W), float, per-channel mean already subtracted."""
        if x.shape[-1] != self.input_size or x.shape[-2] != self.input_size:
            x = F.interpolate(x, size=(self.input_size, self.input_size), mode="area")
        x = x / 255.0
        # each image's own background level off every channel (paper tone, exposure, table depth)
        x = x - x.flatten(2).median(dim=2).values[..., None, None]
        h = self.body(x * 4.0)
        return self.head(self.drop(torch.cat([h.amax(dim=(2, 3)), h.mean(dim=(2, 3))], dim=1)))


def augment_batch(batch: np.ndarray, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
    """On-the-fly augmentation of a batch of RG-D images (``uint8`` (N, H, W, 3), channel 0 = depth).

    With ``size``, each image is first resized to ``size`` x ``size`` (area averaging, as the
    network does to its input), so the augmentation works on the pixels the network sees.

    Per image: a rotation (any angle), a flip, a scale of 0.85-1.15 and a shift of up to 10% of
    the side (the corners filled by reflection, never black), then the green and red channels
    swapped (half the images) or both replaced by their mean (30%), a gain of 0.75-1.25 and an
    offset of +-30 grey levels per channel, and Gaussian noise (std 4). Depth stays channel 0.
    """
    if size is not None and batch.shape[1:3] != (size, size):
        batch = np.stack([cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA) for image in batch])
    out = np.empty_like(batch)
    n, rows, cols = batch.shape[:3]
    for i in range(n):
        angle, scale = rng.uniform(-180, 180), rng.uniform(0.85, 1.15)
        M = cv2.getRotationMatrix2D(((cols - 1) / 2, (rows - 1) / 2), angle, scale)
        M[:, 2] += rng.uniform(-0.1, 0.1, 2) * (cols, rows)
        image = cv2.warpAffine(batch[i], M, (cols, rows), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        if rng.random() < 0.5:
            image = image[:, ::-1]
        image = image.astype(np.float32)
        if rng.random() < 0.5:
            image = image[..., [0, 2, 1]]
        if rng.random() < 0.3:
            image[..., 1:] = image[..., 1:].mean(axis=2, keepdims=True)
        image = image * rng.uniform(0.75, 1.25, 3) + rng.uniform(-30, 30, 3)
        image += rng.normal(0, 4, image.shape).astype(np.float32)
        out[i] = np.clip(image, 0, 255).astype(np.uint8)
    return out


def state_dict_shapes(n_classes: int, widths: Sequence[int]) -> dict[str, tuple[int, ...]]:
    """Name -> shape of every entry of a :class:`CompactNet`'s state dict (for checking a model file)."""
    net = CompactNet(n_classes, widths=widths, seed=None)
    return {k: tuple(v.shape) for k, v in net.state_dict().items()}


def build_compact(n_classes: int, *, dropout: float = 0.3, seed: int = 0, widths: Sequence[int] = DEFAULT_WIDTHS,
                  input_size: int = DEFAULT_INPUT_SIZE) -> CompactNet:
    """A freshly initialised :class:`CompactNet` (every layer trains)."""
    return CompactNet(n_classes, dropout, widths=widths, input_size=input_size, seed=seed)


__all__ = ["CompactNet", "DEFAULT_INPUT_SIZE", "DEFAULT_WIDTHS", "augment_batch", "build_compact", "state_dict_shapes"]


# ----------------------------------------------------------------------------- model files
def _describe(model: CompactNet) -> dict:
    return {"widths": list(model.widths), "input_size": model.input_size, "dropout": float(model.drop.p)}


def _check_architecture(payload) -> tuple[int, tuple[int, ...], int, float]:
    """``n_classes``, ``widths``, ``input_size`` and ``dropout`` of a compact model file, typed and bounded."""
    n_classes, widths, size = check_n_classes(payload["n_classes"]), payload["widths"], payload["input_size"]
    if (not isinstance(widths, (list, tuple)) or not 1 <= len(widths) <= 8
            or not all(is_int(w) and 1 <= w <= MAX_WIDTH for w in widths)):
        raise bad("widths", f"a list of 1 to 8 ints from 1 to {MAX_WIDTH}", widths)
    if not is_int(size) or not 16 <= size <= MAX_INPUT_SIZE:
        raise bad("input_size", f"an int from 16 to {MAX_INPUT_SIZE}", size)
    return n_classes, tuple(widths), size, check_dropout(payload["dropout"])


def _build(path: Path, payload, values) -> CompactNet:
    n_classes, widths, size, dropout = values
    expected = {k: v for k, v in state_dict_shapes(n_classes, widths).items() if not k.endswith(UNSAVED)}
    check_state_dict(payload["state_dict"], expected, path, complete=True)
    model = CompactNet(n_classes, dropout, widths=widths, input_size=size, seed=None)
    missing, _ = model.load_state_dict(payload["state_dict"], strict=False)
    if any(not k.endswith(UNSAVED) for k in missing):
        raise WeightsError(f"{path}: weights do not fit the stored architecture (missing {missing[:3]})")
    return model


MODEL_SPEC = ModelSpec("handoverlib.classification.compact/1", CompactNet,
                       ("format", "state_dict", "n_classes", "widths", "input_size", "dropout", "classes",
                        "class_objects", "preprocessing"), _describe, _check_architecture, _build)
"""A :class:`CompactNet` model file."""
