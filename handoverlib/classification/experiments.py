"""Predicting the handover class of objects never seen (thesis section 4.2), end to end.

From the clustering's object -> class assignment and a study's RG-D captures to trained networks
and every number of section 4.2:

1. :func:`~handoverlib.classification.classes.training_classes` keeps the classes with two or more objects (the thesis trained on
   its two large classes; a single-object class cannot generalise to new objects) and
   :func:`~handoverlib.classification.classes.name_classes` names them by the labels the test objects carry (the thesis labelled its
   12 new objects by hand with the classes it had found).
2. :func:`prepare_data` turns every capture into augmented RG-D images
   (:func:`handoverlib.classification.dataset.build_image_set`), balances the training images
   (:func:`handoverlib.classification.dataset.balance`) and builds the test set from the test objects' captures
   (plus, optionally, already prepared images such as the thesis's published test images).
3. :func:`cross_validate` trains one network per fold (:func:`handoverlib.classification.training.train`), the
   folds split by source photograph (leakage-free, the default) or as the thesis did, and
   measures validation and test accuracy per fold, per object and per class.
4. :func:`leave_one_object_out` and :func:`object_impact` retrain on subsets of the training
   objects (Tables 4.7-4.9).

The model a user applies to new objects, trained on every training image, is
:mod:`handoverlib.classification.final`'s.

Every experiment starts from one network and turns the images into what its trainable layers
consume once (:func:`experiment_inputs`, built on
:func:`~handoverlib.classification.inference.network_inputs`): with the thesis's setting (only fc6,
fc7, fc8 and the head train) the conv features of every image, otherwise the images. Every fold,
left-out object and impact step trains and predicts on those inputs, whichever they are.
"""
from __future__ import annotations

import copy
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from handoverlib.classification import metrics
from handoverlib.classification.alexnet import build_alexnet, scale_to_unit_variance
from handoverlib.classification.augment import AugmentConfig
from handoverlib.classification.compact import build_compact
from handoverlib.classification.config import ClassificationConfig
from handoverlib.classification.dataset import ImageSet, balance, build_image_set, split_folds
from handoverlib.classification.descriptors import DescriptorNet
from handoverlib.classification.devices import resolve_device
from handoverlib.classification.inference import NetworkInputs, network_inputs, predict_proba
from handoverlib.classification.training import History, train
from handoverlib.errors import DatasetError
from handoverlib.rgbd.prepare import read_prepared_folder

log = logging.getLogger(__name__)

#: The thesis's order of adding object pairs (Table 4.7; scalpel and pen left out).
THESIS_IMPACT_PAIRS: tuple[tuple[str, str], ...] = (
    ("glass", "hammer"), ("bottle", "knife"), ("can", "scissors"), ("pitcher", "brush"), ("cup", "screwdriver"))


# ----------------------------------------------------------------------------- data
@dataclass
class ClassificationData:
    """Balanced training images, the test images and the class names in output order."""

    train: ImageSet
    test: ImageSet
    classes: list[str]
    class_objects: dict[str, list[str]]

    def labels(self, table: pd.DataFrame) -> np.ndarray:
        index = {c: i for i, c in enumerate(self.classes)}
        return table["class"].map(index).to_numpy(np.int64)


def _prepared_set(folder: Path, classes: Sequence[str]) -> ImageSet:
    """Already prepared 227x227 RG-D images (``labels.csv``) as an :class:`ImageSet`."""
    table, images = read_prepared_folder(folder)
    keep = table["class"].isin(classes).to_numpy()
    table = table[keep].reset_index(drop=True)
    out = pd.DataFrame({"photo": "prepared/" + table["image"], "object": table["object"], "class": table["class"],
                        "copy": 0, "method": "prepared"})
    return ImageSet(out, images[keep], pd.DataFrame(columns=["photo", "reason"]))


