"""Figures of the clustering (thesis section 4.1): PCA variance (Fig 4.1), the k sweep (Fig 4.2),
silhouettes (Fig 4.3), the clusters in PCA space (Fig 4.4), object x cluster heat maps (Fig 4.5)
and the class settings drawn on the objects (Fig 4.6, also as one image for the explorer).

Each ``plot_*`` function returns a matplotlib Figure and shows nothing. Images are shown the way
a person saw the scene (flipped, not mirrored); coordinates are the library's (px, x right, y down).
"""
from __future__ import annotations

import math
from collections.abc import Iterable

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.frames.objects import ReferenceObject
from handoverlib.plots import grid


def _cluster_colours(k: int) -> list:
    return [plt.get_cmap("tab10" if k <= 10 else "tab20")(i) for i in range(k)]


def plot_pca_variance(variance_ratio: np.ndarray, n_kept: int, thesis_kept: float | None = None) -> plt.Figure:
    """Fig 4.1: variance explained by each principal component (bars) and cumulated (line)."""
    ratio = np.asarray(variance_ratio)
    pcs = np.arange(1, len(ratio) + 1)
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    ax.bar(pcs, ratio, color=["#4c72b0" if i <= n_kept else "#b8c4d6" for i in pcs], label="per component")
    ax.plot(pcs, np.cumsum(ratio), "o-", color="#dd8452", label="cumulative")
    kept = ratio[:n_kept].sum()
    ax.axhline(kept, color="#dd8452", ls=":", lw=1)
    ax.text(len(ratio) + 0.45, kept, f"ours, {n_kept} kept: {kept:.2f}", va="bottom", ha="right", fontsize=8)
    if thesis_kept is not None:
        ax.axhline(thesis_kept, color="grey", ls="--", lw=1)
        ax.text(len(ratio) + 0.45, thesis_kept, f"thesis: {thesis_kept:.2f}", va="top", ha="right", fontsize=8, color="grey")
    ax.set(xlabel="principal component", ylabel="share of variance", ylim=(0, 1.05), xticks=pcs)
    ax.legend(fontsize=8, loc="center right")
    fig.tight_layout()
    return fig


def plot_k_sweep(sweep, choice: dict, thesis_silhouette: dict | None = None) -> plt.Figure:
    """Fig 4.2: inertia (sum of squared distances) and mean silhouette against k.

    ``sweep`` is :meth:`Sweep.table`; ``choice`` is :meth:`HandoverClustering.choice`. The elbow
    range is shaded, the knee and the chosen k marked; the thesis's silhouettes are drawn dashed.
    """
    if "k" in sweep:
        sweep = sweep.set_index("k")
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    lo, hi = choice["elbow_range"]
    for ax in (a, b):
        ax.axvspan(lo - 0.4, hi + 0.4, color="#e8eef7", label=f"elbow range {lo}-{hi}")
        ax.axvline(choice["k"], color="#c44e52", lw=1.2, label=f"chosen k = {choice['k']}")
        ax.set_xlabel("k")
    a.plot(sweep.index, sweep["inertia"], "o-", color="#4c72b0")
    a.plot([choice["knee"]], [sweep.loc[choice["knee"], "inertia"]], "s", ms=9, mfc="none", color="#333",
           label=f"knee {choice['knee']}")
    a.set(ylabel="sum of squared distances", title="Inertia")
    b.plot(sweep.index, sweep["mean_silhouette"], "o-", color="#4c72b0", label="ours")
    if thesis_silhouette:
        ks = sorted(thesis_silhouette)
        b.plot(ks, [thesis_silhouette[k] for k in ks], "s--", color="grey", ms=4, label="thesis (Fig 4.2)")
    b.set(ylabel="mean silhouette", title="Mean silhouette")
    for ax in (a, b):
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_silhouettes(silhouettes: dict, labels: dict, ks: Iterable[int]) -> plt.Figure:
    """Fig 4.3: per-sample silhouettes, sorted within each cluster, for each k of ``ks``."""
    ks = [k for k in ks if k in silhouettes]
    fig, axes = plt.subplots(1, len(ks), figsize=(4 * len(ks), 4), squeeze=False)
    for ax, k in zip(axes[0], ks):
        s, lab = silhouettes[k], labels[k]
        y = 0
        for c, colour in zip(range(k), _cluster_colours(k)):
            values = np.sort(s[lab == c])
            ax.fill_betweenx(np.arange(y, y + len(values)), 0, values, color=colour, lw=0)
            ax.text(-0.05, y + len(values) / 2, str(c), fontsize=7, ha="right", va="center")
            y += len(values) + 8
        ax.axvline(s.mean(), color="#c44e52", ls="--", lw=1, label=f"mean {s.mean():.3f}")
        ax.set(title=f"k = {k}", xlabel="silhouette", xlim=(-0.3, 1), yticks=[])
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def plot_clusters(Z: np.ndarray, labels: np.ndarray, centres: np.ndarray) -> plt.Figure:
    """Fig 4.4: samples in PCA space coloured by cluster, centroids as crosses; 2-D and 3-D."""
    k = len(centres)
    colours = np.array(_cluster_colours(k))
    fig = plt.figure(figsize=(11, 4.6))
    a = fig.add_subplot(1, 2, 1)
    a.scatter(Z[:, 0], Z[:, 1], s=7, c=colours[labels], alpha=0.7, lw=0)
    a.scatter(centres[:, 0], centres[:, 1], marker="X", s=110, c=colours, edgecolors="k")
    for c, (x, y) in enumerate(centres[:, :2]):
        a.annotate(str(c), (x, y), xytext=(6, 6), textcoords="offset points", fontsize=8, weight="bold")
    a.set(xlabel="PC1", ylabel="PC2", title="2-D")
    if Z.shape[1] >= 3:
        b = fig.add_subplot(1, 2, 2, projection="3d")
        b.scatter(Z[:, 0], Z[:, 1], Z[:, 2], s=5, c=colours[labels], alpha=0.6, lw=0)
        b.scatter(centres[:, 0], centres[:, 1], centres[:, 2], marker="X", s=110, c=colours, edgecolors="k")
        b.set(xlabel="PC1", ylabel="PC2", zlabel="PC3", title="3-D")
    fig.tight_layout()
    return fig


