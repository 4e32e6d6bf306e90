"""An interactive cluster explorer for analysts (``notebooks/05_explore_clusters.ipynb``).

:class:`ClusterExplorer` is the data side, testable without a browser: for a choice of features,
scaling, PCA components, clusterer, k and objects it gives the views that belong together
(:class:`ExplorerView`: the inertia and silhouette curves, the samples in PCA space coloured by
cluster, the objects x clusters heat map, the object assignment and the class settings). The
k-means sweep of every (features, scaling, components, objects) choice is computed once and
cached, so moving k answers from memory.

:class:`ExplorerApp` puts ipywidgets controls over it: every view updates when a control changes;
clicking a point of the scatter shows its frame and the grasp the extraction found.
"""
from __future__ import annotations

import html
import logging
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Sequence

import cv2
import numpy as np
import pandas as pd

from handoverlib.clustering.estimator import HandoverClustering, assign_objects, assignment_table, cluster_settings
from handoverlib.errors import HandoverError
from handoverlib.frames.features import CLUSTERED_FEATURES

log = logging.getLogger(__name__)

CLUSTERERS = ("k-means", "ward", "gaussian mixture")


class ExplorerError(HandoverError):
    """A choice the explorer cannot show (no features, too few samples, k outside the sweep)."""


@dataclass(frozen=True)
class ExplorerSettings:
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
    n_components: int = 3
    k: int | None = None
    clusterer: str = "k-means"
    objects: tuple[str, ...] | None = None


@dataclass
class ExplorerView:
    """Everything the explorer shows for one :class:`ExplorerSettings` (``k`` resolved)."""

    settings: ExplorerSettings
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
        Object assignment rule (:func:`~handoverlib.clustering.estimator.assign_objects`).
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

    def model(self, settings: ExplorerSettings) -> HandoverClustering:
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

    def labels(self, settings: ExplorerSettings, k: int) -> np.ndarray:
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
            if settings.clusterer == "ward":
                from sklearn.cluster import AgglomerativeClustering
                self._labels[key] = AgglomerativeClustering(n_clusters=k, linkage="ward").fit_predict(Z)
            else:
                from sklearn.mixture import GaussianMixture
                self._labels[key] = GaussianMixture(k, covariance_type="full", n_init=3,
                                                    random_state=self.random_state).fit_predict(Z)
        return self._labels[key]

    def view(self, settings: ExplorerSettings = ExplorerSettings()) -> ExplorerView:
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


@dataclass
class ExplorerSource:
    """A study the explorer can switch to: its samples table, the study and its skin ranges."""

    name: str
    samples: pd.DataFrame
    study: object = None
    skin: dict | None = None


def cached_sources() -> list[str]:
    """Profiles (``params/*.yaml``) whose extraction is cached, so the explorer can open them at once."""
    from handoverlib.workflow.profiles import PARAMS_DIR
    from handoverlib.workflow.pipeline import extraction_dir

    return sorted(p.stem for p in PARAMS_DIR.glob("*.yaml") if (extraction_dir(p.stem) / "samples.parquet").is_file())


def load_source(profile: str) -> ExplorerSource:
    """A profile's cached extraction (``handover figures`` or notebook 01 writes it) as a source."""
    import json

    from handoverlib.study.extraction import skin_ranges
    from handoverlib.workflow.profiles import load_profile, resolve_study_dir
    from handoverlib.workflow.pipeline import extraction_dir
    from handoverlib.study.layout import Study

    folder = extraction_dir(profile)
    if not (folder / "samples.parquet").is_file():
        raise ExplorerError(f"no cached extraction for profile {profile!r} in {folder}: run its notebooks first")
    samples = pd.read_parquet(folder / "samples.parquet")
    skin = None
    if (folder / "skin.csv").is_file():
        table = pd.read_csv(folder / "skin.csv")
        for column in ("ycrcb_min", "ycrcb_max"):
            table[column] = table[column].map(json.loads)
        skin = skin_ranges(table)
    study_dir = resolve_study_dir(load_profile(profile), profile)
    study = Study.open(study_dir) if (study_dir / "study.yaml").is_file() else None
    return ExplorerSource(profile, samples, study, skin)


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


