"""Clusters -> handover classes: the objects' clusters and each cluster's settings (thesis section 4.1).

:func:`assignment_table` counts the samples of each object in each cluster (the heat map of
Fig 4.5), :func:`assign_objects` gives every object the cluster most of its samples fall in (Table
4.2) and :func:`cluster_kinds` names the clusters by the objects they hold; :func:`cluster_settings`
turns the clusters back into handover settings.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from handoverlib.errors import ClusteringError


def assignment_table(objects: pd.Series, labels: np.ndarray, k: int) -> pd.DataFrame:
    """The heat map of Fig 4.5: samples of each object (rows) in each cluster (columns 0..k-1).

    A sample without an object (null) is a :class:`ClusteringError`, not dropped.
    """
    objects = pd.Series(np.asarray(objects), name="object")
    labels = np.asarray(labels)
    if len(objects) != len(labels):
        raise ClusteringError(f"{len(objects)} objects for {len(labels)} cluster labels: give one per sample")
    if objects.isna().any():
        raise ClusteringError(f"{int(objects.isna().sum())} of {len(objects)} samples have no object (null); "
                              "name their object or drop them")
    table = pd.crosstab(objects, pd.Series(labels, name="cluster"))
    return table.reindex(columns=range(k), fill_value=0)


def assign_objects(heat: pd.DataFrame, rule: str = "plurality") -> pd.DataFrame:
    """Each object's cluster from its row of the heat map.

    ``rule="plurality"`` (the thesis's exception, default) gives an object without a majority its
    largest cluster and flags it; ``"majority"`` leaves it unassigned (cluster -1). Clusters are
    then named by how many objects they hold: ``class`` (2 or more), ``outlier`` (1), ``noise`` (0).
    """
    if rule not in ("plurality", "majority"):
        raise ValueError(f"unknown rule {rule!r}: use 'plurality' or 'majority'")
    if heat.empty:
        raise ClusteringError("no objects to assign")
    share = heat.div(heat.sum(axis=1), axis=0)
    best = share.idxmax(axis=1)
    majority = share.max(axis=1) > 0.5
    cluster = best.where(majority | (rule == "plurality"), -1)
    out = pd.DataFrame({"cluster": cluster.astype(int), "share": share.max(axis=1).round(3),
                        "samples": heat.sum(axis=1), "by_plurality": ~majority})
    out["cluster_kind"] = out["cluster"].map(cluster_kinds(heat, out)).fillna("unassigned")
    return out


def cluster_kinds(heat: pd.DataFrame, assignment: pd.DataFrame) -> pd.Series:
    """Every cluster's kind: ``class``, ``outlier`` or ``noise`` (no object assigned)."""
    counts = assignment.loc[assignment["cluster"] >= 0, "cluster"].value_counts()
    return pd.Series({c: "class" if counts.get(c, 0) >= 2 else "outlier" if counts.get(c, 0) == 1 else "noise"
                      for c in heat.columns}, name="kind")


def cluster_settings(samples: pd.DataFrame, labels: np.ndarray, convention: str = "corrected") -> pd.DataFrame:
    """Mean handover features of each cluster, as settings a robot uses.

    ``rotation_deg``: presented rotation (degrees, clockwise on screen); ``grasp_offset``: the
    grasp centre relative to the object centre as a fraction of the object's diagonal (x, y);
    ``grasp_area_ratio``: grasp area over object area.
    """
    turn = 180.0 if convention == "thesis-code" else 360.0
    frame = samples.assign(cluster=labels)
    rows = []
    for c, g in frame.groupby("cluster"):
        # rotation as a circular mean, so a cluster straddling the jump is not averaged to 0
        angle = np.radians(g["rotation_z"] * turn)
        direction = np.array([g["direction_x"].mean(), g["direction_y"].mean()])
        norm = np.hypot(*direction)
        unit = direction / norm if norm > 0 else direction
        rows.append({"cluster": int(c), "samples": len(g),
                     "rotation_deg": float(np.degrees(np.arctan2(np.sin(angle).mean(), np.cos(angle).mean()))),
                     "distance_ratio": float(g["distance_ratio"].mean()), "area_ratio": float(g["area_ratio"].mean()),
                     "direction_x": float(unit[0]), "direction_y": float(unit[1]),
                     "grasp_offset_x": float(unit[0] * g["distance_ratio"].mean()),
                     "grasp_offset_y": float(unit[1] * g["distance_ratio"].mean()),
                     **_grasp_shape(g)})
    return pd.DataFrame(rows).set_index("cluster")


def _grasp_shape(g: pd.DataFrame) -> dict[str, float]:
    """Mean aspect (width / height) and angle (degrees) of a cluster's grasp rectangles, if known."""
    if not {"grasp_width", "grasp_height", "grasp_angle"} <= set(g):
        return {}
    aspect = np.exp(np.log(g["grasp_width"].clip(lower=1e-6) / g["grasp_height"].clip(lower=1e-6)).mean())
    return {"grasp_aspect": float(aspect), "grasp_angle": float(g["grasp_angle"].mean())}