def prepare_data(study, object_class: Mapping[str, str], test_labels: Mapping[str, str],
                 config: ClassificationConfig = ClassificationConfig(), *, prepared_test: Path | None = None,
                 detector=None, require_test: bool = True, progress: bool = True) -> ClassificationData:
    """Training and test images of a study.

    Parameters
    ----------
    study : Study
        Its ``captures`` (training objects) and ``test-captures`` (objects never recorded).
    object_class : mapping
        Training object -> class name (:func:`~handoverlib.classification.classes.training_classes` + :func:`~handoverlib.classification.classes.name_classes`).
    test_labels : mapping
        Test object -> class name (the study's ``test_objects``); objects of other classes are left out.
    prepared_test : path, optional
        A folder of prepared RG-D images with ``labels.csv`` added to the test set.
    require_test : bool
        Without test images, raise (default) or return an empty test set (training a final model
        needs none).
    """
    classes = sorted(set(object_class.values()))
    augment = AugmentConfig(copies=config.copies_per_photo, jpeg_quality=tuple(config.jpeg_quality))
    images = build_image_set(study, object_class, augment, config.seed, detector=detector, progress=progress)
    rows = balance(images.table, config.balance, config.seed, classes=classes)
    train_set = images.subset(rows)
    photographed = set(study.captures("test"))
    test_classes = {o: c for o, c in test_labels.items() if c in classes and o in photographed}
    unphotographed = sorted(o for o, c in test_labels.items() if c in classes and o not in photographed)
    if unphotographed:
        log.info("test objects without captures (left out of the test set): %s", ", ".join(unphotographed))
    parts = []
    if test_classes:
        parts.append(build_image_set(study, test_classes, augment, config.seed + 1, detector=detector, split="test",
                                     progress=progress))
    if prepared_test is not None:
        parts.append(_prepared_set(Path(prepared_test), classes))
    if not parts and require_test:
        raise DatasetError(f"no test objects of the classes {classes}")
    if not parts:
        parts.append(ImageSet(pd.DataFrame(columns=train_set.table.columns), train_set.images[:0],
                              pd.DataFrame(columns=["photo", "reason"])))
    test = parts[0] if len(parts) == 1 else ImageSet(
        pd.concat([p.table for p in parts], ignore_index=True), np.concatenate([p.images for p in parts]),
        pd.concat([p.rejected for p in parts], ignore_index=True))
    class_objects = {c: sorted(o for o, k in object_class.items() if k == c) for c in classes}
    return ClassificationData(train_set, test, classes, class_objects)


# ----------------------------------------------------------------------------- inputs
@dataclass
class ExperimentInputs:
    """The network every run of an experiment starts from and the inputs it made of the training
    and test images (:func:`~handoverlib.classification.inference.network_inputs`): their conv
    features, computed once, when its conv layers are frozen; the images otherwise.

    Attributes
    ----------
    network : torch.nn.Module
        The starting network (on the CPU); every run trains a copy (:meth:`fresh_network`).
    train, test : NetworkInputs
        Row ``i`` belongs to row ``i`` of the training / test table.
    """

    network: torch.nn.Module = field(repr=False)
    train: NetworkInputs
    test: NetworkInputs

    @property
    def seconds(self) -> float:
        """Wall time of the conv passes, s (0 when the inputs are the images)."""
        return self.train.seconds + self.test.seconds

    def subset(self, rows: np.ndarray) -> ExperimentInputs:
        """The same network and test inputs, the training inputs at ``rows``."""
        return ExperimentInputs(self.network, self.train[rows], self.test)

    def fresh_network(self) -> torch.nn.Module:
        """A copy of the starting network (the one the inputs were made with)."""
        return copy.deepcopy(self.network)


