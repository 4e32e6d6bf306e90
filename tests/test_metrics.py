"""Metrics on hand-made predictions whose answers are worked out by hand."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from handoverlib.classification.metrics import (accuracy, balanced_accuracy, classification_table, confusion_matrix,
                                                fold_summary, per_object_accuracy, per_object_fold_summary, summarise)

TRUE = [0, 0, 0, 1, 1, 1, 1, 0]
PRED = [0, 1, 0, 1, 0, 0, 1, 0]
OBJECTS = ["cup", "cup", "knife", "knife", "knife", "fork", "fork", "cup"]


def test_accuracy():
    assert accuracy(TRUE, PRED) == 5 / 8
    assert accuracy(["A", "B"], ["A", "A"]) == 0.5
    assert math.isnan(accuracy([], []))
    with pytest.raises(ValueError):
        accuracy([0, 1], [0])


def test_confusion_matrix_in_the_given_label_order():
    # true 0: predicted 0 at 0, 2, 7, predicted 1 at 1; true 1: predicted 1 at 3, 6, predicted 0 at 4, 5
    cm = confusion_matrix(TRUE, PRED, labels=[0, 1])
    np.testing.assert_array_equal(cm.to_numpy(), [[3, 1], [2, 2]])
    assert cm.index.name == "true" and cm.columns.name == "predicted"
    np.testing.assert_array_equal(confusion_matrix(TRUE, PRED, labels=[1, 0]).to_numpy(), [[2, 2], [1, 3]])
    named = confusion_matrix(TRUE, PRED, labels=[0, 1], names=["A", "B"])
    assert named.loc["B", "A"] == 2
    assert confusion_matrix([0, 2], [0, 0], labels=[0, 1]).to_numpy().sum() == 1   # label 2 not counted


def test_classification_table():
    table = classification_table(TRUE, PRED, labels=[0, 1], names=["A", "B"])
    assert list(table.columns) == ["precision", "recall", "f1", "support"]
    # A: precision 3/5, recall 3/4, F1 2/3; B: precision 2/3, recall 2/4, F1 4/7
    np.testing.assert_allclose(table.loc["A", ["precision", "recall", "f1"]], [0.6, 0.75, 2 / 3])
    np.testing.assert_allclose(table.loc["B", ["precision", "recall", "f1"]], [2 / 3, 0.5, 4 / 7])
    assert list(table["support"]) == [4, 4]
    never = classification_table([0, 1], [0, 0], labels=[0, 1])
    assert never.loc[1, "precision"] == 0.0 and never.loc[1, "recall"] == 0.0


def test_fold_summary_population_std_by_default():
    test = [0.886, 0.9, 0.91, 0.912, 0.922]
    # deviations from 0.906: -.02 -.006 .004 .006 .016, squares sum to 0.000744
    table = fold_summary({"Validation": [1.0, 1.0, 0.992, 1.0, 1.0], "Test": test})
    assert list(table.columns) == ["min", "max", "mean", "std"] and list(table.index) == ["Validation", "Test"]
    np.testing.assert_allclose(table.loc["Test"], [0.886, 0.922, 0.906, math.sqrt(0.000744 / 5)])
    assert fold_summary({"Test": test}, ddof=1).loc["Test", "std"] == pytest.approx(math.sqrt(0.000744 / 4))
    assert table.loc["Validation", "mean"] == pytest.approx(0.9984)
    assert math.isnan(summarise([0.5], ddof=1)["std"]) and summarise([0.5])["std"] == 0.0


def test_per_object_accuracy():
    table = per_object_accuracy(TRUE, PRED, OBJECTS)
    assert list(table.index) == ["cup", "fork", "knife"]
    assert list(table["images"]) == [3, 2, 3] and list(table["correct"]) == [2, 1, 2]
    np.testing.assert_allclose(table["accuracy"], [2 / 3, 1 / 2, 2 / 3])
    with pytest.raises(ValueError):
        per_object_accuracy(TRUE, PRED, OBJECTS[:-1])


def test_per_object_fold_summary():
    fold1 = per_object_accuracy(TRUE, PRED, OBJECTS)
    fold2 = per_object_accuracy(TRUE, TRUE, OBJECTS)                  # all right
    table = per_object_fold_summary([fold1, fold2])
    assert table.index.name == "object"
    np.testing.assert_allclose(table.loc["fork"], [0.5, 1.0, 0.75, 0.25])
    np.testing.assert_allclose(table.loc["cup", "std"], (1 - 2 / 3) / 2)
    assert isinstance(table, pd.DataFrame)


def test_balanced_accuracy_weighs_classes_alike():
    assert balanced_accuracy(["A", "A", "A", "B"], ["A", "A", "A", "A"]) == 0.5
    assert balanced_accuracy([0, 1, 1], [0, 1, 0]) == 0.75
