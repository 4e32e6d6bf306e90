"""Clusterings compared: other clusterers beside k-means, and objects' clusters against known classes.

:func:`compare_clusterers` sets a Gaussian mixture (k by BIC) and Ward's agglomerative clustering
beside k-means, with their agreement (adjusted Rand index) with k-means and the truth;
:func:`make_clusterer` builds those clusterers (one definition for the comparison and the
explorer); :func:`class_agreement` is the adjusted Rand index of an object assignment against known
classes (or another clustering's :func:`object_labels`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from sklearn.cluster import AgglomerativeClustering, KMeans
from sklearn.metrics import adjusted_rand_score
from sklearn.mixture import GaussianMixture

from handoverlib.clustering.assignment import assign_objects, assignment_table
from handoverlib.errors import ClusteringError

if TYPE_CHECKING:
    from handoverlib.clustering.estimator import HandoverClustering

CLUSTERERS = ("k-means", "gaussian mixture", "agglomerative (ward)")


def make_clusterer(method: str, n_clusters: int, random_state: int = 0):
    """An unfitted scikit-learn clusterer of ``n_clusters`` clusters, with ``fit_predict``.

    Parameters
    ----------
    method : {"k-means", "gaussian mixture", "agglomerative (ward)"}
        k-means (10 restarts), a full-covariance Gaussian mixture (3 restarts, ``reg_covar=1e-4``)
        or Ward's agglomerative clustering: the clusterers :func:`compare_clusterers` sets side by side.
    n_clusters : int
        Clusters (mixture components).
    random_state : int
        Seed (Ward's clustering is deterministic and takes none).

    Returns
    -------
    KMeans, GaussianMixture or AgglomerativeClustering
    """
    if method == "k-means":
        return KMeans(n_clusters=int(n_clusters), n_init=10, random_state=random_state)
    if method == "gaussian mixture":
        return GaussianMixture(n_components=int(n_clusters), covariance_type="full", n_init=3,
                               random_state=random_state, reg_covar=1e-4)
    if method == "agglomerative (ward)":
        return AgglomerativeClustering(n_clusters=int(n_clusters), linkage="ward")
    raise ValueError(f"unknown clusterer {method!r}: use one of {', '.join(CLUSTERERS)}")


# ----------------------------------------------------------------------------- agreement
def object_labels(assignment: pd.DataFrame) -> pd.Series:
    """Objects' clusters as labels, each unassigned object (-1) a label of its own.

    Parameters
    ----------
    assignment : DataFrame
        An object assignment (:func:`~handoverlib.clustering.assignment.assign_objects`): indexed
        by object, its ``cluster`` column the object's cluster or -1 (unassigned).

    Returns
    -------
    Series of str
        The object's cluster as text, or ``"unassigned:<object>"`` (so no two unassigned objects
        share a label), on the same index: the labels an adjusted Rand index compares.
    """
    return pd.Series([str(c) if c >= 0 else f"unassigned:{o}" for o, c in assignment["cluster"].items()],
                     index=assignment.index)


def class_agreement(assignment: pd.DataFrame, classes) -> float:
    """Adjusted Rand index between objects' clusters and known classes (a mapping object -> class).

    Only objects present in both count; each unassigned object counts as a cluster of its own.
    """
    classes = pd.Series(dict(classes) if not isinstance(classes, pd.Series) else classes)
    common = [o for o in assignment.index if o in classes.index]
    if len(common) < 2:
        raise ClusteringError("fewer than two objects are both assigned and classified")
    return float(adjusted_rand_score(classes.loc[common].astype(str), object_labels(assignment).loc[common]))


@dataclass
class ClustererComparison:
    """Other clusterers beside k-means: a summary row per method and every object's cluster per method."""

    summary: pd.DataFrame
    assignments: pd.DataFrame
    bic: pd.Series


def gaussian_mixture_sweep(Z: np.ndarray, ks, random_state: int = 0, n_init: int = 3) -> tuple[pd.Series, dict]:
    """BIC of a full-covariance Gaussian mixture (:func:`make_clusterer`) for every k, and the labels of each."""
    bic, labels = {}, {}
    for k in ks:
        gmm = make_clusterer("gaussian mixture", k, random_state).set_params(n_init=n_init).fit(Z)
        bic[int(k)] = float(gmm.bic(Z))
        labels[int(k)] = gmm.predict(Z)
    return pd.Series(bic, name="bic").rename_axis("k"), labels


def compare_clusterers(model: "HandoverClustering", samples: pd.DataFrame, classes=None,
                       rule: str = "plurality") -> ClustererComparison:
    """k-means (the fitted ``model``), a Gaussian mixture (k of lowest BIC) and Ward's
    agglomerative clustering (k-means's k) on the same scaled PCA features.

    The summary gives, per method, k, how it was chosen, the adjusted Rand index with k-means over
    samples and over objects' assignments, and, when ``classes`` (object -> true class) is given,
    over objects against the truth.
    """
    Z = model.transform(samples)
    objects = samples["object"]
    bic, gmm_labels = gaussian_mixture_sweep(Z, model.sweep_.k, model.random_state)
    k_gmm = int(bic.idxmin())
    ward = make_clusterer("agglomerative (ward)", model.k_).fit_predict(Z)
    methods = {"k-means": (model.labels_, model.k_, "elbow + silhouette"),
               "gaussian mixture": (gmm_labels[k_gmm], k_gmm, "lowest BIC"),
               "agglomerative (ward)": (ward, model.k_, "k of k-means")}
    assignments, rows = {}, []
    for name, (labels, k, how) in methods.items():
        assignments[name] = assign_objects(assignment_table(objects, labels, k), rule)
    for name, (labels, k, how) in methods.items():
        row = {"method": name, "k": k, "k_chosen_by": how,
               "ari_samples_vs_kmeans": float(adjusted_rand_score(model.labels_, labels)),
               "ari_objects_vs_kmeans": float(adjusted_rand_score(object_labels(assignments["k-means"]),
                                                                   object_labels(assignments[name])))}
        if classes is not None:
            row["ari_objects_vs_truth"] = class_agreement(assignments[name], classes)
        rows.append(row)
    table = pd.DataFrame({name: a["cluster"] for name, a in assignments.items()})
    return ClustererComparison(pd.DataFrame(rows).set_index("method"), table, bic)
