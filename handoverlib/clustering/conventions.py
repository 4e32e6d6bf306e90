"""Text vs code: what the choice of feature convention does to the thesis's results.

The same study extracted once per convention (``"corrected"``: the thesis's text;
``"thesis-code"``: its author's code, see ``docs/conventions.md``) and clustered with the same
settings: the chosen k, the object classes, their agreement with each other and, on the twin, with
the truth. This answers the reader's question "which of the thesis's results depend on its code's
quirks?".
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from handoverlib.clustering.comparison import class_agreement, object_labels
from handoverlib.clustering.settings import ClusteredSamples, ClusteringConfig, cluster_samples


@dataclass
class ConventionComparison:
    """The clustering of each convention's samples and a summary of the differences.

    Attributes
    ----------
    clusterings : dict
        Convention -> :class:`~handoverlib.clustering.settings.ClusteredSamples`.
    summary : DataFrame
        One column per convention; rows: samples, chosen k, elbow range, mean silhouette at the
        chosen k, adjusted Rand index of the object classes against the other convention and
        against the truth (when given).
    classes : DataFrame
        Every object's cluster under each convention (columns; numbered as :meth:`aligned` does),
        and its true class when given.
    """

    clusterings: dict[str, ClusteredSamples]
    summary: pd.DataFrame
    classes: pd.DataFrame

    def aligned(self) -> dict[str, tuple[pd.DataFrame, pd.DataFrame]]:
        """Each convention's heat map and object assignment with its clusters renumbered to match
        the first convention's where they hold the same objects (the Hungarian matching of the two
        assignments), so the side-by-side heat maps line up; clusters without a match come last."""
        names = list(self.clusterings)
        reference = self.clusterings[names[0]].assignment["cluster"]
        out = {}
        for convention in names:
            clustered = self.clusterings[convention]
            mapping = (dict(zip(clustered.heat.columns, clustered.heat.columns)) if convention == names[0]
                       else _matching(clustered.assignment["cluster"], reference, list(clustered.heat.columns)))
            heat = clustered.heat.rename(columns=mapping)
            heat = heat[sorted(heat.columns)]
            assignment = clustered.assignment.assign(
                cluster=clustered.assignment["cluster"].map(lambda c: mapping.get(c, c)))
            out[convention] = (heat, assignment)
        return out

    def results(self) -> dict:
        """The numbers for ``results.json``: per convention, JSON types."""
        out = {}
        for convention, column in self.summary.items():
            out[convention] = {key: (value.item() if isinstance(value, np.generic) else value)
                               for key, value in column.items() if value is not None and not _is_nan(value)}
        return out


def _matching(labels: pd.Series, reference: pd.Series, clusters: list[int]) -> dict[int, int]:
    """Cluster -> new number: the reference cluster most objects share with it (one-to-one)."""
    from scipy.optimize import linear_sum_assignment

    common = labels.index.intersection(reference.index)
    targets = sorted(set(reference.loc[common]) | set(range(len(clusters))))
    overlap = np.array([[int(((labels.loc[common] == c) & (reference.loc[common] == t)).sum()) for t in targets]
                        for c in clusters])
    rows, cols = linear_sum_assignment(-overlap)
    mapping = {clusters[r]: int(targets[c]) for r, c in zip(rows, cols)}
    spare = iter(t for t in range(len(clusters) + len(targets)) if t not in mapping.values())
    return {c: mapping[c] if c in mapping else next(spare) for c in clusters}


def _is_nan(value) -> bool:
    return isinstance(value, float) and np.isnan(value)


def compare_conventions(samples: Mapping[str, pd.DataFrame], settings: ClusteringConfig,
                        true_classes: Mapping[str, str] | None = None) -> ConventionComparison:
    """Cluster each convention's samples with the same ``settings`` and compare the classes.

    Parameters
    ----------
    samples : mapping
        Convention -> samples table of the same study (:func:`~handoverlib.study.extraction.extract_study`).
    settings : ClusteringConfig
        The profile's clustering settings; the same k range, seed and rule for every convention.
    true_classes : mapping, optional
        Object -> true class (the twin's); adds the agreement with the truth.
    """
    clusterings = {c: cluster_samples(table, settings) for c, table in samples.items()}
    rows, labels = {}, {}
    for convention, clustered in clusterings.items():
        model = clustered.model
        labels[convention] = object_labels(clustered.assignment)
        sweep = model.sweep_
        rows[convention] = {"samples": len(samples[convention]), "objects": int(samples[convention]["object"].nunique()),
                            "chosen_k": int(model.k_), "elbow_range": [int(k) for k in model.choice()["elbow_range"]],
                            "mean_silhouette_at_k": float(sweep.mean_silhouette[list(sweep.k).index(model.k_)]),
                            "ari_vs_truth": class_agreement(clustered.assignment, true_classes) if true_classes else None}
    names = list(clusterings)
    for convention in names:
        others = [c for c in names if c != convention]
        rows[convention]["ari_vs_other_convention"] = (
            class_agreement(clusterings[convention].assignment, labels[others[0]]) if others else None)
    comparison = ConventionComparison(clusterings, pd.DataFrame(rows), pd.DataFrame())
    aligned = comparison.aligned()
    classes = pd.DataFrame({c: aligned[c][1]["cluster"] for c in names})
    if true_classes:
        classes["true_class"] = pd.Series(dict(true_classes)).reindex(classes.index)
    comparison.classes = classes
    return comparison
