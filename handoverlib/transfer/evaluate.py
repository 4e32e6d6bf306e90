"""Predicted settings scored against the twin's truth (``truth/captures.csv``).

Per capture and method: the rotation error (degrees, circular, of the rotation to apply), the
grasp-centre error (px over the object's diagonal) and the grasp rectangles' IoU, with the end
the prediction chose; the same with the end from the truth (``axis_error_deg``: the error of the
axis alone, modulo the end, and ``axis_grasp_error_diag``); how the frame was found (``frame``:
"tag" or "shape"), whether the end was said (``end_said``) and was right (``end_right``). The
twin's test captures are scored twice: untagged (``test``) and shot again with the new objects'
tags on (``test-tagged``, their references in ``test-objects/``). The twin's
truth of an object is its behaviour's main style applied to its geometry as photographed (no
tag's label on a new object), with no person's bias
(:func:`handoverlib.synth.truth.capture_setting_truth`).
"""
from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from handoverlib.rgbd.segmentation import SegmentationConfig
from handoverlib.rgbd.capture import read_capture
from handoverlib.study.layout import CAPTURE_FOLDERS, TEST_OBJECTS
from handoverlib.errors import HandoverError
from handoverlib.transfer.estimators import angular_difference
from handoverlib.transfer.learn import SettingsModel
from handoverlib.transfer.place import PlacedSetting, box_iou
from handoverlib.transfer.frame import direction
from handoverlib.transfer.predict import (Rejection, SettingPrediction, place_class_setting, predict_settings,
                                          shape_alignment)

log = logging.getLogger(__name__)

METHODS: tuple[str, ...] = ("ours", "thesis-class-mean", "nearest-object")
ERROR_COLUMNS: tuple[str, ...] = ("object", "method", "rotation_error_deg", "grasp_error_diag", "grasp_iou",
                                  "frame", "axis_error_deg", "axis_grasp_error_diag", "end_said", "end_right")
#: The twin's splits of new-object captures, and where each finds its frame.
SPLITS = {"test": "shape", "test-tagged": "tag"}
#: What a capture that gave no setting scores, for every method.
MISS = {"rotation_error_deg": 180.0, "grasp_error_diag": 1.0, "grasp_iou": 0.0, "axis_error_deg": 90.0,
        "axis_grasp_error_diag": 1.0, "end_said": False, "end_right": False}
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
    table["name"] = [capture_name(o, int(k), split) for o, k in zip(table["object"], table["capture"])]
    table["grasp_box"] = [np.array(str(b).split(), np.float64).reshape(4, 2) for b in table["grasp_box"]]
    return table


def capture_name(obj: str, k: int, split: str = "test") -> str:
    """A twin's capture as predictions name it: ``object/k``, ``object/k tagged`` for ``test-tagged``."""
    return f"{obj}/{k}" + (" tagged" if split == "test-tagged" else "")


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
        """Per frame ("tag", "shape") and method: :func:`summarise_errors`."""
        return summarise_errors(self.errors, ["frame", "method"])

    def rescored(self, settings: SettingsModel | None = None, oracle: "Oracle" = "none") -> "SettingsEvaluation":
        """The same predictions (the same segmentations, classes and frames) scored again, with
        other ``settings`` placed in the frames found (another estimator's) or with an ``oracle``
        (see :func:`evaluate_settings`): no capture is read, segmented or classified again."""
        return score_predictions(self.predictions, self.rejections, self.truth, settings or self.settings,
                                 oracle=oracle, placed_with=self.settings)


