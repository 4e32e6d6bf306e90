"""Predicted settings scored against the twin's truth (``truth/captures.csv``).

Per capture and method: the rotation error (degrees, circular, of the rotation to apply), the
grasp-centre error (px over the object's diagonal) and the grasp rectangles' IoU. The twin's
truth of an object is its behaviour's main style applied to its geometry as photographed (no
tag's label on a new object), with no person's bias
(:func:`handoverlib.synth.truth.capture_setting_truth`).
"""
from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from handoverlib.rgbd.segmentation import SegmentationConfig
from handoverlib.rgbd.capture import read_capture
from handoverlib.errors import HandoverError
from handoverlib.transfer.estimators import angular_difference
from handoverlib.transfer.learn import SettingsModel
from handoverlib.transfer.place import PlacedSetting, box_iou
from handoverlib.transfer.frame import direction
from handoverlib.transfer.predict import (END_THRESHOLD, Rejection, SettingPrediction, place_class_setting,
                                          predict_settings)

log = logging.getLogger(__name__)

METHODS: tuple[str, ...] = ("ours", "thesis-class-mean", "nearest-object")
ERROR_COLUMNS: tuple[str, ...] = ("object", "method", "rotation_error_deg", "grasp_error_diag", "grasp_iou")
TRUTH_COLUMNS = ("object", "capture", "apply_rotation_deg", "grasp_box", "diagonal_px", "up_deg")


def read_setting_truth(study, split: str = "test") -> pd.DataFrame:
    """The true setting of every capture of ``split`` (``grasp_box``: a (4, 2) array, px).

    Raises
    ------
    HandoverError
        A study without the settings' truth (not a twin, or one generated before it had it).
    """
    table = study.truth("captures")
    missing = [c for c in TRUTH_COLUMNS if c not in table.columns]
    if missing:
        raise HandoverError(f"{study.root}: truth/captures.csv has no {', '.join(missing)}: regenerate the twin "
                            "(`handover synth`)")
    table = table[table["split"] == split].reset_index(drop=True)
    table["grasp_box"] = [np.array(str(b).split(), np.float64).reshape(4, 2) for b in table["grasp_box"]]
    return table


def setting_errors(placed: PlacedSetting, truth) -> dict[str, float]:
    """Rotation error (degrees), grasp-centre error (over the diagonal) and grasp IoU of one
    placed setting against one row of :func:`read_setting_truth`."""
    true_box = truth["grasp_box"]
    return {"rotation_error_deg": float(abs(angular_difference(placed.rotation_deg, truth["apply_rotation_deg"]))),
            "grasp_error_diag": float(np.hypot(*(placed.grasp_centre - true_box.mean(axis=0))) / truth["diagonal_px"]),
            "grasp_iou": box_iou(placed.grasp_box, true_box)}


@dataclass
class SettingsEvaluation:
    """:func:`evaluate_settings`'s result.

    Attributes
    ----------
    errors : DataFrame
        :data:`ERROR_COLUMNS`, one row per capture and method.
    captures : DataFrame
        One row per capture: object, capture, the predicted class and probability, the most
        similar training object, the end confidence, ours' errors.
    predictions : list of SettingPrediction
    rejections : list of Rejection
    truth : DataFrame
        :func:`read_setting_truth`'s table of the scored captures, in their order.
    settings : SettingsModel
        The settings the predictions were placed with (those of :func:`evaluate_settings`, also
        after :meth:`rescored`).
    """

    errors: pd.DataFrame
    captures: pd.DataFrame
    predictions: list[SettingPrediction]
    rejections: list[Rejection]
    truth: pd.DataFrame
    settings: SettingsModel

    def summary(self) -> pd.DataFrame:
        """Per method: the median and mean of each error, the share of rotations within 15
        degrees and of grasp centres within 0.10 of the diagonal."""
        return summarise_errors(self.errors)

    def rescored(self, settings: SettingsModel | None = None, oracle: "Oracle" = "none") -> "SettingsEvaluation":
        """The same predictions (the same segmentations, classes and frames) scored again, with
        other ``settings`` placed in the frames found (another estimator's) or with an ``oracle``
        (see :func:`evaluate_settings`): no capture is read, segmented or classified again."""
        return score_predictions(self.predictions, self.rejections, self.truth, settings or self.settings,
                                 oracle=oracle, placed_with=self.settings)


