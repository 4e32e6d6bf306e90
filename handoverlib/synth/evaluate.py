"""Measuring the per-frame extraction against a synthetic study's truth."""
from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from handoverlib.clustering.comparison import class_agreement
from handoverlib.clustering.settings import ClusteringConfig, cluster_samples
from handoverlib.frames.extract import ExtractionConfig, Observation, analyse_frame
from handoverlib.frames.tags import TagDetector
from handoverlib.study.observation import read_study_frame
from handoverlib.study.layout import Study

if TYPE_CHECKING:
    from handoverlib.study.extraction import StudyExtraction


def truth_homography(row: pd.Series) -> np.ndarray:
    """The true reference -> frame homography of a ``truth/frames.csv`` row."""
    return np.array([float(v) for v in row["homography"].split()]).reshape(3, 3)


def truth_polygon(row: pd.Series) -> np.ndarray:
    """The true hand outline of a ``truth/frames.csv`` row, reference px, shape (n, 2)."""
    return np.array([float(v) for v in row["grasp_polygon"].split()]).reshape(-1, 2)


def angle_difference(a_deg, b_deg):
    """Smallest absolute difference of two angles, degrees."""
    return np.abs((np.asarray(a_deg) - np.asarray(b_deg) + 180) % 360 - 180)


def evaluate_frames(study: Study, frames: pd.DataFrame, settings: ExtractionConfig = ExtractionConfig(),
                    progress: bool = False) -> pd.DataFrame:
    """Run the per-frame extraction on ``frames`` (rows of ``truth/frames.csv``) and compare.

    Returns one row per frame: whether the tag was located, the rotation error (degrees), the
    grasp centre error against the rectangle a perfect segmentation would fit (reference px),
    the ratio of the grasp areas, and the rejection reason when there is one.
    """
    rows = []
    objects = study.objects
    with TagDetector() as detector:
        for _, truth in tqdm(frames.iterrows(), total=len(frames), disable=not progress, desc="frames"):
            frame = read_study_frame(study, truth["session"], truth["frame"])
            analysis = analyse_frame(frame, objects, detector, settings)
            pose, result = analysis.pose, analysis.result
            row = {"session": truth["session"], "frame": truth["frame"], "object": truth["object"],
                   "phase": truth["phase"], "giver": truth["giver"],
                   "located": pose is not None,
                   "rotation_error_deg": angle_difference(np.degrees(pose.rotation), truth["rotation_deg"])
                   if pose is not None else np.nan,
                   "reason": "" if isinstance(result, Observation) else result.reason.value,
                   "grasp_centre_error_px": np.nan, "grasp_area_ratio": np.nan}
            if isinstance(result, Observation) and truth["grasp_area"] > 0:
                row["grasp_centre_error_px"] = float(np.hypot(result.grasp.centre[0] - truth["grasp_rect_cx"],
                                                              result.grasp.centre[1] - truth["grasp_rect_cy"]))
                row["grasp_area_ratio"] = result.grasp.area / truth["grasp_rect_area"]
            rows.append(row)
    return pd.DataFrame(rows)


def summarise(evaluation: pd.DataFrame) -> dict[str, float]:
    """The headline numbers of :func:`evaluate_frames`."""
    return {"frames": len(evaluation),
            "tag_decoded": float(evaluation["located"].mean()),
            "rotation_error_median_deg": float(evaluation["rotation_error_deg"].median()),
            "rotation_error_p95_deg": float(evaluation["rotation_error_deg"].quantile(0.95)),
            "grasp_found": float(evaluation["grasp_centre_error_px"].notna().mean()),
            "grasp_centre_error_median_px": float(evaluation["grasp_centre_error_px"].median()),
            "grasp_centre_error_p90_px": float(evaluation["grasp_centre_error_px"].quantile(0.9))}


def evaluate_filter(frames: pd.DataFrame, truth: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float]]:
    """Precision and recall of the handover-moment filter against the truth's phases.

    ``frames`` is :attr:`StudyExtraction.frames`; a frame is taken as a handover moment when it
    is an observation with no ``filter_reason``. Returns the share of each true phase that was
    taken, and the headline precision and recall (moment frames are the positives).
    """
    merged = truth[["session", "frame", "phase"]].merge(frames[["session", "frame", "status", "filter_reason"]],
                                                         on=["session", "frame"], how="left")
    taken = (merged["status"] == "observation") & (merged["filter_reason"].fillna("") == "")
    merged["taken"] = taken
    per_phase = merged.groupby("phase", sort=False)["taken"].agg(frames="size", taken="sum")
    per_phase["share_taken"] = per_phase["taken"] / per_phase["frames"]
    positive = merged["phase"] == "moment"
    tp = int((taken & positive).sum())
    precision = tp / max(int(taken.sum()), 1)
    recall = tp / max(int(positive.sum()), 1)
    return per_phase, {"precision": precision, "recall": recall, "taken": int(taken.sum()), "moments": int(positive.sum())}