def starting_network(data: ClassificationData, config: ClassificationConfig, *, fit_scaler: bool = True
                     ) -> torch.nn.Module:
    """The compact network (``config.learner == "compact"``, freshly initialised), the descriptor
    model (``"descriptors"``, standardised over every training image's descriptors, no label;
    ``fit_scaler=False`` leaves that to the caller, e.g. to descriptors it computes anyway), or
    AlexNet with the pretrained weights (when given) or, from scratch, He-initialised and
    rescaled to unit variance on a sample of the training images
    (:func:`~handoverlib.classification.alexnet.scale_to_unit_variance`)."""
    if config.learner == "compact":
        return build_compact(len(data.classes), dropout=config.compact_dropout, seed=config.seed,
                             input_size=config.compact_input_size)
    if config.learner == "descriptors":
        network = DescriptorNet(len(data.classes), seed=config.seed)
        return network.fit_scaler(data.train.images) if fit_scaler else network
    network = build_alexnet(len(data.classes), config.weights, trainable=config.trainable, dropout=config.dropout,
                            seed=config.seed, init=config.init)
    if config.weights is None:
        sample = data.train.images[np.random.default_rng(config.seed).permutation(len(data.train.images))[:64]]
        scale_to_unit_variance(network, sample)
    return network


def experiment_inputs(data: ClassificationData, config: ClassificationConfig, progress: bool = True
                      ) -> ExperimentInputs:
    """The starting network (:func:`starting_network`) and its inputs of every training and test image.

    The conv pass, when the conv layers are frozen, runs once, in float32, on ``config.device``,
    where the features stay.
    """
    tc = config.train_config()
    device = resolve_device(config.device)
    descriptors = config.learner == "descriptors"      # computed once, here, and the scaler fitted to them
    network = starting_network(data, config, fit_scaler=not descriptors).to(device)
    made = [network_inputs(network, images, mean=tc.mean, batch_size=tc.eval_batch_size, device=device,
                           progress=progress) for images in (data.train.images, data.test.images)]
    if descriptors:
        network.fit_scaler_to(made[0].data)
    network.to("cpu")
    return ExperimentInputs(network, *made)


# ----------------------------------------------------------------------------- experiments
@dataclass
class FoldResult:
    """One trained network: its curves and its predictions on validation and test images."""

    fold: int
    history: History
    val_rows: np.ndarray
    val_pred: np.ndarray
    test_pred: np.ndarray
    test_proba: np.ndarray
    model: torch.nn.Module = field(repr=False)

    @property
    def val_accuracy(self) -> float:
        return self.history.val_acc[-1] if self.history.val_acc else float("nan")


@dataclass
class CrossValidation:
    """Every fold of a cross-validation, and the tables of section 4.2 computed from them."""

    data: ClassificationData
    folds: list[FoldResult]
    leakage_free: bool

    def test_accuracies(self) -> list[float]:
        y = self.data.labels(self.data.test.table)
        return [metrics.accuracy(y, f.test_pred) for f in self.folds]

    def table_4_4(self) -> pd.DataFrame:
        """Validation and test accuracy over the folds: min, max, mean, std."""
        return metrics.fold_summary({"validation": [f.val_accuracy for f in self.folds],
                                     "test": self.test_accuracies()})

    def table_4_5(self) -> pd.DataFrame:
        """Test accuracy of every test object over the folds."""
        y = self.data.labels(self.data.test.table)
        objects = self.data.test.table["object"].to_numpy()
        return metrics.per_object_fold_summary([metrics.per_object_accuracy(y, f.test_pred, objects)
                                                for f in self.folds])

    def best_fold(self) -> FoldResult:
        accuracies = self.test_accuracies()
        return self.folds[int(np.argmax(accuracies))]

    def confusion(self, fold: FoldResult | None = None) -> pd.DataFrame:
        fold = fold or self.best_fold()
        y = self.data.labels(self.data.test.table)
        return metrics.confusion_matrix(y, fold.test_pred, list(range(len(self.data.classes))), self.data.classes)

    def table_4_6(self, fold: FoldResult | None = None) -> pd.DataFrame:
        fold = fold or self.best_fold()
        y = self.data.labels(self.data.test.table)
        return metrics.classification_table(y, fold.test_pred, list(range(len(self.data.classes))), self.data.classes)

    def curves(self) -> pd.DataFrame:
        """Loss and accuracy per epoch of every fold (Fig 4.7), long format."""
        return pd.concat([f.history.to_frame().assign(fold=f.fold) for f in self.folds]).reset_index()

    def mispredicted(self, fold: FoldResult | None = None) -> pd.DataFrame:
        """Test images the fold got wrong (Fig 4.9 / Appendix A): row, object, true and predicted class."""
        fold = fold or self.best_fold()
        table = self.data.test.table
        y = self.data.labels(table)
        wrong = np.flatnonzero(fold.test_pred != y)
        return pd.DataFrame({"row": wrong, "photo": table["photo"].to_numpy()[wrong],
                             "object": table["object"].to_numpy()[wrong],
                             "true": [self.data.classes[i] for i in y[wrong]],
                             "predicted": [self.data.classes[i] for i in fold.test_pred[wrong]],
                             "probability": fold.test_proba[wrong].max(axis=1)})