class ExplorerApp:
    """ipywidgets controls and views over a :class:`ClusterExplorer`.

    Parameters
    ----------
    explorer : ClusterExplorer
    objects : mapping name -> ReferenceObject, optional
        The reference objects, to draw the class settings on them (Fig 4.6).
    study : Study, optional
        To show a clicked sample's frame and grasp.
    skin : mapping giver -> SkinRange, optional
        The extraction's calibrated skin ranges (``extraction.skin_ranges``), so the grasp shown
        is the one the sample was measured with.
    settings : ExplorerSettings
        Where the controls start.
    sources : sequence of str, optional
        Profiles to offer in a "study" control (:func:`cached_sources`); choosing one loads its
        cached extraction (:func:`load_source`) and resets the other controls.
    source : str, optional
        The name of the study shown first (selected in the "study" control).

    ``app.widget`` is the box to display; ``app.view`` the current :class:`ExplorerView`.
    """

    def __init__(self, explorer: ClusterExplorer, objects=None, study=None, skin=None,
                 settings: ExplorerSettings = ExplorerSettings(), sources: Sequence[str] = (), source: str | None = None):
        import ipywidgets as w

        self.explorer, self.objects, self.study, self.skin = explorer, objects, study, skin or {}
        self._updating = False          # set while the app itself moves controls: no redraw then
        start = explorer.view(settings)
        s = start.settings
        names = list(dict.fromkeys([*( [source] if source else []), *sources]))
        self.source = w.Dropdown(options=names or ["(this study)"], value=source or (None if names else "(this study)"),
                                 description="study", disabled=len(names) < 2)
        self.source.observe(self._source_changed, names="value")
        self.controls = {
            "features": w.SelectMultiple(options=explorer.features, value=s.features, description="features",
                                         rows=6),
            "scale": w.Checkbox(value=s.scale, description="standardise"),
            "n_components": w.IntSlider(value=s.n_components, min=1, max=len(s.features), description="PCA"),
            "k": w.IntSlider(value=s.k, min=explorer.k_range[0], max=explorer.k_range[1], description="k",
                             continuous_update=False),
            "clusterer": w.Dropdown(options=CLUSTERERS, value=s.clusterer, description="clusterer"),
            "objects": w.SelectMultiple(options=explorer.objects, value=tuple(s.objects or explorer.objects),
                                        description="objects", rows=8),
            "dims": w.ToggleButtons(options=["2-D", "3-D"], value="2-D", description="scatter"),
        }
        self.status = w.HTML()
        self.curves = w.Image(format="png")
        self.heat = w.HTML(layout=w.Layout(min_width="300px", margin="0 0 0 12px"))
        self.settings_image = w.Image(format="png")
        self.settings_html = w.HTML()
        self.frame_caption = w.HTML("<i>click a point of the scatter to see its frame and grasp</i>")
        self.frame_image = w.Image(format="png", layout=w.Layout(display="none"))
        self.scatter = self._make_scatter()
        for name, control in self.controls.items():
            control.observe(self._changed, names="value")
        left = w.VBox([self.source] + [self.controls[n] for n in ("features", "scale", "n_components", "k", "clusterer",
                                                   "objects", "dims")] + [self.status],
                      layout=w.Layout(width="320px", min_width="320px"))
        frame = w.VBox([self.frame_caption, self.frame_image])
        top = w.Layout(align_items="flex-start")
        views = w.VBox([w.HBox([self.curves, self.heat], layout=top), w.HBox([self.scatter, frame], layout=top),
                        self.settings_image, self.settings_html])
        self.widget = w.HBox([left, views], layout=w.Layout(align_items="flex-start"))
        self.widget.add_class("handover-explorer")
        self.view = start
        self._draw()

    # ------------------------------------------------------------------ state
    def settings(self) -> ExplorerSettings:
        c = self.controls
        features = tuple(c["features"].value)
        objects = tuple(c["objects"].value)
        return ExplorerSettings(features, bool(c["scale"].value), min(int(c["n_components"].value), max(len(features), 1)),
                                int(c["k"].value), c["clusterer"].value,
                                None if set(objects) == set(self.explorer.objects) else objects)

    def _source_changed(self, change) -> None:
        if self._updating or change["new"] is None:
            return
        try:
            loaded = load_source(change["new"])
        except (HandoverError, OSError, ValueError) as exc:     # no cache, unreadable parquet or skin.csv
            with self._quietly():
                self.source.value = change["old"]
            self.status.value = f"<span style='color:#a33'>{html.escape(str(exc))}</span>"
            return
        self.switch(loaded)

    def switch(self, source: ExplorerSource) -> None:
        """Show another study: a new explorer on its samples, every control reset to it."""
        old = self.explorer
        self.explorer = ClusterExplorer(source.samples, old.k_range, old.n_init, old.random_state, old.rule,
                                        old.convention)
        self.study, self.skin = source.study, source.skin or {}
        self.frame_caption.value = "<i>click a point of the scatter to see its frame and grasp</i>"
        self.frame_image.layout.display = "none"
        self.objects = {o.name: o for o in source.study.objects.values()} if source.study is not None else None
        c = self.controls
        with self._quietly():
            c["objects"].options = self.explorer.objects
            c["objects"].value = tuple(self.explorer.objects)
            c["features"].options = self.explorer.features
            c["features"].value = tuple(f for f in CLUSTERED_FEATURES if f in self.explorer.features)
        self._changed()

    @contextmanager
    def _quietly(self):
        """Move controls without each move redrawing the views."""
        self._updating = True
        try:
            yield
        finally:
            self._updating = False

    def _changed(self, change=None) -> None:
        if self._updating:
            return
        c = self.controls
        c["n_components"].max = max(len(c["features"].value), 1)
        try:
            self.view = self.explorer.view(self.settings())
        except (HandoverError, ValueError) as exc:     # ValueError: what scikit-learn raises on odd choices
            self.status.value = f"<span style='color:#a33'>{html.escape(str(exc))}</span>"
            return
        self._draw()

    # ------------------------------------------------------------------ views
    def _draw(self) -> None:
        from handoverlib import figures

        v = self.view
        self.status.value = (f"{len(v.points)} samples of {v.heat.shape[0]} objects; k = {v.settings.k} "
                             f"(automatic: {v.choice['k']}, elbow {v.choice['elbow_range']})")
        self.heat.value = heat_map_html(v)
        fig = figures.plot_k_sweep(v.sweep, {**v.choice, "k": v.settings.k})
        fig.set_size_inches(7, 3)
        _show(self.curves, fig, 560)
        self._update_scatter()
        if self.objects:
            mosaic = figures.settings_mosaic(self.objects, v.assignment, v.settings_table)
            _show_png(self.settings_image, cv2.imencode(".png", mosaic)[1].tobytes(), mosaic.shape[1])
        else:
            self.settings_image.layout.display = "none"
        self.settings_html.value = ("<b>class settings</b>" + v.settings_table.round(3).to_html(border=0))

    def _make_scatter(self):
        import plotly.graph_objects as go

        fig = go.FigureWidget(layout=dict(width=520, height=420, margin=dict(l=10, r=10, t=30, b=10),
                                          title="samples in PCA space (click one)"))
        return fig

    def _update_scatter(self) -> None:
        import plotly.graph_objects as go

        v = self.view
        points = v.points
        three = self.controls["dims"].value == "3-D" and "pc3" in points
        colours = _palette(v.settings.k)
        blank = pd.Series([""] * len(points))
        text = [f"{o}<br>{s}/{f}" for o, s, f in zip(*(points[c] if c in points else blank
                                                       for c in ("object", "session", "frame")))]
        with self.scatter.batch_update():
            self.scatter.data = []
            for c in range(v.settings.k):
                rows = np.flatnonzero(points["cluster"].to_numpy() == c)
                common = dict(mode="markers", name=f"cluster {c}", text=[text[i] for i in rows], hoverinfo="text",
                              customdata=points["sample"].to_numpy()[rows],
                              marker=dict(size=3 if three else 5, color=colours[c]))
                if three:
                    self.scatter.add_trace(go.Scatter3d(x=points["pc1"].iloc[rows], y=points["pc2"].iloc[rows],
                                                        z=points["pc3"].iloc[rows], **common))
                else:
                    y = points["pc2"].iloc[rows] if "pc2" in points else np.zeros(len(rows))
                    self.scatter.add_trace(go.Scatter(x=points["pc1"].iloc[rows], y=y, **common))
        for trace in self.scatter.data:
            trace.on_click(self._clicked)

    def _clicked(self, trace, points, state) -> None:
        if points.point_inds:
            self.show_sample(int(trace.customdata[points.point_inds[0]]))

    def show_sample(self, sample: int) -> None:
        """Show one sample's frame and the grasp the extraction found (row of the samples table)."""
        row = self.explorer.samples.iloc[sample]
        caption = f"sample {sample}: {row['object']}, {row.get('session', '')}/{row.get('frame', '')}"
        self.frame_caption.value = html.escape(caption)
        if self.study is None:
            return
        try:
            _show(self.frame_image, sample_figure(self.study, row, self.skin.get(row.get("giver"))), 460)
        except HandoverError as exc:
            self.frame_caption.value = html.escape(f"{caption}: {exc}")