def segmentation_errors(evaluation: SettingsEvaluation) -> pd.DataFrame:
    """How each scored capture's object was segmented, against the twin's true silhouette
    (``truth/captures.csv``'s ``mask_area``, ``mask_cx``, ``mask_cy``): the segmented area over
    the true one (``area_ratio``; above 1: more than the object) and the distance between their
    centroids over the object's diagonal (``centre_error_diag``, the grasp-centre error's unit).
    A rejected capture has NaN for both.

    Raises
    ------
    HandoverError
        A truth without the silhouettes' columns (a twin generated before it had them).
    """
    missing = [c for c in ("mask_area", "mask_cx", "mask_cy") if c not in evaluation.truth.columns]
    if missing:
        raise HandoverError(f"the truth has no {', '.join(missing)}: regenerate the twin (`handover synth`)")
    masks = {p.capture: p.mask for p in evaluation.predictions}
    rows = []
    for _, true in evaluation.truth.iterrows():
        mask = masks.get(f"{true['object']}/{int(true['capture'])}")
        row = {"object": true["object"], "capture": int(true["capture"]), "area_ratio": np.nan,
               "centre_error_diag": np.nan}
        if mask is not None and true["mask_area"] > 0:
            ys, xs = np.nonzero(mask)
            row["area_ratio"] = xs.size / float(true["mask_area"])
            row["centre_error_diag"] = float(np.hypot(xs.mean() - true["mask_cx"], ys.mean() - true["mask_cy"])
                                             / true["diagonal_px"])
        rows.append(row)
    return pd.DataFrame(rows, columns=["object", "capture", "area_ratio", "centre_error_diag"])


def summarise_segmentation(segmented: pd.DataFrame, by: Sequence[str] = ("object",)) -> pd.DataFrame:
    """:func:`segmentation_errors` grouped ``by``: the captures, how many were rejected, the
    medians of the area ratio and of the centre error, and the share of centres within 0.05 of
    the diagonal."""
    grouped = segmented.groupby(list(by), sort=False)
    return pd.DataFrame({
        "captures": grouped.size(),
        "rejected": grouped["area_ratio"].apply(lambda v: int(v.isna().sum())),
        "median_area_ratio": grouped["area_ratio"].median(),
        "median_centre_error_diag": grouped["centre_error_diag"].median(),
        "centre_within_0_05_diag": grouped["centre_error_diag"].apply(lambda v: float((v <= 0.05).mean()))})


def summarise_errors(errors: pd.DataFrame, by: Sequence[str] = ("method",)) -> pd.DataFrame:
    """Medians, means and the shares within the acceptance bounds, grouped ``by``."""
    grouped = errors.groupby(list(by), sort=False)
    out = pd.DataFrame({
        "captures": grouped.size(),
        "median_rotation_error_deg": grouped["rotation_error_deg"].median(),
        "mean_rotation_error_deg": grouped["rotation_error_deg"].mean(),
        "within_15_deg": grouped["rotation_error_deg"].apply(lambda v: float((v <= 15).mean())),
        "median_grasp_error_diag": grouped["grasp_error_diag"].median(),
        "mean_grasp_error_diag": grouped["grasp_error_diag"].mean(),
        "within_0_10_diag": grouped["grasp_error_diag"].apply(lambda v: float((v <= 0.10).mean())),
        "median_grasp_iou": grouped["grasp_iou"].median()})
    if list(by) == ["method"]:
        out = out.reindex([m for m in METHODS if m in out.index] or list(METHODS))   # no captures: a row of NaN each
    return out


def study_captures(study, split: str = "test") -> list[tuple[str, int, Path, Path]]:
    """(object, capture number, colour path, depth path) of every capture of ``split``."""
    return [(obj, int(colour.stem), colour, depth) for obj, pairs in study.captures(split).items()
            for colour, depth in pairs]


Oracle = Literal["none", "frame", "frame+class"]