def segmentation_errors(evaluation: SettingsEvaluation) -> pd.DataFrame:
    """How each scored untagged capture's object was segmented, against the twin's true silhouette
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
    masks = {p.capture: p.mask for p in evaluation.predictions if p.frame_source == "shape"}
    rows = []
    for _, true in evaluation.truth[evaluation.truth["split"] == "test"].iterrows():
        mask = masks.get(true["name"])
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
    """Grouped ``by``: medians, means and the shares within the acceptance bounds of the errors
    with the end chosen; how often the end was said (``coverage``) and right where said
    (``committed_precision``), the medians over the captures whose end was said; and the
    medians with the end from the truth (the axis alone) over all captures."""
    grouped = errors.groupby(list(by), sort=False)
    said = errors[errors["end_said"].astype(bool)].groupby(list(by), sort=False)
    out = pd.DataFrame({
        "captures": grouped.size(),
        "median_rotation_error_deg": grouped["rotation_error_deg"].median(),
        "mean_rotation_error_deg": grouped["rotation_error_deg"].mean(),
        "within_15_deg": grouped["rotation_error_deg"].apply(lambda v: float((v <= 15).mean())),
        "median_grasp_error_diag": grouped["grasp_error_diag"].median(),
        "mean_grasp_error_diag": grouped["grasp_error_diag"].mean(),
        "within_0_10_diag": grouped["grasp_error_diag"].apply(lambda v: float((v <= 0.10).mean())),
        "median_grasp_iou": grouped["grasp_iou"].median(),
        "coverage": grouped["end_said"].apply(lambda v: float(v.astype(bool).mean())),
        "committed_precision": said["end_right"].apply(lambda v: float(v.astype(bool).mean())),
        "committed_median_rotation_error_deg": said["rotation_error_deg"].median(),
        "committed_median_grasp_error_diag": said["grasp_error_diag"].median(),
        "median_axis_error_deg": grouped["axis_error_deg"].median(),
        "median_axis_grasp_error_diag": grouped["axis_grasp_error_diag"].median()})
    if list(by) == ["method"]:
        out = out.reindex([m for m in METHODS if m in out.index] or list(METHODS))   # no captures: a row of NaN each
    return out


def settings_checks(summary: pd.DataFrame, per_object: pd.DataFrame) -> pd.DataFrame:
    """The new-object settings' targets against ``summary`` (:meth:`SettingsEvaluation.summary`)
    and ``per_object`` (:func:`summarise_errors` by frame, object and method): one row per
    target, ``measured`` beside ``target`` and whether it is ``met`` (NaN measured: not met)."""
    rows = []

    def check(name: str, measured: float, target: str, met: bool) -> None:
        rows.append({"check": name, "measured": round(float(measured), 4), "target": target,
                     "met": bool(met) if np.isfinite(measured) else False})

    def value(frame: str, method: str, column: str) -> float:
        return float(summary.loc[(frame, method), column]) if (frame, method) in summary.index else float("nan")

    tag = {m: (value("tag", m, "median_rotation_error_deg"), value("tag", m, "median_grasp_error_diag")) for m in METHODS}
    check("tag: ours, median rotation error (deg)", tag["ours"][0], "<= 5", tag["ours"][0] <= 5)
    check("tag: ours, median grasp error (diagonal)", tag["ours"][1], "<= 0.07", tag["ours"][1] <= 0.07)
    for base in METHODS[1:]:
        check(f"tag: {base}, median rotation error (deg)", tag[base][0], "above ours", tag[base][0] > tag["ours"][0])
        check(f"tag: {base}, median grasp error (diagonal)", tag[base][1], "above ours", tag[base][1] > tag["ours"][1])
    check("shape: ours, median axis error (deg)", value("shape", "ours", "median_axis_error_deg"), "<= 10",
          value("shape", "ours", "median_axis_error_deg") <= 10)
    objects = per_object.xs(("shape", "ours"), level=("frame", "method")) if len(per_object) else per_object
    within = int((objects["median_axis_error_deg"] <= 15).sum()) if len(objects) else 0
    check("shape: objects whose median axis error is <= 15 deg", within, f">= {max(len(objects) - 2, 0)} of {len(objects)}",
          len(objects) > 0 and within >= len(objects) - 2)
    precision = value("shape", "ours", "committed_precision")
    check("shape: ends said right (committed precision)", precision, ">= 0.95", precision >= 0.95)
    check("shape: share of captures whose end is said (coverage)", value("shape", "ours", "coverage"), "reported", True)
    return pd.DataFrame(rows, columns=["check", "measured", "target", "met"])


def study_captures(study, split: str = "test") -> list[tuple[str, int, Path, Path]]:
    """(object, capture number, colour path, depth path) of every capture of ``split``."""
    return [(obj, int(colour.stem), colour, depth) for obj, pairs in study.captures(split).items()
            for colour, depth in pairs]


Oracle = Literal["none", "frame", "frame+class"]


def _placed(prediction: SettingPrediction, true, settings: SettingsModel, oracle: Oracle,
            placed_with: SettingsModel) -> tuple[dict[str, PlacedSetting], dict[str, PlacedSetting], bool]:
    """Each method's setting with the end chosen and with the end from the truth, and whether the chosen end was right."""
    alignment = prediction.alignment
    if oracle != "none":
        cls = true["class"] if oracle == "frame+class" and true["class"] in settings.classes else prediction.cls
        alignment = shape_alignment(prediction.mask, cls, settings, up=direction(true["up_deg"]))
    else:
        cls = prediction.cls
    if oracle == "none" and settings is placed_with:
        chosen = {"ours": prediction.setting, **prediction.baselines}
    else:
        ours, baselines = place_class_setting(alignment, cls, settings)
        chosen = {"ours": ours, **baselines}
    right = float(alignment.frame.up @ direction(true["up_deg"])) > 0
    if right:
        return chosen, chosen, True
    ours, baselines = place_class_setting(replace(alignment, frame=alignment.frame.turned(2)), cls, settings)
    return chosen, {"ours": ours, **baselines}, False


