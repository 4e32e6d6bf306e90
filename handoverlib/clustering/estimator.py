"""Clustering handovers into classes (thesis section 3.3.3 and 4.1), scikit-learn style.

:class:`HandoverClustering` scales the 5 clustered features, reduces them with PCA (3 components
by default) and runs k-means for every k of a range, keeping the inertia (sum of squared
distances), the mean silhouette and the per-sample silhouettes of each k. The number of clusters
is chosen the way the thesis did by eye, automatically:

1. **Elbow range** by the *kneedle* method (Satopää et al. 2011): with k and inertia scaled to
   [0, 1], the distance of the inertia curve below the straight line from its first to its last
   point; the knee is where that distance peaks, and the elbow range is every k whose distance
   is within ``elbow_tolerance`` of the peak.
2. **k** = the k of highest mean silhouette inside the elbow range. The plain silhouette
   maximum over the whole range is reported next to it.

:func:`assign_objects` gives every object the cluster most of its samples fall in (the heat map
of Fig 4.5); :func:`cluster_settings` turns the clusters back into handover settings;
:func:`compare_clusterers` sets a Gaussian mixture (k by BIC) and Ward's agglomerative
clustering beside k-means, with their agreement (adjusted Rand index) with k-means and the truth.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClusterMixin, TransformerMixin
from sklearn.cluster import AgglomerativeClustering, KMeans
from sklearn.decomposition import PCA
from sklearn.metrics import adjusted_rand_score, silhouette_samples
from sklearn.mixture import GaussianMixture
from sklearn.preprocessing import StandardScaler

from handoverlib.errors import HandoverError
from handoverlib.frames.features import CLUSTERED_FEATURES


class ClusteringError(HandoverError):
    """Input the clustering cannot work with (empty, NaN, fewer samples than clusters)."""


def knee_distances(k: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Kneedle: how far below the chord from first to last point each (scaled) inertia lies."""
    x = (k - k.min()) / max(k.max() - k.min(), 1)
    span = inertia.max() - inertia.min()
    y = (inertia - inertia.min()) / span if span > 0 else np.zeros_like(inertia)
    return 1.0 - x - y


@dataclass
class Sweep:
    """k-means for every k: inertia, mean silhouette, per-sample silhouettes, labels, centroids."""

    k: np.ndarray
    inertia: np.ndarray
    mean_silhouette: np.ndarray
    silhouettes: dict[int, np.ndarray] = field(repr=False)
    labels: dict[int, np.ndarray] = field(repr=False)
    centroids: dict[int, np.ndarray] = field(repr=False)

    def table(self) -> pd.DataFrame:
        return pd.DataFrame({"k": self.k, "inertia": self.inertia, "mean_silhouette": self.mean_silhouette})