def _draw_heat_map(ax, heat, assignment=None, title: str = "") -> None:
    share = heat.div(heat.sum(axis=1).replace(0, 1), axis=0)
    ax.imshow(share.to_numpy(), cmap="YlOrRd", vmin=0, vmax=1, aspect="auto")
    for i, row in enumerate(heat.to_numpy()):
        for j, v in enumerate(row):
            ax.text(j, i, str(int(v)), ha="center", va="center", fontsize=7,
                    color="white" if share.iat[i, j] > 0.6 else "black")
    if assignment is not None:
        for i, obj in enumerate(heat.index):
            c = assignment.loc[obj, "cluster"] if obj in assignment.index else -1
            if c in list(heat.columns):
                j = list(heat.columns).index(c)
                ls = "--" if bool(assignment.loc[obj, "by_plurality"]) else "-"
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=1.6, ls=ls, ec="#1f3b73"))
    ax.set_xticks(range(heat.shape[1]), [str(c) for c in heat.columns])
    ax.set_yticks(range(heat.shape[0]), list(heat.index))
    ax.set(xlabel="cluster", title=title)
    ax.title.set_fontsize(9)


def plot_heat_map(heat, assignment=None, title: str = "Samples of each object in each cluster") -> plt.Figure:
    """Fig 4.5: objects (rows) x clusters (columns), sample counts; each object's cluster boxed."""
    fig, ax = plt.subplots(figsize=(1 + 0.65 * heat.shape[1], 0.9 + 0.33 * heat.shape[0]))
    _draw_heat_map(ax, heat, assignment, title)
    fig.tight_layout()
    return fig


def plot_heat_maps(panels: dict) -> plt.Figure:
    """Several Fig 4.5 heat maps side by side: ``{title: (heat, assignment)}``, objects in the
    first panel's order (an object missing from a panel is a row of zeros)."""
    order = list(next(iter(panels.values()))[0].index)
    widths = [1 + 0.65 * heat.shape[1] for heat, _ in panels.values()]
    fig, axes = plt.subplots(1, len(panels), figsize=(sum(widths) + 1, 0.9 + 0.33 * len(order)),
                             gridspec_kw={"width_ratios": widths}, squeeze=False)
    for ax, (title, (heat, assignment)) in zip(axes[0], panels.items()):
        _draw_heat_map(ax, heat.reindex(order, fill_value=0), assignment, title)
    fig.tight_layout()
    return fig