def _placed(prediction: SettingPrediction, true, settings: SettingsModel, oracle: Oracle,
            placed_with: SettingsModel) -> dict[str, PlacedSetting]:
    if oracle == "none" and settings is placed_with:
        return {"ours": prediction.setting, **prediction.baselines}
    cls = true["class"] if oracle == "frame+class" and true["class"] in settings.classes else prediction.cls
    up = prediction.alignment.frame.up if oracle == "none" else direction(true["up_deg"])
    _, ours, baselines = place_class_setting(prediction.mask, cls, settings, up=up)
    return {"ours": ours, **baselines}


def evaluate_settings(saved, settings: SettingsModel, study, *, split: str = "test",
                      depth_config: SegmentationConfig = SegmentationConfig(), oracle: Oracle = "none",
                      end_threshold: float = END_THRESHOLD, progress: bool = True) -> SettingsEvaluation:
    """Predict the setting of every ``split`` capture of a twin ``study`` and score ours and the
    two baselines (:data:`METHODS`) against its truth; a rejected capture scores as a miss for
    every method (rotation error 180, grasp error 1, IoU 0).

    ``oracle`` is a diagnostic: ``"frame"`` gives every method the object's true end and axis
    (the candidate frame of the segmented object nearest the truth's ``up_deg``), ``"frame+class"``
    the true class too, so that what each stage costs can be told apart
    (:meth:`SettingsEvaluation.rescored` scores the same predictions so without predicting again)."""
    truth = read_setting_truth(study, split)
    captures = [read_capture(colour, depth, name=f"{obj}/{k}") for obj, k, colour, depth in
                tqdm(study_captures(study, split), desc="settings: captures", unit="capture", disable=not progress)]
    predictions, rejections = predict_settings(saved, settings, captures, depth_config=depth_config,
                                               end_threshold=end_threshold)
    return score_predictions(predictions, rejections, truth, settings, oracle=oracle)


def score_predictions(predictions: Sequence[SettingPrediction], rejections: Sequence[Rejection], truth: pd.DataFrame,
                      settings: SettingsModel, *, oracle: Oracle = "none",
                      placed_with: SettingsModel | None = None) -> SettingsEvaluation:
    """Score ``predictions`` (named ``object/capture``) against every capture of ``truth``
    (:func:`read_setting_truth`), in its order; a capture of the truth without a prediction
    (rejected, or its files missing) is a miss for every method, and a prediction of no capture
    of the truth is left out with a warning. ``settings`` other than ``placed_with`` (the settings
    the predictions were placed with; default: ``settings``) are placed again in the predictions'
    frames."""
    placed_with = settings if placed_with is None else placed_with
    by_name = {p.capture: p for p in predictions}
    unknown = set(by_name) - {f"{o}/{int(k)}" for o, k in zip(truth["object"], truth["capture"])}
    if unknown:
        log.warning("%d predictions have no truth and are not scored: %s", len(unknown), ", ".join(sorted(unknown)))
    rows, details = [], []
    for _, true in truth.iterrows():
        obj, k = true["object"], int(true["capture"])
        prediction = by_name.get(f"{obj}/{k}")
        placed_by = {} if prediction is None else _placed(prediction, true, settings, oracle, placed_with)
        for method in METHODS:
            placed = placed_by.get(method)
            scored = setting_errors(placed, true) if placed is not None else {
                "rotation_error_deg": 180.0, "grasp_error_diag": 1.0, "grasp_iou": 0.0}
            rows.append({"object": obj, "method": method, **scored})
        if prediction is not None:
            details.append({"object": obj, "capture": k, "true_class": true.get("class"), "class": prediction.cls,
                            "probability": prediction.probability, "most_similar_object": prediction.alignment.match,
                            "end_confidence": prediction.alignment.confidence, **rows[-len(METHODS)]})
        else:
            details.append({"object": obj, "capture": k, "true_class": true.get("class"), "class": None})
    errors = pd.DataFrame(rows, columns=list(ERROR_COLUMNS))
    detail = pd.DataFrame(details).drop(columns=["method"], errors="ignore")
    return SettingsEvaluation(errors, detail, list(predictions), list(rejections), truth, placed_with)
