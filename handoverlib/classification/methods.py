"""The learners side by side on the same folds: what a reviewer asks of the classification.

:func:`compare_methods` trains, on the same leakage-free folds of the same balanced images:

* ``compact``: :class:`~handoverlib.classification.compact.CompactNet` trained whole, with
  on-the-fly augmentation (the package's stronger learner);
* ``alexnet``: the thesis's AlexNet, from scratch, the profile's trainable layers on frozen
  random conv features (the reproduced method);
* ``linear-probe``: a logistic regression on those frozen random conv features (pool5);
* ``descriptors``: a kernel model (RBF, random Fourier features) on the object's shape
  descriptors (:class:`~handoverlib.classification.descriptors.DescriptorNet`).

and scores each on its validation folds, on the study's test objects (mean accuracy, its
worst object, the glass objects) and, when given, on real prepared images (balanced accuracy:
the real images are evaluated only, never trained on or used to choose anything).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import balanced_accuracy_score

from handoverlib.classification.inference import network_inputs, predict_proba

log = logging.getLogger(__name__)

METHODS = ("compact", "alexnet", "linear-probe", "descriptors")
METHOD_NAMES = {"compact": "compact CNN, every layer trained, on-the-fly augmentation",
                "alexnet": "AlexNet from scratch, fc layers trained (the thesis's network)",
                "linear-probe": "linear probe on AlexNet's frozen random conv features",
                "descriptors": ("kernel model on shape descriptors (area, elongation, width profile, height, "
                                "holes, fragment cloud)")}


@dataclass(frozen=True)
class RealImages:
    """Real prepared images kept for evaluation: the stack (N, 227, 227, 3) and their class names."""

    images: np.ndarray
    classes: np.ndarray


def _scores(y_val, p_val, y_test, p_test, objects, glass, real: RealImages | None, classes, p_real) -> dict:
    per_object = pd.Series(p_test == y_test).groupby(np.asarray(objects)).mean()
    row = {"validation": float(np.mean(p_val == y_val)), "test": float(np.mean(p_test == y_test)),
           "worst_test_object": float(per_object.min()), "worst_object": str(per_object.idxmin()),
           "glass_test": float(per_object[per_object.index.isin(glass)].mean()) if glass else float("nan")}
    if real is not None and len(real.images):
        predicted = np.asarray(classes)[p_real]
        row["real_balanced_accuracy"] = float(balanced_accuracy_score(real.classes, predicted))
    return row


def _summary(method: str, rows: list[dict], seconds: float) -> dict:
    frame = pd.DataFrame(rows)
    out = {"method": method, "description": METHOD_NAMES[method], "folds": len(rows),
           **{c: float(frame[c].mean()) for c in frame.columns if frame[c].dtype.kind == "f"},
           "worst_object": frame["worst_object"].mode().iloc[0], "train_seconds_per_fold": seconds / len(rows)}
    return out


def compare_methods(data, config, *, real: RealImages | None = None, glass: tuple[str, ...] = (),
                    methods: tuple[str, ...] = METHODS, progress: bool = False) -> pd.DataFrame:
    """Every learner of :data:`METHODS` trained and scored on the same leakage-free folds.

    Parameters
    ----------
    data : ClassificationData
        Balanced training images and the test images (:func:`~handoverlib.classification.experiments.prepare_data`).
    config : ClassificationConfig
        The profile's settings; each method takes its own learner from it
        (``replace(config, learner=...)``), the folds and seeds are shared.
    real : RealImages, optional
        Real prepared images to evaluate on (balanced accuracy of their classes).
    glass : tuple of str
        The test objects made of glass (their mean accuracy is a column).
    methods : tuple of str
        Which of :data:`METHODS` to run.

    Returns
    -------
    DataFrame
        One row per method: ``validation``, ``test``, ``worst_test_object`` (its accuracy) and
        ``worst_object``, ``glass_test``, ``real_balanced_accuracy`` (with ``real``), each the
        mean over the folds, and ``train_seconds_per_fold``.
    """
    from handoverlib.classification.dataset import split_folds
    from handoverlib.classification.experiments import cross_validate, experiment_inputs

    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ValueError(f"unknown methods {unknown}: {', '.join(METHODS)}")
    y = data.labels(data.train.table)
    y_test = data.labels(data.test.table)
    objects = data.test.table["object"].to_numpy()
    splits = [(np.asarray(a), np.asarray(b)) for a, b in
              split_folds(data.train.table, config.folds, leakage_free=True, seed=config.seed)]
    results = []
    for method in methods:
        started = time.perf_counter()
        rows = []
        if method in ("compact", "alexnet", "descriptors"):
            cfg = replace(config, learner=method, leave_one_object_out=False)
            inputs = experiment_inputs(data, cfg, progress)
            cv = cross_validate(data, cfg, leakage_free=True, inputs=inputs, progress=progress)
            for fold, (_, val) in zip(cv.folds, splits):
                p_real = (predict_proba(fold.model, real.images).argmax(1) if real is not None else None)
                rows.append(_scores(y[val], fold.val_pred, y_test, fold.test_pred, objects, glass, real,
                                    data.classes, p_real))
        elif method == "linear-probe":
            cfg = replace(config, learner="alexnet", trainable=("head",))
            inputs = experiment_inputs(data, cfg, progress)
            features = inputs.train.data.cpu().numpy()
            test_features = inputs.test.data.cpu().numpy()
            real_features = (network_inputs(inputs.network, real.images).data.cpu().numpy()
                             if real is not None else None)
            for train, val in splits:
                probe = LogisticRegression(C=0.01, max_iter=2000, class_weight="balanced").fit(features[train], y[train])
                rows.append(_scores(y[val], probe.predict(features[val]), y_test, probe.predict(test_features),
                                    objects, glass, real, data.classes,
                                    probe.predict(real_features) if real is not None else None))
        results.append(_summary(method, rows, time.perf_counter() - started))
        log.info("method %s: %s", method, results[-1])
    return pd.DataFrame(results).set_index("method")


__all__ = ["METHODS", "METHOD_NAMES", "RealImages", "compare_methods"]
