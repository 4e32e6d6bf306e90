"""Every number the thesis reports next to ours: ``reports/<profile>/comparison.csv``.

The thesis's numbers come from ``reference-results.yaml``; ours from the tables the notebooks
wrote. A number a profile did not produce is left empty, never filled from the thesis. Left out:
the heat map's counts (Fig 4.5) and the principal axes (Table 4.1), whose cluster numbers and
signs are arbitrary; both are drawn next to the thesis's in the clustering section instead.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import pandas as pd

COLUMNS = ["section", "quantity", "thesis", "ours", "difference"]
STATS = ("min", "max", "mean", "std")      # the order of the thesis's [min, max, mean, std] lists


def _read(path: Path, **kwargs) -> pd.DataFrame | None:
    return pd.read_csv(path, **kwargs) if path.is_file() else None


def _row(section: str, quantity: str, thesis: Any, ours: Any) -> dict:
    numeric = isinstance(thesis, (int, float)) and isinstance(ours, (int, float)) and not pd.isna(ours)
    return {"section": section, "quantity": quantity, "thesis": thesis, "ours": ours,
            "difference": float(ours) - float(thesis) if numeric else None}


def _clustering(reference: dict, folder: Path) -> Iterator[dict]:
    thesis = reference.get("clustering_results") or {}
    choice = json.loads((folder / "choice.json").read_text()) if (folder / "choice.json").is_file() else {}
    yield _row("4.1 clustering", "chosen k", thesis.get("chosen_k"), choice.get("k"))
    yield _row("4.1 clustering", "elbow range", str(thesis.get("elbow_range")),
               str(choice["elbow_range"]) if "elbow_range" in choice else None)
    axes = _read(folder / "table4_1_principal_axes.csv", index_col=0)
    yield _row("4.1 clustering", "variance kept by the PCA (Table 4.1, Fig 4.1)", thesis.get("pca_variance_kept"),
               float(axes["variance_ratio"].sum()) if axes is not None else None)
    sweep = _read(folder / "fig4_2_k_sweep.csv", index_col="k")
    for k, value in (thesis.get("mean_silhouette_by_k") or {}).items():
        ours = float(sweep.loc[int(k), "mean_silhouette"]) if sweep is not None and int(k) in sweep.index else None
        yield _row("4.1 clustering", f"mean silhouette, k = {k} (Fig 4.2)", value, ours)
    assignment = _read(folder / "table4_2_assignment.csv", index_col=0)
    for name, objects in (thesis.get("cluster_assignment") or {}).items():
        if not objects:
            continue
        ours = None
        if assignment is not None:
            ours = ", ".join(f"{o}: {assignment.loc[o, 'cluster'] if o in assignment.index else '-'}" for o in objects)
        yield _row("4.1 clustering", f"our clusters of the objects of thesis cluster '{name}' (Table 4.2)",
                   ", ".join(objects), ours)


def _classification(reference: dict, folder: Path) -> Iterator[dict]:
    results = (reference.get("classification") or {}).get("results") or {}
    table44 = _read(folder / "table4_4_accuracy.csv")
    for split, stats in (results.get("table_4_4") or {}).items():
        for stat, value in stats.items():
            ours = None
            if table44 is not None:
                hit = table44[(table44["run"] == "ours, leakage-free") & (table44["set"] == split)]
                ours = float(hit[stat].iloc[0]) if len(hit) else None
            yield _row("4.2 classification", f"{split} accuracy, {stat} over folds (Table 4.4)", value, ours)
    table45 = _read(folder / "table4_5_per_object.csv", index_col="object")
    for obj, values in (results.get("table_4_5_test_accuracy_per_object") or {}).items():
        for stat, value in zip(STATS, values):
            ours = float(table45.loc[obj, stat]) if table45 is not None and obj in table45.index else None
            yield _row("4.2 classification", f"test accuracy of {obj}, {stat} over folds (Table 4.5)", value, ours)
    table46 = _read(folder / "table4_6_precision_recall.csv", index_col="class")
    best = json.loads((folder / "best_fold.json").read_text()) if (folder / "best_fold.json").is_file() else {}
    for cls, values in (results.get("table_4_6_best_fold") or {}).items():
        if not isinstance(values, dict):
            yield _row("4.2 classification", f"{cls.replace('_', ' ')} of the best fold (Table 4.6)", values,
                       best.get(cls))
            continue
        for metric, value in values.items():
            ours = float(table46.loc[cls, metric]) if table46 is not None and cls in table46.index else None
            yield _row("4.2 classification", f"{metric} of class {cls}, best fold (Table 4.6)", value, ours)


def _object_impact(reference: dict, folder: Path) -> Iterator[dict]:
    published = ((reference.get("classification") or {}).get("object_impact") or {}).get("table_4_9") or {}
    table = _read(folder / "table4_9_impact.csv", index_col="objects")
    for n, sets in published.items():
        for split, values in sets.items():
            for stat, value in zip(STATS, values):
                ours = (float(table.loc[int(n), f"{split}_{stat}"]) if table is not None and int(n) in table.index
                        else None)
                yield _row("4.2 object impact", f"{split} accuracy with {n} objects, {stat} (Table 4.9)", value, ours)


def comparison_table(report_dir: str | Path, reference: dict | None) -> pd.DataFrame:
    """Thesis number, ours and the difference (ours - thesis) for every number the thesis reports.

    Parameters
    ----------
    report_dir : path
        ``reports/<profile>``: its ``clustering/``, ``classification/`` and ``object_impact/`` tables.
    reference : dict or None
        ``reference-results.yaml``; None gives an empty table.
    """
    if not reference:
        return pd.DataFrame(columns=COLUMNS)
    report_dir = Path(report_dir)
    rows = [*_clustering(reference, report_dir / "clustering"),
            *_classification(reference, report_dir / "classification"),
            *_object_impact(reference, report_dir / "object_impact")]
    return pd.DataFrame(rows, columns=COLUMNS)
