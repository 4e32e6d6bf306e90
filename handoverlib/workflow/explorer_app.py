"""The cluster explorer's widget app (notebook 05, ``make lab`` and ``make explore``).

:class:`ExplorerApp` puts ipywidgets controls over a
:class:`~handoverlib.clustering.explorer.ClusterExplorer`: every view updates when a control
changes; clicking a point of the scatter shows its frame and the grasp the extraction found. Its
"study" control offers the workspace's profiles whose extraction is cached
(:func:`cached_profiles`) and switches to one (:func:`load_source`) without re-running anything.
"""
from __future__ import annotations

import html
import json
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
import pandas as pd

from handoverlib.clustering.explorer import (CLUSTERERS, ClusterExplorer, ExplorerError, ExplorerConfig,
                                             heat_map_html, sample_figure)
from handoverlib.errors import HandoverError
from handoverlib.frames.features import CLUSTERED_FEATURES
from handoverlib.workflow.profiles import load_profile
from handoverlib.workflow.workspace import Workspace

#: What the study control shows when the app has no workspace to offer others from.
THIS_STUDY = "(this study)"


@dataclass
class ExplorerSource:
    """A study the explorer can switch to: its samples table, the study and its skin ranges."""

    name: str
    samples: pd.DataFrame
    study: object = None
    skin: dict | None = None
    convention: str = "corrected"


def cached_profiles(workspace: Workspace) -> list[str]:
    """The workspace's profiles whose extraction is cached (``samples.parquet``), so the explorer
    can open them at once."""
    return [name for name in workspace.profile_names()
            if (workspace.extraction_dir(name) / "samples.parquet").is_file()]


def load_source(name: str, workspace: Workspace) -> ExplorerSource:
    """A profile's cached extraction (``handover figures`` or notebook 01 writes it) as a source.

    Raises
    ------
    ExplorerError
        The profile's extraction is not cached.
    ProfileError
        The profile is broken.
    """
    from handoverlib.study.extraction import skin_ranges
    from handoverlib.study.layout import Study

    profile = load_profile(name, workspace, check=False)      # only the cached samples are needed
    folder = profile.extraction_dir()
    if not (folder / "samples.parquet").is_file():
        raise ExplorerError(f"no cached extraction for profile {name!r} in {folder}: run its notebooks first")
    samples = pd.read_parquet(folder / "samples.parquet")
    skin = None
    if (folder / "skin.csv").is_file():
        table = pd.read_csv(folder / "skin.csv")
        for column in ("ycrcb_min", "ycrcb_max"):
            table[column] = table[column].map(json.loads)
        skin = skin_ranges(table)
    study = Study.open(profile.study_dir) if (profile.study_dir / "study.yaml").is_file() else None
    return ExplorerSource(name, samples, study, skin, profile.settings.convention)