class HandoverClustering(BaseEstimator, ClusterMixin, TransformerMixin):
    """StandardScaler -> PCA -> k-means sweep, with the number of clusters chosen automatically.

    Parameters
    ----------
    features : sequence of str
        Columns clustered (the thesis's 5 by default).
    n_components : int or float
        PCA components, or the share of variance to keep when a float in (0, 1).
    k_range : (int, int)
        Smallest and largest k tried (inclusive).
    n_clusters : int or None
        Use this k instead of choosing one.
    scale : bool
        Standardise the features before PCA (the thesis did).
    elbow_tolerance : float
        How close to the knee's distance (scaled units) a k must be to belong to the elbow range.
    n_init, random_state : int
        k-means restarts and seed.
    """

    def __init__(self, features=CLUSTERED_FEATURES, n_components=3, k_range=(2, 15), n_clusters=None,
                 scale=True, elbow_tolerance=0.1, n_init=10, random_state=0):
        self.features = features
        self.n_components = n_components
        self.k_range = k_range
        self.n_clusters = n_clusters
        self.scale = scale
        self.elbow_tolerance = elbow_tolerance
        self.n_init = n_init
        self.random_state = random_state

    def _matrix(self, X) -> np.ndarray:
        if isinstance(X, pd.DataFrame):
            missing = [f for f in self.features if f not in X]
            if missing:
                raise ClusteringError(f"the samples table has no column {missing[0]!r}")
            X = X[list(self.features)].to_numpy(np.float64)
        X = np.asarray(X, np.float64)
        if X.ndim != 2 or len(X) == 0:
            raise ClusteringError("no samples to cluster")
        if not np.isfinite(X).all():
            bad = int((~np.isfinite(X)).any(axis=1).sum())
            raise ClusteringError(f"{bad} samples have NaN or infinite features; drop or fix them first")
        return X

    def fit(self, X, y=None):
        X = self._matrix(X)
        lo, hi = self.k_range
        if len(X) <= lo:
            raise ClusteringError(f"{len(X)} samples cannot be split into {lo} or more clusters")
        hi = min(hi, len(X) - 1)
        self.scaler_ = StandardScaler(with_mean=True, with_std=self.scale).fit(X)
        self.pca_ = PCA(n_components=min(self.n_components, X.shape[1]) if isinstance(self.n_components, int)
                        else self.n_components, random_state=self.random_state).fit(self.scaler_.transform(X))
        self.variance_ratio_all_ = PCA().fit(self.scaler_.transform(X)).explained_variance_ratio_
        Z = self.transform(X)
        ks, inertia, mean_sil, sils, labels, centres, models = [], [], [], {}, {}, {}, {}
        for k in range(lo, hi + 1):
            model = KMeans(n_clusters=k, n_init=self.n_init, random_state=self.random_state).fit(Z)
            if len(set(model.labels_)) < 2:
                continue
            s = silhouette_samples(Z, model.labels_)
            ks.append(k)
            inertia.append(model.inertia_)
            mean_sil.append(float(s.mean()))
            sils[k], labels[k], centres[k], models[k] = s, model.labels_, model.cluster_centers_, model
        self.sweep_ = Sweep(np.array(ks), np.array(inertia), np.array(mean_sil), sils, labels, centres)
        self._choose_k()
        self.kmeans_ = models[self.k_]
        self.labels_ = labels[self.k_]
        return self

    def _choose_k(self) -> None:
        sweep = self.sweep_
        distance = knee_distances(sweep.k.astype(float), sweep.inertia)
        self.knee_ = int(sweep.k[np.argmax(distance)])
        in_range = distance >= distance.max() - self.elbow_tolerance
        self.elbow_range_ = (int(sweep.k[in_range].min()), int(sweep.k[in_range].max()))
        inside = np.where(in_range)[0]
        self.k_elbow_silhouette_ = int(sweep.k[inside[np.argmax(sweep.mean_silhouette[inside])]])
        self.k_silhouette_max_ = int(sweep.k[np.argmax(sweep.mean_silhouette)])
        if self.n_clusters is not None:
            if self.n_clusters not in sweep.labels:
                raise ClusteringError(f"n_clusters={self.n_clusters} is outside the swept k {sweep.k.tolist()}")
            self.k_ = int(self.n_clusters)
        else:
            self.k_ = self.k_elbow_silhouette_

    def transform(self, X):
        return self.pca_.transform(self.scaler_.transform(self._matrix(X)))

    def predict(self, X):
        return self.kmeans_.predict(self.transform(X))

    def labels_for(self, k: int) -> np.ndarray:
        """Cluster labels of the fitted samples for another k of the sweep (no refit)."""
        return self.sweep_.labels[k]

    def principal_axes(self) -> pd.DataFrame:
        """Table 4.1: rows = components, columns = features, with the variance each keeps."""
        axes = pd.DataFrame(self.pca_.components_, columns=list(self.features),
                            index=[f"PC{i + 1}" for i in range(self.pca_.n_components_)])
        axes["variance_ratio"] = self.pca_.explained_variance_ratio_
        return axes

    def choice(self) -> dict:
        """The chosen k and how: knee, elbow range, silhouette maxima."""
        return {"k": self.k_, "knee": self.knee_, "elbow_range": list(self.elbow_range_),
                "k_best_silhouette_in_elbow": self.k_elbow_silhouette_,
                "k_best_silhouette_overall": self.k_silhouette_max_,
                "agree": self.k_elbow_silhouette_ == self.k_silhouette_max_}


# ----------------------------------------------------------------------------- objects
def assignment_table(objects: pd.Series, labels: np.ndarray, k: int) -> pd.DataFrame:
    """The heat map of Fig 4.5: samples of each object (rows) in each cluster (columns 0..k-1)."""
    table = pd.crosstab(pd.Series(np.asarray(objects), name="object"), pd.Series(labels, name="cluster"))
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


# ----------------------------------------------------------------------------- agreement
def _object_labels(assignment: pd.DataFrame) -> pd.Series:
    """Objects' clusters as labels, each unassigned object (-1) a label of its own."""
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
    return float(adjusted_rand_score(classes.loc[common].astype(str), _object_labels(assignment).loc[common]))


@dataclass
class ClustererComparison:
    """Other clusterers beside k-means: a summary row per method and every object's cluster per method."""

    summary: pd.DataFrame
    assignments: pd.DataFrame
    bic: pd.Series


def gaussian_mixture_sweep(Z: np.ndarray, ks, random_state: int = 0, n_init: int = 3) -> tuple[pd.Series, dict]:
    """BIC of a full-covariance Gaussian mixture for every k, and the labels of each."""
    bic, labels = {}, {}
    for k in ks:
        gmm = GaussianMixture(n_components=int(k), covariance_type="full", n_init=n_init,
                              random_state=random_state, reg_covar=1e-4).fit(Z)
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
    ward = AgglomerativeClustering(n_clusters=model.k_, linkage="ward").fit_predict(Z)
    methods = {"k-means": (model.labels_, model.k_, "elbow + silhouette"),
               "gaussian mixture": (gmm_labels[k_gmm], k_gmm, "lowest BIC"),
               "agglomerative (ward)": (ward, model.k_, "k of k-means")}
    assignments, rows = {}, []
    for name, (labels, k, how) in methods.items():
        assignments[name] = assign_objects(assignment_table(objects, labels, k), rule)
    for name, (labels, k, how) in methods.items():
        row = {"method": name, "k": k, "k_chosen_by": how,
               "ari_samples_vs_kmeans": float(adjusted_rand_score(model.labels_, labels)),
               "ari_objects_vs_kmeans": float(adjusted_rand_score(_object_labels(assignments["k-means"]),
                                                                   _object_labels(assignments[name])))}
        if classes is not None:
            row["ari_objects_vs_truth"] = class_agreement(assignments[name], classes)
        rows.append(row)
    table = pd.DataFrame({name: a["cluster"] for name, a in assignments.items()})
    return ClustererComparison(pd.DataFrame(rows).set_index("method"), table, bic)