def evaluate_settings(saved, settings: SettingsModel, study, *, splits: Sequence[str] = tuple(SPLITS),
                      depth_config: SegmentationConfig = SegmentationConfig(), oracle: Oracle = "none",
                      end_threshold: float | None = None, progress: bool = True) -> SettingsEvaluation:
    """Predict the setting of every capture of a twin ``study``'s ``splits`` (those it has; the
    tagged ones with the new objects' references of ``test-objects/``, whose tags give their
    frames) and score ours and the two baselines (:data:`METHODS`) against its truth; a
    rejected capture scores as a miss for every method (:data:`MISS`).

    ``oracle`` is a diagnostic: ``"frame"`` gives every method the object's true end and axis
    (the candidate frame of the segmented object nearest the truth's ``up_deg``), ``"frame+class"``
    the true class too, so that what each stage costs can be told apart
    (:meth:`SettingsEvaluation.rescored` scores the same predictions so without predicting again)."""
    from handoverlib.frames.objects import load_objects

    truths, captures = [], []
    folder = study.root / TEST_OBJECTS
    objects = load_objects(folder, {int(t): v[0] for t, v in (study.description.get("test_objects") or {}).items()}) \
        if (folder / "objects.db").is_file() else None
    for split in splits:
        if split != "test" and not (study.root / CAPTURE_FOLDERS[split]).is_dir():
            continue
        truths.append(read_setting_truth(study, split))
        captures += [read_capture(colour, depth, name=capture_name(obj, k, split)) for obj, k, colour, depth in
                     tqdm(study_captures(study, split), desc=f"settings: {split} captures", unit="capture",
                          disable=not progress)]
    truth = pd.concat(truths, ignore_index=True)
    predictions, rejections = predict_settings(saved, settings, captures, depth_config=depth_config,
                                               end_threshold=end_threshold, objects=objects)
    return score_predictions(predictions, rejections, truth, settings, oracle=oracle)


def score_predictions(predictions: Sequence[SettingPrediction], rejections: Sequence[Rejection], truth: pd.DataFrame,
                      settings: SettingsModel, *, oracle: Oracle = "none",
                      placed_with: SettingsModel | None = None) -> SettingsEvaluation:
    """Score ``predictions`` (named by :func:`capture_name`) against every capture of ``truth``
    (:func:`read_setting_truth`), in its order; a capture of the truth without a prediction
    (rejected, or its files missing) is a miss for every method, and a prediction of no capture
    of the truth is left out with a warning. ``settings`` other than ``placed_with`` (the settings
    the predictions were placed with; default: ``settings``) are placed again in the predictions'
    frames."""
    placed_with = settings if placed_with is None else placed_with
    by_name = {p.capture: p for p in predictions}
    unknown = set(by_name) - set(truth["name"])
    if unknown:
        log.warning("%d predictions have no truth and are not scored: %s", len(unknown), ", ".join(sorted(unknown)))
    rows, details = [], []
    for _, true in truth.iterrows():
        obj, k = true["object"], int(true["capture"])
        prediction = by_name.get(true["name"])
        frame = SPLITS.get(true["split"], "shape") if prediction is None else prediction.frame_source
        chosen, true_end, right = ({}, {}, False) if prediction is None else _placed(prediction, true, settings, oracle,
                                                                                      placed_with)
        for method in METHODS:
            if method in chosen:
                axis = setting_errors(true_end[method], true)
                scored = {**setting_errors(chosen[method], true), "axis_error_deg": axis["rotation_error_deg"],
                          "axis_grasp_error_diag": axis["grasp_error_diag"],
                          "end_said": bool(prediction.end_said), "end_right": bool(right)}
            else:
                scored = dict(MISS)
            rows.append({"object": obj, "method": method, "frame": frame, **scored})
        detail = {"object": obj, "capture": k, "split": true["split"], "frame": frame, "true_class": true.get("class")}
        if prediction is not None:
            detail.update({"class": prediction.cls, "probability": prediction.probability,
                           "most_similar_object": prediction.alignment.match,
                           "end_confidence": prediction.alignment.confidence,
                           "end_probability": prediction.end_probability, **rows[-len(METHODS)]})
        else:
            detail["class"] = None
        details.append(detail)
    errors = pd.DataFrame(rows, columns=list(ERROR_COLUMNS))
    detail = pd.DataFrame(details).drop(columns=["method"], errors="ignore")
    return SettingsEvaluation(errors, detail, list(predictions), list(rejections), truth, placed_with)