class ExplorerApp:
    """ipywidgets controls and views over a :class:`~handoverlib.clustering.explorer.ClusterExplorer`.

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
    settings : ExplorerConfig
        Where the controls start.
    workspace : Workspace, optional
        Offer its profiles with a cached extraction (:func:`cached_profiles`) in a "study"
        control; choosing one loads it (:func:`load_source`) and resets the other controls.
        None: the control shows this study only.
    source : str, optional
        The name of the study shown first (selected in the "study" control).

    ``app.widget`` is the box to display; ``app.view`` the current
    :class:`~handoverlib.clustering.explorer.ExplorerView`.
    """

    def __init__(self, explorer: ClusterExplorer, objects=None, study=None, skin=None,
                 settings: ExplorerConfig = ExplorerConfig(), workspace: Workspace | None = None,
                 source: str | None = None):
        import ipywidgets as w

        self.explorer, self.objects, self.study, self.skin = explorer, objects, study, skin or {}
        self.workspace = workspace
        self._updating = False          # set while the app itself moves controls: no redraw then
        start = explorer.view(settings)
        s = start.settings
        self.source = self._make_study_control(source)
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
        self.scatter = None             # the FigureWidget shown; each redraw puts a new one in scatter_box
        self.scatter_box = w.Box(layout=w.Layout(min_width=f"{SCATTER_LAYOUT['width']}px"))   # not squeezed
        self.scatter_box.add_class("handover-scatter")
        for control in self.controls.values():
            control.observe(self._changed, names="value")
        self.widget = self._layout()
        self.view = start
        self._draw()

    def _make_study_control(self, source: str | None):
        """The "study" dropdown: ``source`` first, then the workspace's cached profiles."""
        import ipywidgets as w

        offered = cached_profiles(self.workspace) if self.workspace is not None else []
        names = list(dict.fromkeys([*([source] if source else []), *offered]))
        control = w.Dropdown(options=names or [THIS_STUDY], value=source or (None if names else THIS_STUDY),
                             description="study", disabled=len(names) < 2)
        control.observe(self._source_changed, names="value")
        return control

    def _layout(self):
        import ipywidgets as w

        order = ("features", "scale", "n_components", "k", "clusterer", "objects", "dims")
        left = w.VBox([self.source, *(self.controls[n] for n in order), self.status],
                      layout=w.Layout(width="320px", min_width="320px"))
        frame = w.VBox([self.frame_caption, self.frame_image])
        top = w.Layout(align_items="flex-start")
        views = w.VBox([w.HBox([self.curves, self.heat], layout=top), w.HBox([self.scatter_box, frame], layout=top),
                        self.settings_image, self.settings_html])
        box = w.HBox([left, views], layout=w.Layout(align_items="flex-start"))
        box.add_class("handover-explorer")
        return box

    # ------------------------------------------------------------------ state
    def settings(self) -> ExplorerConfig:
        """The choice the controls show."""
        c = self.controls
        features = tuple(c["features"].value)
        objects = tuple(c["objects"].value)
        return ExplorerConfig(features, bool(c["scale"].value), min(int(c["n_components"].value), max(len(features), 1)),
                                int(c["k"].value), c["clusterer"].value,
                                None if set(objects) == set(self.explorer.objects) else objects)

    def _source_changed(self, change) -> None:
        if self._updating or change["new"] in (None, THIS_STUDY) or self.workspace is None:
            return
        try:
            loaded = load_source(change["new"], self.workspace)
        except (HandoverError, OSError, ValueError) as exc:     # no cache, broken profile, unreadable parquet
            with self._quietly():
                self.source.value = change["old"]
            self.status.value = f"<span style='color:#a33'>{html.escape(str(exc))}</span>"
            return
        self.switch(loaded)

    def switch(self, source: ExplorerSource) -> None:
        """Show another study: a new explorer on its samples, every control reset to it."""
        old = self.explorer
        self.explorer = ClusterExplorer(source.samples, old.k_range, old.n_init, old.random_state, old.rule,
                                        source.convention)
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
        from handoverlib.clustering.figures import plot_k_sweep, settings_mosaic

        v = self.view
        self.status.value = (f"{len(v.points)} samples of {v.heat.shape[0]} objects; k = {v.settings.k} "
                             f"(automatic: {v.choice['k']}, elbow {v.choice['elbow_range']})")
        self.heat.value = heat_map_html(v)
        fig = plot_k_sweep(v.sweep, {**v.choice, "k": v.settings.k})
        fig.set_size_inches(7, 3)
        _show(self.curves, fig, 560)
        self._update_scatter()
        if self.objects:
            mosaic = settings_mosaic(self.objects, v.assignment, v.settings_table)
            _show_png(self.settings_image, cv2.imencode(".png", mosaic)[1].tobytes(), mosaic.shape[1])
        else:
            self.settings_image.layout.display = "none"
        self.settings_html.value = ("<b>class settings</b>" + v.settings_table.round(3).to_html(border=0))

    def _update_scatter(self) -> None:
        """Draw the view's samples in PCA space as a new FigureWidget built with its traces.

        A ``plotly.graph_objects.FigureWidget`` syncs to the browser the traces it was built with;
        traces added or replaced later travel only as one-off messages to the front ends connected
        at that moment. Voilà's page connects after the notebook has run and draws each widget from
        its synced state, so a figure filled after it was built shows empty axes there (in
        JupyterLab the messages reach the open notebook). A figure built with its traces shows them
        in both, and in any front end that connects later.
        """
        import plotly.graph_objects as go

        v = self.view
        points = v.points
        three = self.controls["dims"].value == "3-D" and "pc3" in points
        colours = _palette(v.settings.k)
        blank = pd.Series([""] * len(points))
        text = [f"{o}<br>{s}/{f}" for o, s, f in zip(*(points[c] if c in points else blank
                                                       for c in ("object", "session", "frame")))]
        traces = []
        for c in range(v.settings.k):
            rows = np.flatnonzero(points["cluster"].to_numpy() == c)
            common = dict(mode="markers", name=f"cluster {c}", text=[text[i] for i in rows], hoverinfo="text",
                          customdata=points["sample"].to_numpy()[rows],
                          marker=dict(size=3 if three else 5, color=colours[c]))
            if three:
                traces.append(go.Scatter3d(x=points["pc1"].iloc[rows], y=points["pc2"].iloc[rows],
                                           z=points["pc3"].iloc[rows], **common))
            else:
                y = points["pc2"].iloc[rows] if "pc2" in points else np.zeros(len(rows))
                traces.append(go.Scatter(x=points["pc1"].iloc[rows], y=y, **common))
        figure = go.FigureWidget(data=traces, layout=SCATTER_LAYOUT)
        for trace in figure.data:
            trace.on_click(self._clicked)
        old, self.scatter = self.scatter, figure
        self.scatter_box.children = (figure,)
        if old is not None:
            old.close()                 # its comm and its model in the front end

    def _clicked(self, trace, points, state) -> None:
        if points.point_inds:
            self.show_sample(int(trace.customdata[points.point_inds[0]]))

    @cached_property
    def detector(self):
        """The tag detector that draws clicked samples (one per app, made at the first click)."""
        from handoverlib.frames.tags import TagDetector

        return TagDetector()

    def show_sample(self, sample: int) -> None:
        """Show one sample's frame and the grasp the extraction found (row of the samples table)."""
        row = self.explorer.samples.iloc[sample]
        caption = f"sample {sample}: {row['object']}, {row.get('session', '')}/{row.get('frame', '')}"
        self.frame_caption.value = html.escape(caption)
        if self.study is None:
            return
        try:
            _show(self.frame_image, sample_figure(self.study, row, self.detector, self.skin.get(row.get("giver"))), 460)
        except HandoverError as exc:
            self.frame_caption.value = html.escape(f"{caption}: {exc}")


#: The scatter's plotly layout.
SCATTER_LAYOUT = dict(width=520, height=420, margin=dict(l=10, r=10, t=30, b=10),
                      title="samples in PCA space (click one)")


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