def setting_image(obj: ReferenceObject, setting, colour=(40, 40, 230)) -> np.ndarray:
    """Fig 4.6 for one object: its reference image turned by the class's presented rotation, with
    the class's grasp region (area ratio, aspect and angle of the class mean) and centre drawn.

    ``setting`` is a row of :func:`handoverlib.clustering.assignment.cluster_settings`. The rotation is degrees,
    clockwise on screen positive; the grasp centre is the object centre plus the class's direction
    times its distance ratio times the object's diagonal (reference px).
    """
    centre = np.asarray(obj.centre, np.float64)
    grasp_centre = centre + np.array([setting["direction_x"], setting["direction_y"]]) \
        * setting["distance_ratio"] * obj.shape.diagonal
    area = max(float(setting["area_ratio"]) * obj.shape.area("contour"), 1.0)
    aspect = float(setting.get("grasp_aspect", 1.0))
    w, h = math.sqrt(area * aspect), math.sqrt(area / aspect)
    box = cv2.boxPoints(((float(grasp_centre[0]), float(grasp_centre[1])), (w, h), float(setting.get("grasp_angle", 0.0))))
    turn = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), -float(setting["rotation_deg"]), 1.0)
    size = obj.image.shape[1], obj.image.shape[0]
    image = cv2.warpAffine(obj.image, turn, size)
    box = cv2.transform(box[None].astype(np.float64), turn)[0]
    gc = cv2.transform(grasp_centre[None, None], turn)[0, 0]
    overlay = image.copy()
    cv2.fillPoly(overlay, [np.round(box).astype(np.int32)], colour)
    image = cv2.addWeighted(overlay, 0.4, image, 0.6, 0)
    cv2.polylines(image, [np.round(box).astype(np.int32)], True, colour, 2, cv2.LINE_AA)
    cv2.circle(image, (int(round(gc[0])), int(round(gc[1]))), 6, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, (int(round(gc[0])), int(round(gc[1]))), 6, colour, 2, cv2.LINE_AA)
    return image


def plot_settings_on_objects(objects: dict, assignment, settings, ncols: int = 5) -> plt.Figure:
    """Fig 4.6: every object drawn with the settings of the class it was assigned to.

    ``objects`` maps object name -> :class:`ReferenceObject`; objects without a cluster are shown
    plain, titled "unassigned".
    """
    names = [n for n in assignment.index if n in objects]
    fig, axes = grid(len(names), ncols, size=2.4)
    for ax, name in zip(axes, names):
        obj, c = objects[name], int(assignment.loc[name, "cluster"])
        if c in settings.index:
            image = setting_image(obj, settings.loc[c])
            title = f"{name}: cluster {c}\n{settings.loc[c, 'rotation_deg']:+.0f}°"
        else:
            image, title = obj.image, f"{name}: unassigned"
        ax.imshow(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        ax.set_title(title, fontsize=8)
    fig.suptitle("Class settings drawn on the objects: presented rotation, grasp region and centre", fontsize=9)
    fig.tight_layout()
    return fig


def settings_mosaic(objects: dict, assignment, settings, tile: int = 160, ncols: int = 8) -> np.ndarray:
    """Fig 4.6 as one BGR image (tiles of ``tile`` px, name and cluster written on each): what
    :func:`plot_settings_on_objects` draws, without matplotlib, for the explorer's fast redraws."""
    names = [n for n in assignment.index if n in objects]
    rows = max(1, math.ceil(len(names) / ncols))
    out = np.full((rows * (tile + 18), ncols * tile, 3), 255, np.uint8)
    for i, name in enumerate(names):
        obj, c = objects[name], int(assignment.loc[name, "cluster"])
        image = setting_image(obj, settings.loc[c]) if c in settings.index else obj.image
        label = f"{name}: {c}" if c in settings.index else f"{name}: -"
        r, col = divmod(i, ncols)
        y, x = r * (tile + 18), col * tile
        out[y + 18:y + 18 + tile, x:x + tile] = cv2.resize(image, (tile, tile), interpolation=cv2.INTER_AREA)
        cv2.putText(out, label, (x + 3, y + 13), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (30, 30, 30), 1, cv2.LINE_AA)
    return out
