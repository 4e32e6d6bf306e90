"""The clustering stage's tables, written under the report's file names.

``handover cluster`` and ``notebooks/02_clustering.py`` both write them with
:func:`write_clustering_tables`, so a table has one name wherever it is made: the names are the
report's (``table4_1_principal_axes.csv``, ``fig4_2_k_sweep.csv``...), :data:`TABLE_FILES`.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, fields
from pathlib import Path

import pandas as pd

from handoverlib.clustering.assignment import cluster_settings
from handoverlib.clustering.comparison import compare_clusterers
from handoverlib.clustering.estimator import HandoverClustering
from handoverlib.errors import ClusteringError
from handoverlib.files import atomic_writes

log = logging.getLogger(__name__)

#: Each table of :class:`ClusteringTables` -> its file in the output folder.
TABLE_FILES: dict[str, str] = {
    "choice": "choice.json",
    "principal_axes": "table4_1_principal_axes.csv",
    "k_sweep": "fig4_2_k_sweep.csv",
    "heat_map": "fig4_5_heat_map.csv",
    "assignment": "table4_2_assignment.csv",
    "clusterers": "clusterers.csv",
    "clusterers_assignment": "clusterers_assignment.csv",
    "cluster_settings": "cluster_settings.csv",
}


@dataclass
class ClusteringTables:
    """The tables of one clustering (thesis section 4.1).

    Attributes
    ----------
    choice : dict
        The chosen k and how (:meth:`HandoverClustering.choice`).
    principal_axes : DataFrame
        Table 4.1: components x features, with the variance each keeps.
    k_sweep : DataFrame
        Fig 4.2's numbers: inertia and mean silhouette by k.
    heat_map : DataFrame
        Fig 4.5's numbers: samples of each object (rows) in each cluster (columns).
    assignment : DataFrame
        Table 4.2: each object's cluster, sorted by cluster then share, with ``true_class`` when known.
    clusterers, clusterers_assignment : DataFrame
        Other clusterers beside k-means (:func:`compare_clusterers`): the summary and every object's
        cluster per method.
    cluster_settings : DataFrame
        The handover settings of every cluster (:func:`cluster_settings`).
    """

    choice: dict
    principal_axes: pd.DataFrame
    k_sweep: pd.DataFrame
    heat_map: pd.DataFrame
    assignment: pd.DataFrame
    clusterers: pd.DataFrame
    clusterers_assignment: pd.DataFrame
    cluster_settings: pd.DataFrame

    def write(self, out_dir: str | Path) -> list[Path]:
        """Write every table into ``out_dir`` (made if missing) under :data:`TABLE_FILES`; the paths.

        Raises
        ------
        ClusteringError
            ``out_dir`` is an existing file, or a folder or table cannot be made there.
        """
        out_dir = make_output_folder(out_dir)
        paths = [out_dir / TABLE_FILES[f.name] for f in fields(self)]
        try:
            with atomic_writes(paths, "w", encoding="utf-8", newline="") as files:   # every table or none
                for f, file in zip(fields(self), files):
                    _write_table(file, getattr(self, f.name))
        except OSError as exc:
            raise ClusteringError(f"{exc.filename or out_dir}: cannot write the clustering tables "
                                  f"({exc.strerror or exc}); none was changed") from exc
        log.info("clustering tables -> %s", out_dir)
        return paths


def _write_table(file, value) -> None:
    """A DataFrame as CSV, anything else as JSON, into an open text file."""
    if isinstance(value, pd.DataFrame):
        value.to_csv(file)
    else:
        file.write(json.dumps(value, indent=2))


def check_output_folder(out_dir: str | Path) -> Path:
    """Check, without making anything, that the clustering tables can go into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        The output folder: an existing folder, or a path whose nearest existing parent is one.

    Returns
    -------
    Path

    Raises
    ------
    ClusteringError
        ``out_dir`` (or a parent of it) is an existing file, not a folder.
    """
    from handoverlib.imageio import check_output_folder as check_folder

    return check_folder(out_dir, ClusteringError)


def make_output_folder(out_dir: str | Path) -> Path:
    """``out_dir``, made (with its parents) if missing: :func:`check_output_folder`, then ``mkdir``.

    Raises
    ------
    ClusteringError
        ``out_dir`` is an existing file, or the folder cannot be made (no permission...).
    """
    out_dir = check_output_folder(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ClusteringError(f"{out_dir}: cannot make the output folder ({exc.strerror or exc})") from exc
    return out_dir


def clustering_tables(model: HandoverClustering, samples: pd.DataFrame, assignment: pd.DataFrame,
                      heat: pd.DataFrame, convention: str = "corrected", classes=None,
                      rule: str = "plurality") -> ClusteringTables:
    """The tables of a fitted clustering.

    Parameters
    ----------
    model : HandoverClustering
        Fitted on ``samples``.
    samples : DataFrame
        The samples table (with its ``object`` column).
    assignment, heat : DataFrame
        :func:`assign_objects` and :func:`assignment_table` of the model's labels.
    convention : {"corrected", "thesis-code"}
        The convention the samples were extracted with (the rotation's units).
    classes : mapping of str to str, optional
        Object -> true class (a twin's truth): adds ``true_class`` to the assignment and the
        agreement with it to the comparison of clusterers.
    rule : {"plurality", "majority"}
        How the other clusterers' objects are assigned (as ``assignment`` was).

    Returns
    -------
    ClusteringTables
    """
    comparison = compare_clusterers(model, samples, classes, rule=rule)
    return ClusteringTables(
        choice=model.choice(), principal_axes=model.principal_axes(),
        k_sweep=model.sweep_.table().set_index("k"), heat_map=heat,
        assignment=assignment_with_truth(assignment, classes),
        clusterers=comparison.summary, clusterers_assignment=comparison.assignments,
        cluster_settings=cluster_settings(samples, model.labels_, convention))


def assignment_with_truth(assignment: pd.DataFrame, classes=None) -> pd.DataFrame:
    """Table 4.2: the assignment sorted by cluster then share, with each object's true class when known."""
    table = assignment.copy()
    if classes:
        table["true_class"] = [dict(classes).get(o, "") for o in table.index]
    return table.sort_values(["cluster", "share"], ascending=[True, False])


def write_clustering_tables(model: HandoverClustering, samples: pd.DataFrame, assignment: pd.DataFrame,
                            heat: pd.DataFrame, out_dir: str | Path, convention: str = "corrected", classes=None,
                            rule: str = "plurality") -> ClusteringTables:
    """:func:`clustering_tables`, written into ``out_dir`` under :data:`TABLE_FILES`; the tables.

    ``out_dir`` is checked (:func:`check_output_folder`) before the tables are computed, so an
    existing file there is a :class:`ClusteringError` at once.
    """
    check_output_folder(out_dir)
    tables = clustering_tables(model, samples, assignment, heat, convention, classes, rule)
    tables.write(out_dir)
    return tables
