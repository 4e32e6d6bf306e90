"""Classification metrics in the thesis's tables (4.4, 4.5, 4.6) and Fig 4.8, as pandas tables.

Every function takes plain label arrays (ints or names) and returns a number or a DataFrame, so a
notebook writes it straight to CSV. Spreads over folds are population standard deviations
(``ddof=0``, numpy's default, which the thesis author's numpy code would have produced); the
five-fold numbers of Table 4.4 are consistent with either choice, so ``ddof`` is a parameter.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from sklearn.metrics import confusion_matrix as sklearn_confusion_matrix
from sklearn.metrics import precision_recall_fscore_support

SUMMARY_COLUMNS = ("min", "max", "mean", "std")


def _pair(y_true, y_pred) -> tuple[np.ndarray, np.ndarray]:
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    if y_true.shape != y_pred.shape or y_true.ndim != 1:
        raise ValueError(f"y_true and y_pred must be 1-D of one length, got {y_true.shape} and {y_pred.shape}")
    return y_true, y_pred


def accuracy(y_true, y_pred) -> float:
    """Fraction of predictions equal to the truth (NaN for no predictions)."""
    y_true, y_pred = _pair(y_true, y_pred)
    return float(np.mean(y_true == y_pred)) if len(y_true) else float("nan")


def balanced_accuracy(y_true, y_pred) -> float:
    """Mean over the true classes of each class's recall (chance: 1 / number of classes)."""
    y_true, y_pred = _pair(y_true, y_pred)
    recalls = [float(np.mean(y_pred[y_true == c] == c)) for c in np.unique(y_true)]
    return float(np.mean(recalls)) if recalls else float("nan")


def confusion_matrix(y_true, y_pred, labels: Sequence, names: Sequence[str] | None = None) -> pd.DataFrame:
    """Counts of (true, predicted) pairs in the given label order (:func:`sklearn.metrics.confusion_matrix`).

    Parameters
    ----------
    y_true, y_pred : array-like
        True and predicted labels.
    labels : sequence
        The labels in the order of rows and columns; pairs with other labels are not counted.
    names : sequence of str, optional
        Display names of ``labels`` (e.g. class indices 0, 1 shown as "A", "B").

    Returns
    -------
    DataFrame
        Rows: true class (index named ``"true"``), columns: predicted class (``"predicted"``).
    """
    y_true, y_pred = _pair(y_true, y_pred)
    labels = list(labels)
    # only pairs of known labels: scikit-learn raises on none (an empty matrix here) and warns on one label
    known = np.isin(y_true, labels) & np.isin(y_pred, labels)
    matrix = np.zeros((len(labels), len(labels)), dtype=np.int64)
    if known.any() and len(labels) > 1:
        matrix = sklearn_confusion_matrix(y_true[known], y_pred[known], labels=labels).astype(np.int64)
    elif known.any():
        matrix[0, 0] = int(known.sum())
    axis = list(names) if names is not None else labels
    return pd.DataFrame(matrix, index=pd.Index(axis, name="true"), columns=pd.Index(axis, name="predicted"))


def classification_table(y_true, y_pred, labels: Sequence, names: Sequence[str] | None = None) -> pd.DataFrame:
    """Per-class precision, recall, F1 and support (Table 4.6).

    A class never predicted has precision 0 (and one never present recall 0), as scikit-learn's
    ``zero_division=0``.

    Returns
    -------
    DataFrame
        Index: class (``names`` or ``labels``), columns ``precision``, ``recall``, ``f1``, ``support``.
    """
    y_true, y_pred = _pair(y_true, y_pred)
    precision, recall, f1, support = precision_recall_fscore_support(
        y_true, y_pred, labels=list(labels), zero_division=0)
    index = pd.Index(list(names) if names is not None else list(labels), name="class")
    return pd.DataFrame({"precision": precision, "recall": recall, "f1": f1, "support": support}, index=index)


def summarise(values: Sequence[float], ddof: int = 0) -> dict[str, float]:
    """min, max, mean and standard deviation (``ddof=0``: population) of some values."""
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {k: float("nan") for k in SUMMARY_COLUMNS}
    std = float(array.std(ddof=ddof)) if array.size > ddof else float("nan")
    return {"min": float(array.min()), "max": float(array.max()), "mean": float(array.mean()), "std": std}


def fold_summary(per_fold: Mapping[str, Sequence[float]], ddof: int = 0, index_name: str = "set") -> pd.DataFrame:
    """Table 4.4: per row (e.g. "Validation", "Test") the min, max, mean, std over the folds.

    Parameters
    ----------
    per_fold : mapping
        Row name to one accuracy per fold.
    ddof : int
        Delta degrees of freedom of the standard deviation (0 = population, numpy's default).
    index_name : str
        Name of the index.
    """
    rows = {name: summarise(values, ddof) for name, values in per_fold.items()}
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=list(SUMMARY_COLUMNS))
    frame.index.name = index_name
    return frame


def per_object_accuracy(y_true, y_pred, objects: Sequence[str]) -> pd.DataFrame:
    """Accuracy of the predictions of each object's images.

    Parameters
    ----------
    y_true, y_pred : array-like
        True and predicted labels, one per image.
    objects : sequence of str
        The object each image shows.

    Returns
    -------
    DataFrame
        Index: object (sorted), columns ``images``, ``correct``, ``accuracy``.
    """
    y_true, y_pred = _pair(y_true, y_pred)
    objects = np.asarray(objects)
    if objects.shape != y_true.shape:
        raise ValueError(f"{len(objects)} object names for {len(y_true)} predictions")
    frame = pd.DataFrame({"object": objects, "correct": y_true == y_pred})
    table = frame.groupby("object", sort=True)["correct"].agg(images="size", correct="sum")
    table["correct"] = table["correct"].astype(np.int64)
    table["accuracy"] = table["correct"] / table["images"]
    return table


def per_object_fold_summary(per_fold: Sequence[pd.DataFrame], ddof: int = 0) -> pd.DataFrame:
    """Table 4.5: per object the min, max, mean, std of its accuracy over the folds.

    Parameters
    ----------
    per_fold : sequence of DataFrame
        One :func:`per_object_accuracy` table per fold.
    ddof : int
        As in :func:`fold_summary`.
    """
    accuracies = pd.concat([table["accuracy"] for table in per_fold], axis=1)
    return fold_summary({name: row.dropna().to_numpy() for name, row in accuracies.iterrows()}, ddof,
                        index_name="object")


__all__ = ["accuracy", "classification_table", "confusion_matrix", "fold_summary", "per_object_accuracy",
           "per_object_fold_summary", "summarise"]