def _fit_one(data: ClassificationData, train_rows: np.ndarray, val_rows: np.ndarray, config: ClassificationConfig,
             inputs: ExperimentInputs, seed_offset: int, progress: bool) -> tuple[History, torch.nn.Module]:
    # every network starts from the same weights: the shared inputs were made with them
    model = inputs.fresh_network()
    y = data.labels(data.train.table)
    history = train(model, inputs.train[train_rows], y[train_rows], inputs.train[val_rows], y[val_rows],
                    config.train_config(seed_offset), config.augment_fn(), test_images=inputs.test,
                    test_labels=data.labels(data.test.table), progress=progress)
    return history, model


def _predict(model: torch.nn.Module, inputs: NetworkInputs, config: ClassificationConfig) -> np.ndarray:
    return predict_proba(model, inputs, config.train_config().eval_batch_size)


def cross_validate(data: ClassificationData, config: ClassificationConfig = ClassificationConfig(), *,
                   leakage_free: bool | None = None, inputs: ExperimentInputs | None = None,
                   progress: bool = True) -> CrossValidation:
    """Train one network per fold; measure it on its validation fold and on the test images.

    ``inputs`` (:func:`experiment_inputs` of ``data``) may be shared by several experiments;
    without it they are made here.
    """
    leakage_free = config.leakage_free if leakage_free is None else leakage_free
    inputs = inputs or experiment_inputs(data, config, progress)
    splits = split_folds(data.train.table, config.folds, leakage_free=leakage_free, seed=config.seed)
    results = []
    for i, (train_rows, val_rows) in enumerate(splits):
        log.info("fold %d/%d: %d training, %d validation images", i + 1, len(splits), len(train_rows), len(val_rows))
        history, model = _fit_one(data, np.asarray(train_rows), np.asarray(val_rows), config, inputs, i, progress)
        val_proba = _predict(model, inputs.train[np.asarray(val_rows)], config)
        test_proba = _predict(model, inputs.test, config)
        results.append(FoldResult(i + 1, history, np.asarray(val_rows), val_proba.argmax(axis=1),
                                  test_proba.argmax(axis=1), test_proba, model))
    return CrossValidation(data, results, leakage_free)


