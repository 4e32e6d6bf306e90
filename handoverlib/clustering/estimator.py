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

The object assignment (the heat map of Fig 4.5, each object's cluster, each cluster's handover
settings) is :mod:`handoverlib.clustering.assignment`'s; other clusterers set beside k-means and
the agreement with known classes (adjusted Rand index) are :mod:`handoverlib.clustering.comparison`'s.
"""
from __future__ import annotations

import logging
import numbers
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClusterMixin, TransformerMixin
from sklearn.cluster import KMeans
from sklearn.decomposition import PCA
from sklearn.metrics import silhouette_samples
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from handoverlib.errors import ClusteringError
from handoverlib.frames.features import CLUSTERED_FEATURES

log = logging.getLogger(__name__)


#: The scikit-learn estimator checks :class:`HandoverClustering` is known to fail, name -> why;
#: ``check_estimator(HandoverClustering(), expected_failed_checks=CHECK_ESTIMATOR_EXPECTED_FAILURES)``.
#: Empty: every check of scikit-learn 1.9's ``check_estimator`` passes (array-API input is skipped
#: by scikit-learn itself unless ``SCIPY_ARRAY_API`` is set).
CHECK_ESTIMATOR_EXPECTED_FAILURES: dict[str, str] = {}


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


class HandoverClustering(ClusterMixin, TransformerMixin, BaseEstimator):
    """StandardScaler -> PCA -> k-means sweep, with the number of clusters chosen automatically.

    Parameters
    ----------
    features : sequence of str
        Columns clustered when ``X`` is a DataFrame (the thesis's 5 by default); an array's
        columns are all clustered.
    n_components : int or float
        PCA components (at most the number of features and of samples), or the share of variance
        to keep when a float in (0, 1).
    k_range : (int, int)
        Smallest and largest k tried (inclusive), whole numbers with ``2 <= smallest <= largest``.
        The sweep stops at ``n_samples - 1`` (the silhouette needs it) or at the number of distinct
        samples, when that is smaller, with a logged warning; fewer samples than
        ``k_range[0] + 1``, or fewer distinct ones than ``k_range[0]``, is an error.
    n_clusters : int or None
        Use this k instead of choosing one; a k outside the sweep (1 included, at most the number
        of distinct samples) is fitted on its own (the sweep and :meth:`choice` still report the
        automatic choice).
    scale : bool
        Standardise the features before PCA (the thesis did).
    elbow_tolerance : float
        How close to the knee's distance (scaled units) a k must be to belong to the elbow range.
    n_init, random_state : int
        k-means restarts and seed.

    Attributes
    ----------
    n_features_in_ : int
        Features clustered.
    feature_names_in_ : ndarray of str
        Their names, when fitted on a DataFrame (``features``).
    sweep_ : Sweep
        Inertia and silhouettes of every k.
    k_, labels_, kmeans_ : int, ndarray, KMeans
        The chosen k, the samples' clusters and the k-means model of that k.

    Notes
    -----
    It passes :func:`sklearn.utils.estimator_checks.check_estimator` but for the checks in
    :data:`CHECK_ESTIMATOR_EXPECTED_FAILURES`, each with its reason (none with scikit-learn 1.9).
    A DataFrame is read by the names in ``features`` (a samples table has other columns too), so
    ``feature_names_in_`` is ``features``, not every column of the table; a feature column that
    is not numbers is a :class:`ClusteringError` naming it. Every bad input :meth:`fit` refuses
    is a :class:`ClusteringError` (a :class:`ValueError`), but a value of a type NumPy cannot
    turn into a number in an array, a :class:`TypeError` as scikit-learn expects.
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

    def _matrix(self, X, reset: bool) -> np.ndarray:
        """The clustered features of ``X`` as a float matrix (validated; ``reset``: when fitting).

        A DataFrame's ``features`` go through :func:`handoverlib.clustering.inputs.feature_matrix`
        (a missing column, or one that is not numbers, is a :class:`ClusteringError` naming it).
        """
        if isinstance(X, pd.DataFrame):
            from handoverlib.clustering.inputs import feature_matrix

            X = feature_matrix(X, list(self.features))
        try:
            X = validate_data(self, X, reset=reset, dtype=np.float64, ensure_all_finite=False,
                              ensure_min_samples=0)
        except ValueError as exc:
            raise ClusteringError(str(exc)) from exc
        if len(X) == 0:
            raise ClusteringError("no samples to cluster")
        finite = np.isfinite(X)
        if not finite.all():
            bad = int((~finite).any(axis=1).sum())
            first = self._feature_names()[int(np.argmin(finite.all(axis=0)))]
            raise ClusteringError(f"{bad} samples have NaN or infinite features (first in {first!r}); "
                                  "drop or fix them first")
        return X

    def _project(self, X: np.ndarray) -> np.ndarray:
        return self.pca_.transform(self.scaler_.transform(X))

    def fit(self, X, y=None):
        """Scale, reduce and sweep k over ``X`` (a samples DataFrame or an array); ``y`` is ignored."""
        X = self._matrix(X, reset=True)
        lo, hi = self._k_range()
        self._check_n_clusters()
        self._check_splittable(X, lo)
        scaled = self._fit_scaler(X)
        n_components = (min(self.n_components, *X.shape) if isinstance(self.n_components, (int, np.integer))
                        else self.n_components)
        self.pca_ = PCA(n_components=n_components, random_state=self.random_state).fit(scaled)
        self.variance_ratio_all_ = PCA().fit(scaled).explained_variance_ratio_
        Z = self._project(X)
        models = self._sweep(Z, lo, self._k_top(Z, lo, hi))
        self._choose_k()
        self.kmeans_ = models[self.k_] if self.k_ in models else self._kmeans(Z, self.k_)
        self.labels_ = self.kmeans_.labels_
        return self

    def _kmeans(self, Z: np.ndarray, k: int) -> KMeans:
        """k-means at a fixed k outside the sweep (``n_clusters``, checked by :meth:`_k_top`)."""
        return KMeans(n_clusters=k, n_init=self.n_init, random_state=self.random_state).fit(Z)

    def _k_range(self) -> tuple[int, int]:
        """``k_range`` checked: two whole numbers with ``2 <= smallest <= largest``."""
        try:
            lo, hi = self.k_range
        except (TypeError, ValueError):
            raise ClusteringError(f"k_range={self.k_range!r}: give the smallest and the largest k") from None
        if not (_is_int(lo) and _is_int(hi)):
            raise ClusteringError(f"k_range={self.k_range!r}: the smallest and largest k must be whole numbers")
        if not 2 <= lo <= hi:
            raise ClusteringError(f"k_range={self.k_range!r}: need 2 <= smallest <= largest "
                                  "(a silhouette needs two clusters or more)")
        return int(lo), int(hi)

    def _check_n_clusters(self) -> None:
        """``n_clusters``: None or a whole number of at least 1."""
        k = self.n_clusters
        if k is not None and not (_is_int(k) and k >= 1):
            raise ClusteringError(f"n_clusters={k!r}: give None or a whole number of clusters, 1 or more")

    def _check_splittable(self, X: np.ndarray, lo: int) -> None:
        """More samples than ``lo`` (the silhouette needs it), and not all alike."""
        n_samples = len(X)
        if n_samples <= lo:
            raise ClusteringError(f"{n_samples} samples cannot be split into {lo} or more clusters "
                                  f"(k_range={self.k_range!r}; the silhouette needs fewer clusters than samples)")
        if len(np.unique(X, axis=0)) < 2:
            raise ClusteringError(f"the {n_samples} samples are all alike (the same features): "
                                  "there is nothing to split into clusters")

    def _fit_scaler(self, X: np.ndarray) -> np.ndarray:
        """Fit ``scaler_`` and scale ``X``; a named error where a feature cannot be scaled."""
        with np.errstate(over="ignore", invalid="ignore"):
            self.scaler_ = StandardScaler(with_mean=True, with_std=self.scale).fit(X)
            scaled = self.scaler_.transform(X)
            # a bound on every sum of squares PCA and k-means take over the scaled samples
            bound = np.abs(scaled).max(axis=0, initial=0.0) ** 2 * scaled.size
        bad = ~np.isfinite(scaled).all(axis=0) | ~np.isfinite(self.scaler_.mean_) | ~np.isfinite(bound)
        if self.scale:
            bad |= ~np.isfinite(self.scaler_.var_)
        if bad.any():
            i = int(np.argmax(bad))
            raise ClusteringError(f"feature {self._feature_names()[i]!r}: values as large as "
                                  f"{np.abs(X[:, i]).max():.3g} cannot be scaled (their variance overflows float64)")
        return scaled

    def _k_top(self, Z: np.ndarray, lo: int, hi: int) -> int:
        """The sweep's largest k: ``hi`` clipped to ``n_samples - 1`` and the distinct samples (warned)."""
        n_samples = len(Z)
        if not np.isfinite(Z).all():
            raise ClusteringError("the features are too large to cluster (their principal components overflow)")
        distinct = len(np.unique(Z, axis=0))
        if distinct < lo:
            raise ClusteringError(f"the {n_samples} samples make only {distinct} distinct points: too few for "
                                  f"{lo} or more clusters (k_range={self.k_range!r})")
        if self.n_clusters is not None and self.n_clusters > distinct:
            raise ClusteringError(f"n_clusters={self.n_clusters}: the {n_samples} samples make only {distinct} "
                                  "distinct points, so at most that many clusters")
        top = min(hi, n_samples - 1, distinct)
        if top < hi:
            log.warning("k_range=%r: the sweep stops at k=%d (%d samples, %d distinct)",
                        self.k_range, top, n_samples, distinct)
        return top

    def _sweep(self, Z: np.ndarray, lo: int, hi: int) -> dict[int, KMeans]:
        """k-means for every k of ``lo..hi`` -> ``sweep_``; the models by k."""
        ks, inertia, mean_sil, sils, labels, centres, models = [], [], [], {}, {}, {}, {}
        for k in range(lo, hi + 1):
            model = KMeans(n_clusters=k, n_init=self.n_init, random_state=self.random_state).fit(Z)
            if not np.isfinite(model.inertia_):
                raise ClusteringError("the features are too large to cluster (the k-means inertia overflows); "
                                      "scale them (scale=True) or fix them")
            if len(set(model.labels_)) < 2:
                continue
            s = silhouette_samples(Z, model.labels_)
            ks.append(k)
            inertia.append(model.inertia_)
            mean_sil.append(float(s.mean()))
            sils[k], labels[k], centres[k], models[k] = s, model.labels_, model.cluster_centers_, model
        if not ks:
            raise ClusteringError("the samples are all alike: no k splits them into two or more clusters")
        self.sweep_ = Sweep(np.array(ks), np.array(inertia), np.array(mean_sil), sils, labels, centres)
        return models

    def _choose_k(self) -> None:
        sweep = self.sweep_
        distance = knee_distances(sweep.k.astype(float), sweep.inertia)
        self.knee_ = int(sweep.k[np.argmax(distance)])
        in_range = distance >= distance.max() - self.elbow_tolerance
        self.elbow_range_ = (int(sweep.k[in_range].min()), int(sweep.k[in_range].max()))
        inside = np.where(in_range)[0]
        self.k_elbow_silhouette_ = int(sweep.k[inside[np.argmax(sweep.mean_silhouette[inside])]])
        self.k_silhouette_max_ = int(sweep.k[np.argmax(sweep.mean_silhouette)])
        self.k_ = self.k_elbow_silhouette_ if self.n_clusters is None else int(self.n_clusters)

    def transform(self, X):
        """The samples in the space of the principal components."""
        check_is_fitted(self, "kmeans_")
        return self._project(self._matrix(X, reset=False))

    def predict(self, X):
        """The nearest cluster (of the chosen k) of every sample."""
        check_is_fitted(self, "kmeans_")
        return self.kmeans_.predict(self.transform(X))

    def labels_for(self, k: int) -> np.ndarray:
        """Cluster labels of the fitted samples for another k of the sweep (no refit)."""
        return self.sweep_.labels[k]

    def principal_axes(self) -> pd.DataFrame:
        """Table 4.1: rows = components, columns = features, with the variance each keeps."""
        axes = pd.DataFrame(self.pca_.components_, columns=self._feature_names(),
                            index=[f"PC{i + 1}" for i in range(self.pca_.n_components_)])
        axes["variance_ratio"] = self.pca_.explained_variance_ratio_
        return axes

    def _feature_names(self) -> list[str]:
        """The clustered features' names: the DataFrame's, ``features`` for an array of as many
        columns, else ``x0``, ``x1``..."""
        if hasattr(self, "feature_names_in_"):
            return [str(f) for f in self.feature_names_in_]
        if len(self.features) == self.n_features_in_:
            return list(self.features)
        return [f"x{i}" for i in range(self.n_features_in_)]

    def choice(self) -> dict:
        """The chosen k and how: knee, elbow range, silhouette maxima."""
        return {"k": self.k_, "knee": self.knee_, "elbow_range": list(self.elbow_range_),
                "k_best_silhouette_in_elbow": self.k_elbow_silhouette_,
                "k_best_silhouette_overall": self.k_silhouette_max_,
                "agree": self.k_elbow_silhouette_ == self.k_silhouette_max_}


def _is_int(value) -> bool:
    """A whole number (a NumPy integer too), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
