"""Every number the thesis reports next to ours: ``reports/<profile>/comparison.csv``.

The thesis's numbers come from ``reference-results.yaml``; ours from the ``results.json`` each
notebook records through its :class:`~handoverlib.workflow.notebook.Section`; which stands next to
which is declared once, in :data:`handoverlib.workflow.registry.COMPARISONS`. A number a profile
did not produce is left empty, never filled from the thesis. Left out: the heat map's counts
(Fig 4.5) and the principal axes (Table 4.1), whose cluster numbers and signs are arbitrary; both
are drawn next to the thesis's in the clustering section instead.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from handoverlib.workflow.registry import COMPARISONS, leaves, lookup

COLUMNS = ["section", "quantity", "thesis", "ours", "difference"]
RESULTS_FILE = "results.json"


def read_results(section_dir: Path) -> dict:
    """A section's recorded results (empty when the notebook did not run or recorded none)."""
    path = Path(section_dir) / RESULTS_FILE
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except ValueError:
        return {}


def _shown(value: Any) -> Any:
    return str(value) if isinstance(value, (list, tuple)) else value


def _row(section: str, quantity: str, thesis: Any, ours: Any) -> dict:
    numeric = (isinstance(thesis, (int, float)) and isinstance(ours, (int, float)) and not isinstance(ours, bool)
               and not pd.isna(ours))
    return {"section": section, "quantity": quantity, "thesis": _shown(thesis), "ours": _shown(ours),
            "difference": float(ours) - float(thesis) if numeric else None}


def comparison_table(report_dir: str | Path, reference: dict | None) -> pd.DataFrame:
    """Thesis number, ours and the difference (ours - thesis) for every number the thesis reports.

    Parameters
    ----------
    report_dir : path
        ``reports/<profile>``: the ``results.json`` of its sections.
    reference : dict or None
        ``reference-results.yaml``; None gives an empty table.
    """
    if not reference:
        return pd.DataFrame(columns=COLUMNS)
    report_dir = Path(report_dir)
    results = {}
    rows = []
    for comparison in COMPARISONS:
        published = lookup(reference, comparison.thesis)
        if published is None:
            continue
        if comparison.section not in results:
            results[comparison.section] = read_results(report_dir / comparison.section)
        ours_all = lookup(results[comparison.section], comparison.ours)
        for keys, value in leaves(published, comparison.stats):
            if value is None or value == []:
                continue
            if comparison.derive is not None:
                ours = comparison.derive(ours_all, keys, value)
            else:
                ours = lookup(ours_all, keys) if keys else ours_all
            rows.append(_row(comparison.report_section, comparison.label(*keys), value, ours))
    return pd.DataFrame(rows, columns=COLUMNS)