def sample_figure(study, row: pd.Series, skin=None):
    """A sample's frame (zoomed on the tag) and its masked object with the grasp drawn
    (``skin``: the giver's calibrated range; None: the thesis's fixed one)."""
    from handoverlib import figures
    from handoverlib.frames.extract import Observation
    from handoverlib.study.extraction import observe_frame

    frame, obs = observe_frame(study, row["session"], row["frame"], skin)
    if not isinstance(obs, Observation):
        raise ExplorerError(f"{row['session']}/{row['frame']}: the extraction rejects it now "
                            f"({obs.reason.value}: {obs.detail})")
    fig = figures.plot_observations([(f"{row['object']}", frame, obs.tag.centre,
                                      figures.draw_grasp(obs.object_image, obs.grasp))])
    fig.set_size_inches(6, 2.6)
    return fig


def _png(fig) -> bytes:
    """A figure as PNG bytes (closed afterwards)."""
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)         # no tight bbox: it costs half the redraw
    plt.close(fig)
    return buffer.getvalue()


def _show(image, fig, width: int) -> None:
    """Put a figure into an ``ipywidgets.Image`` of ``width`` px, its height from the figure's aspect
    (an explicit size: a flex box would otherwise stretch or crop it)."""
    _show_png(image, _png(fig), width)


def _show_png(image, png: bytes, width: int) -> None:
    h, w = _png_size(png)
    image.value = png
    image.layout.width = f"{width}px"
    image.layout.height = f"{round(width * h / w)}px"
    image.layout.display = "inline"


def _png_size(png: bytes) -> tuple[int, int]:
    """(height, width) of a PNG from its header."""
    return int.from_bytes(png[20:24], "big"), int.from_bytes(png[16:20], "big")


def _palette(k: int) -> list[str]:
    import matplotlib

    cmap = matplotlib.colormaps["tab20" if k > 10 else "tab10"]
    return [matplotlib.colors.to_hex(cmap(i % cmap.N)) for i in range(k)]
