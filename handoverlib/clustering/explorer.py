"""The cluster explorer's data side, testable without a browser.

:class:`ClusterExplorer`: for a choice of features, scaling, PCA components, clusterer, k and
objects it gives the views that belong together (:class:`ExplorerView`: the inertia and silhouette
curves, the samples in PCA space coloured by cluster, the objects x clusters heat map, the object
assignment and the class settings). The k-means sweep of every (features, scaling, components,
objects) choice is computed once and cached, so moving k answers from memory.
:func:`heat_map_html` and :func:`sample_figure` draw a view's heat map and a sample's frame.

The ipywidgets controls over it belong to the application (its ``ExplorerApp``: notebook 05 in
JupyterLab, or the page of its own ``make explore`` serves).
"""
from __future__ import annotations

import html
import logging
from dataclasses import dataclass, replace
from typing import Literal, Sequence

import numpy as np
import pandas as pd

from handoverlib.clustering.assignment import assign_objects, assignment_table, cluster_settings
from handoverlib.clustering.estimator import HandoverClustering
from handoverlib.config import Validated, bounded
from handoverlib.errors import HandoverError
from handoverlib.frames.features import CLUSTERED_FEATURES

log = logging.getLogger(__name__)

CLUSTERERS = ("k-means", "ward", "gaussian mixture")


class ExplorerError(HandoverError):
    """A choice the explorer cannot show (no features, too few samples, k outside the sweep)."""


@dataclass(frozen=True)
class ExplorerConfig(Validated):
    """What the analyst chose.

    Parameters
    ----------
    features : tuple of str
        Columns clustered (default: the thesis's 5).
    scale : bool
        Standardise the features before PCA.
    n_components : int
        PCA components kept (at most the number of features).
    k : int or None
        Clusters; None: the automatic choice (elbow + silhouette).
    clusterer : {"k-means", "ward", "gaussian mixture"}
        Ward and the mixture are fitted at ``k`` on the same PCA space.
    objects : tuple of str or None
        Only these objects' samples; None: every object.
    """

    features: tuple[str, ...] = tuple(CLUSTERED_FEATURES)
    scale: bool = True
    n_components: int = bounded(3, min=1, max=len(CLUSTERED_FEATURES))
    k: int | None = bounded(None, min=2, max=100)
    clusterer: Literal["k-means", "ward", "gaussian mixture"] = "k-means"
    objects: tuple[str, ...] | None = None


@dataclass
class ExplorerView:
    """Everything the explorer shows for one :class:`ExplorerConfig` (``k`` resolved)."""

    settings: ExplorerConfig
    sweep: pd.DataFrame            # k, inertia, mean_silhouette (k-means)
    choice: dict                   # the automatic choice of k
    points: pd.DataFrame           # pc1..pcN, cluster, object, session, frame, sample (row of the samples table)
    heat: pd.DataFrame             # objects x clusters, sample counts
    assignment: pd.DataFrame       # object -> cluster, share, kind
    settings_table: pd.DataFrame   # cluster -> mean handover settings