def evaluate_samples(samples: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """Per-sample errors against the truth: rotation (degrees) and grasp centre (reference px)."""
    merged = samples.merge(truth, on=["session", "frame"], suffixes=("", "_true"))
    merged["rotation_error_deg"] = angle_difference(merged["rotation_deg"], merged["rotation_deg_true"])
    merged["grasp_centre_error_px"] = np.hypot(merged["grasp_cx"] - merged["grasp_rect_cx"],
                                               merged["grasp_cy"] - merged["grasp_rect_cy"])
    # a true grasp rectangle of no area (the hand only touching the mask's edge) has no ratio
    merged["grasp_area_ratio"] = (merged["grasp_width"] * merged["grasp_height"]
                                  / merged["grasp_rect_area"].where(merged["grasp_rect_area"] > 0))
    return merged


def errors_by_convention(samples: Mapping[str, pd.DataFrame], truth: pd.DataFrame) -> pd.DataFrame:
    """Median and 90th-percentile rotation and grasp-centre errors against the truth, one column
    per convention (rows: ``rotation_error_deg_median``, ..., ``grasp_centre_error_px_p90``).

    ``samples``: convention -> samples table of the same twin; ``truth``: its frames truth.
    """
    columns = {}
    for convention, table in samples.items():
        errors = evaluate_samples(table, truth)
        columns[convention] = {f"{name}_{label}": float(errors[name].quantile(q))
                               for name in ("rotation_error_deg", "grasp_centre_error_px")
                               for label, q in (("median", 0.5), ("p90", 0.9))}
    return pd.DataFrame(columns)


def compare_extractions(runs: Mapping[str, "StudyExtraction"], truth: pd.DataFrame | Mapping[str, pd.DataFrame],
                        clustering: ClusteringConfig, true_classes: Mapping[str, str] | None = None) -> pd.DataFrame:
    """Extractions of the same twin side by side against its truth, one row per run.

    Columns: ``rotation_error_median_deg``, ``rotation_error_p90_deg``, ``rotation_error_max_deg``
    (samples against the truth, degrees), ``grasp_centre_error_median_px`` (reference px), the
    handover moments' ``precision`` and ``recall``
    (:func:`evaluate_filter`), ``samples``, ``rejections``, the clustering's chosen ``k`` (the
    ``clustering`` settings, the same for every run) and ``ari`` (adjusted Rand index of the
    objects' clusters against ``true_classes``; NaN without them), and
    ``frames_differing_from_first``: frames whose status or reason differs from the first run's.

    Parameters
    ----------
    runs : mapping
        Name -> :class:`~handoverlib.study.extraction.StudyExtraction` of the same study.
    truth : DataFrame or mapping
        The twin's ``truth/frames.csv``, or one per run (name -> table: twins of the same scenes,
        such as the tagged and the tag-free twin).
    clustering : ClusteringConfig
    true_classes : mapping, optional
        Object -> true class.
    """
    rows, first = {}, None
    for name, run in runs.items():
        own = truth[name] if isinstance(truth, Mapping) else truth
        measured = evaluate_samples(run.samples, own)
        errors = measured["rotation_error_deg"]
        _, found = evaluate_filter(run.frames, own)
        clustered = cluster_samples(run.samples, clustering)
        statuses = run.frames.set_index(["session", "frame"])[["status", "reason"]].fillna("")
        first = statuses if first is None else first
        mine = statuses.reindex(first.index)
        rows[name] = {"rotation_error_median_deg": float(errors.median()),
                      "rotation_error_p90_deg": float(errors.quantile(0.9)),
                      "rotation_error_max_deg": float(errors.max()),
                      "grasp_centre_error_median_px": float(measured["grasp_centre_error_px"].median()),
                      "precision": found["precision"], "recall": found["recall"],
                      "samples": len(run.samples), "rejections": len(run.rejections),
                      "k": int(clustered.model.k_),
                      "ari": class_agreement(clustered.assignment, true_classes) if true_classes else float("nan"),
                      "frames_differing_from_first": int((mine != first).any(axis=1).sum())}
    return pd.DataFrame.from_dict(rows, orient="index")
