"""The classification stage's settings (:class:`ClassificationConfig`, a profile's
``classification:`` section).

Light on purpose: a profile is read without loading PyTorch (the stage imports it when it runs).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Literal

from handoverlib.classification.constants import LAYERS, THESIS_TRAINABLE
from handoverlib.config import MAX_SEED, Validated
from handoverlib.errors import SettingsError

if TYPE_CHECKING:
    from handoverlib.classification.training import TrainConfig

@dataclass(frozen=True)
class ClassificationConfig(Validated):
    """Settings of the classification stage; the defaults are the thesis's (section 4.2.2).

    ``copies_per_photo`` augmented images are made from every capture; ``balance`` is
    ``"class_and_object"`` (the thesis) or ``"objects"``; ``leakage_free`` splits folds by source
    photograph. ``trainable`` names the layers that learn; ``weights`` is a pretrained AlexNet
    file (none: from scratch, logged); ``init`` the initialisation of what is not loaded
    (``"he"``, the default, keeps frozen random conv layers informative; ``"krizhevsky"`` is
    AlexNet's own). ``impact_steps`` are the numbers of object pairs of the object-impact study.
    """

    copies_per_photo: int = field(default=10, metadata={"min": 1, "max": 200, "doc": "augmented images made from each RG-D photograph"})
    folds: int = field(default=5, metadata={"min": 2, "max": 50, "doc": "cross-validation folds over the training objects' photographs"})
    batch_size: int = field(default=128, metadata={"min": 1, "max": 8192, "doc": "images per optimisation step (thesis: 128)"})
    learning_rate: float = field(default=1e-4, metadata={"above": 0, "max": 1,
        "doc": "Adam's learning rate (thesis: 0.0001; YAML reads 1e-4 as text, write 1.0e-4)"})
    epochs: int = field(default=20, metadata={"min": 1, "max": 10_000, "doc": "passes over the training images per fold (thesis: 20)"})
    dropout: float = field(default=0.5, metadata={"min": 0, "below": 1, "doc": "dropout of fc6 and fc7 (thesis: 0.5)"})
    trainable: tuple[str, ...] | Literal["all"] = field(default=THESIS_TRAINABLE, metadata={
        "doc": "layers that train: a list of names (thesis: [fc6, fc7, fc8, head]) or 'all'"})
    weights: str | None = field(default=None, metadata={
        "doc": "pretrained AlexNet weights file (bvlc_alexnet.npy or a torch state dict); null: from scratch"})
    balance: Literal["class_and_object", "objects"] = field(default="class_and_object", metadata={
        "doc": "class_and_object (the thesis) or objects (as many objects per class)"})
    leakage_free: bool = field(default=True, metadata={
        "doc": "folds split by source photograph (true) or the thesis's split (false)"})
    device: Literal["cpu", "cuda", "auto"] = field(default="cpu", metadata={"doc": "cpu, cuda or auto"})
    autocast: Literal["bfloat16", "off", "auto"] = field(default="auto", metadata={
        "doc": "bfloat16, off or auto (bfloat16 where the CPU runs it faster)"})
    impact_steps: tuple[int, ...] = field(default=(1, 2, 3, 4, 5), metadata={"min": 1, "max": 100,
        "doc": "object-impact study: numbers of object pairs to train on, e.g. [1, 2, 3, 4, 5]"})
    init: Literal["he", "krizhevsky"] = field(default="he", metadata={
        "doc": "initialisation of layers not loaded from weights: he (default) or krizhevsky"})
    leave_one_object_out: bool = field(default=True, metadata={
        "doc": "also score each training object with a network trained without it"})
    seed: int = field(default=0, metadata={"min": 0, "max": MAX_SEED, "doc": "seed of the folds, augmentation and training (default: the profile's)"})
    learner: Literal["alexnet", "compact", "descriptors"] = field(default="alexnet", metadata={
        "doc": "alexnet (the thesis's network), compact (a small CNN trained whole, on-the-fly augmentation) "
               "or descriptors (a kernel model on the object's shape descriptors)"})
    compact_epochs: int = field(default=15, metadata={"min": 1, "max": 10_000, "doc": "epochs of the compact network"})
    compact_learning_rate: float = field(default=0.003, metadata={"above": 0, "max": 1,
        "doc": "peak learning rate of the compact network (one-cycle schedule)"})
    compact_dropout: float = field(default=0.3, metadata={"min": 0, "below": 1, "doc": "dropout of the compact network"})
    compact_input_size: int = field(default=96, metadata={"min": 16, "max": 512,
        "doc": "side the compact network resizes each 227 px image to"})
    descriptor_epochs: int = field(default=80, metadata={"min": 1, "max": 10_000, "doc": "epochs of the descriptor model"})
    descriptor_learning_rate: float = field(default=0.01, metadata={"above": 0, "max": 1,
        "doc": "Adam's learning rate of the descriptor model (batches of at least 128)"})
    descriptor_weight_decay: float = field(default=1e-3, metadata={"min": 0, "max": 10,
        "doc": "L2 penalty of the descriptor model's kernel head, biases included (1 / (C n) of a "
               "kernel logistic regression on n images: C ~ 4 at the default profile's ~256)"})
    jpeg_quality: tuple[int, int] = field(default=(95, 95), metadata={"min": 1, "max": 100,
        "doc": "[lowest, highest] quality of the JPEG round trip of every prepared image (thesis: cv2.imwrite's 95)"})
    methods: tuple[Literal["compact", "alexnet", "linear-probe", "descriptors"], ...] = field(
        default=("compact", "alexnet", "linear-probe", "descriptors"), metadata={
            "doc": "the learners the methods table compares side by side (notebook 03)"})

    SECTION = "classification"

    def check(self):
        if self.trainable != "all":
            unknown = [layer for layer in self.trainable if layer not in LAYERS]
            if unknown:
                raise SettingsError(f"classification.trainable: unknown layers {unknown} (layers: {', '.join(LAYERS)})")

    def train_config(self, seed_offset: int = 0) -> TrainConfig:
        from handoverlib.classification.training import TrainConfig

        if self.learner == "compact":
            return TrainConfig(batch_size=self.batch_size, learning_rate=self.compact_learning_rate,
                               epochs=self.compact_epochs, dropout=self.compact_dropout, seed=self.seed + seed_offset,
                               device=self.device, trainable="all", autocast=self.autocast, schedule="one-cycle")
        if self.learner == "descriptors":
            # a kernel head on a few shape descriptors: large batches; the L2 penalty is the kernel machine's
            # regularisation (chosen on the twin, docs/research-log.md)
            return TrainConfig(batch_size=max(self.batch_size, 128), learning_rate=self.descriptor_learning_rate,
                               epochs=self.descriptor_epochs, dropout=0.0, seed=self.seed + seed_offset,
                               device=self.device, trainable="all", autocast="off",
                               weight_decay=self.descriptor_weight_decay)
        return TrainConfig(batch_size=self.batch_size, learning_rate=self.learning_rate, epochs=self.epochs,
                           dropout=self.dropout, seed=self.seed + seed_offset, device=self.device,
                           trainable=self.trainable, autocast=self.autocast)

    def augment_fn(self):
        """The on-the-fly augmentation of the learner (the compact network's), or None."""
        from handoverlib.classification.compact import augment_batch

        return partial(augment_batch, size=self.compact_input_size) if self.learner == "compact" else None