class ClusterExplorer:
    """The data behind the explorer: samples in, views out, sweeps cached.

    Parameters
    ----------
    samples : DataFrame
        The extraction's samples table (``object`` and the feature columns).
    k_range : (int, int)
        Range of the k-means sweep (and of the k control).
    n_init, random_state : int
        k-means restarts and seed.
    rule : str
        Object assignment rule (:func:`~handoverlib.clustering.assignment.assign_objects`).
    convention : str
        Feature conventions, for the settings' rotation.
    """

    def __init__(self, samples: pd.DataFrame, k_range: tuple[int, int] = (2, 15), n_init: int = 10,
                 random_state: int = 0, rule: str = "plurality", convention: str = "corrected"):
        if len(samples) == 0 or "object" not in samples:
            raise ExplorerError("the samples table is empty or has no 'object' column")
        self.samples = samples.reset_index(drop=True)
        self.k_range = tuple(k_range)
        self.n_init = n_init
        self.random_state = random_state
        self.rule = rule
        self.convention = convention
        self._models: dict[tuple, HandoverClustering] = {}
        self._labels: dict[tuple, np.ndarray] = {}

    @property
    def objects(self) -> list[str]:
        return sorted(self.samples["object"].unique())

    @property
    def features(self) -> list[str]:
        """Numeric feature columns a user may cluster on."""
        skip = {"tag_id", "tag_cx", "tag_cy", "grasp_cx", "grasp_cy", "skin_regions", "second_region_ratio"}
        return [c for c in self.samples.columns if c not in skip and not c.startswith("tag_")
                and pd.api.types.is_float_dtype(self.samples[c])]

    def _rows(self, objects: Sequence[str] | None) -> np.ndarray:
        if objects is None:
            return np.arange(len(self.samples))
        unknown = sorted(set(objects) - set(self.objects))
        if unknown:
            raise ExplorerError(f"no samples of {', '.join(unknown)}")
        return np.flatnonzero(self.samples["object"].isin(objects).to_numpy())

    def model(self, settings: ExplorerConfig) -> HandoverClustering:
        """The fitted scaler + PCA + k-means sweep of a choice (computed once, then cached)."""
        if not settings.features:
            raise ExplorerError("choose at least one feature")
        key = (settings.features, settings.scale, min(settings.n_components, len(settings.features)), settings.objects)
        if key not in self._models:
            rows = self._rows(settings.objects)
            if len(rows) <= max(self.k_range[0], key[2]):
                raise ExplorerError(f"{len(rows)} samples are too few for k >= {self.k_range[0]} and {key[2]} "
                                    "components: choose more objects")
            model = HandoverClustering(features=settings.features, n_components=key[2], k_range=self.k_range,
                                       scale=settings.scale, n_init=self.n_init, random_state=self.random_state)
            self._models[key] = model.fit(self.samples.iloc[rows])
            log.info("swept k for %s", key)
        return self._models[key]

    def labels(self, settings: ExplorerConfig, k: int) -> np.ndarray:
        """Cluster labels of the chosen samples for ``k`` with the chosen clusterer (cached)."""
        model = self.model(settings)
        if settings.clusterer == "k-means":
            if k not in model.sweep_.labels:
                raise ExplorerError(f"k = {k} is outside the sweep {model.sweep_.k.min()}-{model.sweep_.k.max()}")
            return model.sweep_.labels[k]
        if settings.clusterer not in CLUSTERERS:
            raise ExplorerError(f"unknown clusterer {settings.clusterer!r} (one of {', '.join(CLUSTERERS)})")
        key = (settings.features, settings.scale, settings.n_components, settings.objects, settings.clusterer, k)
        if key not in self._labels:
            Z = model.transform(self.samples.iloc[self._rows(settings.objects)])
            if not 2 <= k < len(Z):
                raise ExplorerError(f"{settings.clusterer} needs 2 <= k < {len(Z)} (the samples chosen)")
            from handoverlib.clustering.comparison import make_clusterer
            method = "agglomerative (ward)" if settings.clusterer == "ward" else settings.clusterer
            self._labels[key] = make_clusterer(method, k, self.random_state).fit_predict(Z)
        return self._labels[key]

    def view(self, settings: ExplorerConfig = ExplorerConfig()) -> ExplorerView:
        """All the views of one choice."""
        model = self.model(settings)
        k = model.k_ if settings.k is None else int(settings.k)
        labels = self.labels(settings, k)
        rows = self._rows(settings.objects)
        chosen = self.samples.iloc[rows]
        Z = model.transform(chosen)
        points = pd.DataFrame(Z, columns=[f"pc{i + 1}" for i in range(Z.shape[1])])
        points["cluster"] = labels
        for column in ("object", "session", "frame"):
            if column in chosen:
                points[column] = chosen[column].to_numpy()
        points["sample"] = rows
        heat = assignment_table(chosen["object"], labels, k)
        assignment = assign_objects(heat, self.rule)
        return ExplorerView(replace(settings, k=k, n_components=model.pca_.n_components_), model.sweep_.table(),
                            model.choice(), points, heat, assignment,
                            cluster_settings(chosen, labels, self.convention))


def heat_map_html(view: ExplorerView) -> str:
    """The heat map as an HTML table (cell colour = share of the object's samples; boxed = its cluster).

    The table carries ``data-k`` and one column per cluster, so a browser test can read it.
    """
    heat, assignment = view.heat, view.assignment
    share = heat.div(heat.sum(axis=1).replace(0, 1), axis=0)
    head = "".join(f"<th>{c}</th>" for c in heat.columns)
    rows = []
    for obj, counts in heat.iterrows():
        own = assignment.loc[obj, "cluster"] if obj in assignment.index else None
        cells = []
        for c, n in counts.items():
            s = float(share.loc[obj, c])
            colour = f"rgba(215,48,31,{0.08 + 0.92 * s:.2f})" if n else "#fff"
            border = "border:2px solid #000;" if c == own else ""
            cells.append(f"<td style='background:{colour};{border}padding:1px 5px;text-align:right'>{int(n)}</td>")
        rows.append(f"<tr><th>{html.escape(str(obj))}</th>{''.join(cells)}</tr>")
    return (f"<table class='heat-map' data-k='{view.settings.k}' style='border-collapse:collapse;font-size:12px'>"
            f"<caption>samples of each object in each cluster, k = {view.settings.k} "
            f"({html.escape(view.settings.clusterer)})</caption>"
            f"<tr><th>object</th>{head}</tr>{''.join(rows)}</table>")


def sample_figure(study, row: pd.Series, detector, skin=None):
    """A sample's frame (zoomed on the tag) and its masked object with the grasp drawn
    (``detector``: the caller's tag detector; ``skin``: the giver's calibrated range, None: the
    thesis's fixed one)."""
    from handoverlib.frames.figures import plot_observations
    from handoverlib.study.observation import observation_panel

    panel, result = observation_panel(study, row["session"], row["frame"], detector, skin, title=f"{row['object']}")
    if panel is None:
        raise ExplorerError(f"{row['session']}/{row['frame']}: the extraction rejects it now "
                            f"({result.reason.value}: {result.detail})")
    fig = plot_observations([panel])
    fig.set_size_inches(6, 2.6)
    return fig