def leave_one_object_out(data: ClassificationData, config: ClassificationConfig, *,
                         inputs: ExperimentInputs | None = None, progress: bool = True) -> pd.DataFrame:
    """Train without each training object in turn and predict its images (a score on objects
    the network never saw, taken from the training objects themselves)."""
    table = data.train.table
    y = data.labels(table)
    inputs = inputs or experiment_inputs(data, config, progress)
    rows = []
    for i, obj in enumerate(sorted(table["object"].unique())):
        held = np.flatnonzero(table["object"].to_numpy() == obj)
        kept = np.flatnonzero(table["object"].to_numpy() != obj)
        if len(set(y[kept])) < len(data.classes):
            log.info("leave-one-object-out: %s is the last of its class, skipped", obj)
            continue
        kept = _rebalanced(table, kept, config)
        history, model = _fit_one(data, kept, held, config, inputs, 100 + i, progress)
        pred = _predict(model, inputs.train[held], config).argmax(axis=1)
        rows.append({"object": obj, "class": data.classes[y[held][0]], "images": len(held),
                     "accuracy": metrics.accuracy(y[held], pred)})
    return pd.DataFrame(rows, columns=["object", "class", "images", "accuracy"]).set_index("object")


def _rebalanced(table: pd.DataFrame, rows: np.ndarray, config: ClassificationConfig) -> np.ndarray:
    """``rows`` of the (balanced) training table balanced again: a subset of the objects is no
    longer balanced by class (the class with fewer objects has more images per object)."""
    return rows[balance(table.iloc[rows], config.balance, config.seed)]


def object_impact(data: ClassificationData, config: ClassificationConfig,
                  pairs: Sequence[tuple[str, str]] = THESIS_IMPACT_PAIRS, *, inputs: ExperimentInputs | None = None,
                  progress: bool = True) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Tables 4.7-4.9: train on the first n object pairs for each n of ``config.impact_steps``.

    Returns the validation/test accuracy summary per step (Table 4.9, Fig 4.10) and the test
    accuracy of every test object per step (Fig 4.11), each over ``config.folds`` folds.
    """
    table = data.train.table
    inputs = inputs or experiment_inputs(data, config, progress)
    present = set(table["object"])
    pairs = [p for p in pairs if set(p) <= present]
    summary, per_object = [], []
    y_test = data.labels(data.test.table)
    for steps in config.impact_steps:
        if steps > len(pairs):
            log.info("object impact: only %d pairs present, step %d skipped", len(pairs), steps)
            continue
        objects = {o for p in pairs[:steps] for o in p}
        keep = np.flatnonzero(table["object"].isin(objects).to_numpy())
        if table["class"].iloc[keep].nunique() < 2:
            log.warning("object impact: the first %d pairs hold one class only, step skipped", steps)
            continue
        keep = _rebalanced(table, keep, config)
        # leakage-free folds split photographs: every class needs one in each fold
        photos = int(table.iloc[keep].groupby("class")["photo"].nunique().min())
        folds = min(config.folds, photos) if config.leakage_free else config.folds
        if folds < 2:
            log.warning("object impact: the first %d pairs have %d photograph(s) of a class, too few for 2 "
                        "folds: step skipped", steps, photos)
            continue
        if folds < config.folds:
            log.warning("object impact: %d pairs: %d folds (a class has %d photographs)", steps, folds, photos)
        subset = ClassificationData(data.train.subset(keep), data.test, data.classes, data.class_objects)
        cv = cross_validate(subset, replace(config, seed=config.seed + 1000 * steps, folds=folds),
                            inputs=inputs.subset(keep), progress=progress)
        t44 = cv.table_4_4()
        summary.append({"objects": 2 * steps, "added": ", ".join(pairs[steps - 1]), "folds": folds,
                        **{f"{s}_{m}": t44.loc[s, m] for s in ("validation", "test") for m in t44.columns}})
        accs = metrics.per_object_fold_summary([
            metrics.per_object_accuracy(y_test, f.test_pred, data.test.table["object"].to_numpy()) for f in cv.folds])
        per_object.append(accs["mean"].rename(2 * steps))
    if not summary:
        raise DatasetError("object impact: no step could be trained (pairs' objects missing from the training "
                           "set, or too few photographs of a class for 2 folds)")
    return pd.DataFrame(summary).set_index("objects"), pd.concat(per_object, axis=1)
