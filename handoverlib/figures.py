"""Plotting functions the notebooks call; each returns a matplotlib Figure and shows nothing.

Images are shown the way a person saw the scene (flipped, not mirrored); coordinates are the
library's (px, x right, y down).
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.frames.objects import ReferenceObject


def save_figure(fig: plt.Figure, folder: str | Path, name: str, formats: Iterable[str] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``folder/name.<fmt>`` for every format; returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = folder / f"{name}.{fmt}"
        fig.savefig(path, dpi=150 if fmt == "png" else None, bbox_inches="tight")
        paths.append(path)
    return paths


def _grid(n: int, ncols: int, size: float = 2.2) -> tuple[plt.Figure, np.ndarray]:
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(ncols * size, nrows * size * 1.08), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    return fig, axes.flat


def _zoom(ax: plt.Axes, obj: ReferenceObject, margin: int = 25) -> None:
    """Frame the object: a square around its mask's bounding box plus ``margin`` px."""
    x, y, w, h = obj.shape.bbox
    side = max(w, h) + 2 * margin
    cx, cy = x + w / 2, y + h / 2
    ax.set_xlim(cx - side / 2, cx + side / 2)
    ax.set_ylim(cy + side / 2, cy - side / 2)


def plot_reference_objects(objects: Iterable[ReferenceObject], ncols: int = 5,
                           show_db_centre: bool = False) -> plt.Figure:
    """Fig 3.3: every reference image with its mask outline, tag quadrilateral and centre of mass.

    ``show_db_centre`` also marks the centre stored in ``objects.db`` (hollow), which differs
    from the mask's centre for the thesis's own db (it was measured on the mirrored mask).
    """
    objects = list(objects)
    fig, axes = _grid(len(objects), ncols)
    for ax, obj in zip(axes, objects):
        ax.imshow(cv2.cvtColor(obj.image, cv2.COLOR_BGR2RGB))
        outline = obj.shape.contour[:, 0, :]
        ax.plot(*np.vstack([outline, outline[:1]]).T, color="#39d353", lw=0.8)
        quad = np.vstack([obj.tag_corners, obj.tag_corners[:1]])
        ax.plot(*quad.T, color="#ff7b00", lw=1.0)
        ax.plot(*obj.tag_corners[0], "o", color="#ff7b00", ms=2.5)
        ax.plot(*obj.centre, "+", color="#00c8ff", ms=9, mew=1.6)
        if show_db_centre:
            ax.plot(*obj.db_centre, "o", mfc="none", mec="#ff3860", ms=6, mew=1.0)
        ax.set_title(f"{obj.name} (tag {obj.tag_id})", fontsize=8)
        _zoom(ax, obj)
    fig.suptitle("Reference objects: mask outline (green), tag (orange), centre of mass (+)", fontsize=9)
    fig.tight_layout()
    return fig


def plot_masks(objects: Iterable[ReferenceObject], ncols: int = 5) -> plt.Figure:
    """Fig 3.4: the binary mask of every object."""
    objects = list(objects)
    fig, axes = _grid(len(objects), ncols)
    for ax, obj in zip(axes, objects):
        ax.imshow(obj.mask, cmap="gray", vmin=0, vmax=255)
        ax.set_title(obj.name, fontsize=8)
        _zoom(ax, obj)
    fig.suptitle("Binary masks of the reference objects", fontsize=9)
    fig.tight_layout()
    return fig


CLASS_COLOURS = {"A": "#1f77b4", "B": "#ff7f0e", "C": "#2ca02c", "D": "#d62728", "E": "#9467bd"}


def plot_contact_sheet(images: list[np.ndarray], titles: list[str], ncols: int = 9,
                       masks: list[np.ndarray] | None = None) -> plt.Figure:
    """A grid of BGR images with titles, each zoomed to its mask when masks are given."""
    fig, axes = _grid(len(images), ncols, size=1.7)
    for i, (ax, image, title) in enumerate(zip(axes, images, titles)):
        ax.imshow(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        ax.set_title(title, fontsize=7)
        if masks is not None:
            x, y, w, h = cv2.boundingRect(masks[i])
            side = max(w, h) + 30
            ax.set_xlim(x + w / 2 - side / 2, x + w / 2 + side / 2)
            ax.set_ylim(y + h / 2 + side / 2, y + h / 2 - side / 2)
    fig.tight_layout()
    return fig


def plot_frames_with_truth(frames: list[np.ndarray], homographies: list[np.ndarray], polygons: list[np.ndarray],
                           tag_quad: np.ndarray, titles: list[str], roi_box: tuple[int, int, int, int],
                           ncols: int = 5, half: int = 320) -> plt.Figure:
    """Frames (flipped BGR) cropped around the ROI, with the ROI (yellow), the true tag outline
    (orange) and the true hand outline (cyan) drawn from the truth's homography."""
    fig, axes = _grid(len(frames), ncols, size=3.0)
    x0, y0, x1, y1 = roi_box
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    for ax, frame, H, poly, title in zip(axes, frames, homographies, polygons, titles):
        ax.imshow(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="yellow", lw=1)
        for pts, colour in ((tag_quad, "#ff7b00"), (poly, "#00e5ff")):
            warped = cv2.perspectiveTransform(pts.reshape(1, -1, 2).astype(np.float64), H)[0]
            ax.plot(*np.vstack([warped, warped[:1]]).T, color=colour, lw=1)
        ax.set_xlim(cx - half * 1.4, cx + half * 1.4)
        ax.set_ylim(cy + half, cy - half)
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return fig


def depth_to_rgb(depth: np.ndarray, near: float = 550.0, far: float = 800.0) -> np.ndarray:
    """A float32 depth image (mm, 0 = no reading) as an RGB picture; no reading is black."""
    scaled = np.clip((depth - near) / (far - near), 0, 1)
    rgb = (plt.get_cmap("viridis")(scaled)[..., :3] * 255).astype(np.uint8)
    rgb[depth <= 0] = 0
    return rgb


def plot_captures(rows: list[tuple[str, np.ndarray, np.ndarray]]) -> plt.Figure:
    """RGB-D captures: per row a title, the registered colour (BGR) and the depth (mm)."""
    fig, axes = plt.subplots(len(rows), 2, figsize=(7, 2.9 * len(rows)), squeeze=False)
    for (title, colour, depth), (a, b) in zip(rows, axes):
        a.imshow(cv2.cvtColor(colour, cv2.COLOR_BGR2RGB))
        b.imshow(depth_to_rgb(depth))
        a.set_title(f"{title}: colour", fontsize=8)
        b.set_title(f"{title}: depth (black = no reading)", fontsize=8)
        a.set_axis_off()
        b.set_axis_off()
    fig.tight_layout()
    return fig


def plot_true_handovers(handovers, classes: dict[str, str]) -> plt.Figure:
    """The twin's latent truth: presented rotation against grasp position along the object, one
    point per handover, coloured by the object's true class."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, group in handovers.groupby("object"):
        colour = CLASS_COLOURS.get(classes.get(name, ""), "grey")
        axes[0].scatter(group["rotation_deg"], group["giver_t"], s=12, color=colour, alpha=0.7)
        axes[0].annotate(name, (group["rotation_deg"].median(), group["giver_t"].median()), fontsize=7)
        axes[1].scatter(group["giver_u"], group["giver_cover_t"], s=12, color=colour, alpha=0.7)
    axes[0].set(xlabel="presented rotation (degrees, clockwise on screen)", ylabel="grasp position along the object (0 top, 1 bottom)")
    axes[1].set(xlabel="grasp position across the object (-0.5 giver side .. 0.5)", ylabel="grasp coverage (fraction of length)")
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=f"class {k}") for k, c in CLASS_COLOURS.items()]
    axes[1].legend(handles=handles, fontsize=7, loc="upper right")
    fig.suptitle("The twin's true handover styles, one point per handover", fontsize=9)
    fig.tight_layout()
    return fig


def draw_grasp(object_image: np.ndarray, grasp, colour=(0, 0, 255)) -> np.ndarray:
    """A copy of a masked object (reference pose) with the grasp's rotated rectangle and centre."""
    out = object_image.copy()
    cv2.drawContours(out, [np.round(grasp.box_points()).astype(np.int32)], 0, colour, 2)
    cv2.circle(out, tuple(int(v) for v in grasp.centre), 4, colour, -1)
    return out


def plot_observations(rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]) -> plt.Figure:
    """Fig 3.5-3.7: per row a title, the frame (BGR), the tag centre (x, y) to zoom on, and the
    masked object in reference pose with its grasp drawn."""
    fig, axes = plt.subplots(len(rows), 2, figsize=(8, 3.4 * len(rows)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.5, 1]})
    for (title, frame, centre, obj), (a, b) in zip(rows, axes):
        a.imshow(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
        a.set_xlim(centre[0] - 330, centre[0] + 330)
        a.set_ylim(centre[1] + 250, centre[1] - 250)
        b.imshow(cv2.cvtColor(obj, cv2.COLOR_BGR2RGB))
        ys, xs = np.nonzero(obj.sum(axis=2))
        if xs.size:
            b.set_xlim(xs.min() - 20, xs.max() + 20)
            b.set_ylim(ys.max() + 20, ys.min() - 20)
        a.set_title(f"{title}: frame", fontsize=8)
        b.set_title("object masked out, grasp region (red)", fontsize=8)
        a.set_axis_off()
        b.set_axis_off()
    fig.tight_layout()
    return fig


def plot_error_distributions(errors, columns: dict[str, str]) -> plt.Figure:
    """Histograms of per-sample errors; ``columns`` maps a column to its axis label."""
    fig, axes = plt.subplots(1, len(columns), figsize=(4 * len(columns), 3))
    for ax, (column, label) in zip(np.atleast_1d(axes), columns.items()):
        values = errors[column].replace([np.inf, -np.inf], np.nan).dropna()
        ax.hist(values, bins=40, color="#4c72b0")
        ax.axvline(values.median(), color="#dd8452", lw=1.5, label=f"median {values.median():.2f}")
        ax.set(xlabel=label, ylabel="samples")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_counts(counts, title: str, xlabel: str = "frames") -> plt.Figure:
    """A horizontal bar chart of a Series of counts."""
    fig, ax = plt.subplots(figsize=(6, 0.35 * len(counts) + 1))
    counts.sort_values().plot.barh(ax=ax, color="#4c72b0")
    ax.set(title=title, xlabel=xlabel)
    for i, v in enumerate(counts.sort_values()):
        ax.text(v, i, f" {v}", va="center", fontsize=8)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- clustering (4.1)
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

    ``setting`` is a row of :func:`handoverlib.clustering.estimator.cluster_settings`. The rotation is degrees,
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
    fig, axes = _grid(len(names), ncols, size=2.4)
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


# ----------------------------------------------------------------------------- classification (4.2)
def rgd_to_rgb(image: np.ndarray) -> np.ndarray:
    """An RG-D image (OpenCV order: depth, green, red) as RGB for display: red, green, depth as blue."""
    return image[..., ::-1]


def plot_rgbd_panels(rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]) -> plt.Figure:
    """Fig 3.9: per row a title, the colour crop (BGR), the normalised depth and the RG-D image."""
    fig, axes = plt.subplots(len(rows), 3, figsize=(8.4, 2.9 * len(rows)), squeeze=False)
    for (title, colour, depth, rgd), (a, b, c) in zip(rows, axes):
        a.imshow(cv2.cvtColor(colour, cv2.COLOR_BGR2RGB))
        b.imshow(depth, cmap="gray", vmin=0, vmax=255)
        c.imshow(rgd_to_rgb(rgd))
        a.set_title(f"{title}: colour", fontsize=8)
        b.set_title("depth (normalised)", fontsize=8)
        c.set_title("R, G, depth as B", fontsize=8)
        for ax in (a, b, c):
            ax.set_axis_off()
    fig.tight_layout()
    return fig


def plot_image_grid(images: list[np.ndarray], titles: list[str], ncols: int = 6, rgd: bool = True) -> plt.Figure:
    """A grid of 227x227 images (RG-D shown as R, G, depth-as-blue), e.g. Fig 4.9 / Appendix A."""
    fig, axes = _grid(max(len(images), 1), ncols, size=1.9)
    for ax, image, title in zip(axes, images, titles):
        ax.imshow(rgd_to_rgb(image) if rgd else cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        ax.set_title(title, fontsize=6.5)
    if not images:
        next(iter(axes)).text(0.5, 0.5, "no mispredicted images", ha="center", va="center")
    fig.tight_layout()
    return fig


def plot_predictions(images: list[np.ndarray], table, ncols: int = 7) -> plt.Figure:
    """Each RG-D image with its object, true and predicted class and probability; the title green
    when right, red when wrong (``table``: columns object, class, predicted, probability)."""
    fig, axes = _grid(max(len(images), 1), ncols, size=1.9)
    columns = zip(table["object"], table["class"], table["predicted"], table["probability"])
    for ax, image, (obj, true, predicted, probability) in zip(axes, images, columns):
        ax.imshow(rgd_to_rgb(image))
        ax.set_title(f"{obj}: {true} -> {predicted} ({probability:.2f})", fontsize=6.5,
                     color="tab:green" if true == predicted else "tab:red")
    fig.tight_layout()
    return fig


def plot_training_curves(curves) -> plt.Figure:
    """Fig 4.7: loss and accuracy per epoch, training / validation / test, one line per fold."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    styles = {"train": ("#4c72b0", "-"), "val": ("#dd8452", "-"), "test": ("#55a868", "--")}
    for fold, g in curves.groupby("fold"):
        for part, (colour, ls) in styles.items():
            if f"{part}_loss" in g and g[f"{part}_loss"].notna().any():
                label = {"train": "training", "val": "validation", "test": "test (new objects)"}[part] if fold == 1 else None
                a.plot(g["epoch"], g[f"{part}_loss"], ls, color=colour, alpha=0.75, label=label)
                b.plot(g["epoch"], g[f"{part}_acc"], ls, color=colour, alpha=0.75, label=label)
    a.set(xlabel="epoch", ylabel="cross-entropy loss", title="Loss")
    b.set(xlabel="epoch", ylabel="accuracy", title="Accuracy", ylim=(0, 1.02))
    a.legend(fontsize=7)
    b.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_confusion(confusion, title: str = "Test images, best fold") -> plt.Figure:
    """Fig 4.8: confusion matrix (rows: true class, columns: predicted), counts and row shares."""
    values = confusion.to_numpy()
    share = values / np.maximum(values.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.6 + 1.1 * len(confusion), 1.3 + 1.0 * len(confusion)))
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            ax.text(j, i, f"{values[i, j]}\n{share[i, j]:.2f}", ha="center", va="center", fontsize=8,
                    color="white" if share[i, j] > 0.6 else "black")
    ax.set_xticks(range(values.shape[1]), [str(c) for c in confusion.columns])
    ax.set_yticks(range(values.shape[0]), [str(c) for c in confusion.index])
    ax.set(xlabel="predicted", ylabel="true", title=title)
    ax.title.set_fontsize(9)
    fig.tight_layout()
    return fig


def plot_object_impact(summary, thesis: dict | None = None) -> plt.Figure:
    """Fig 4.10: validation and test accuracy (mean, min-max band) against the number of objects."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    n = summary.index.to_numpy()
    for part, colour in (("validation", "#dd8452"), ("test", "#55a868")):
        ax.plot(n, summary[f"{part}_mean"], "o-", color=colour, label=f"{part} (ours)")
        ax.fill_between(n, summary[f"{part}_min"], summary[f"{part}_max"], color=colour, alpha=0.2)
        if thesis:
            ks = sorted(thesis)
            ax.plot(ks, [thesis[k][part][2] for k in ks], "s--", ms=4, color=colour, alpha=0.6, label=f"{part} (thesis)")
    ax.set(xlabel="training objects", ylabel="accuracy", ylim=(0, 1.02), xticks=n)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_object_impact_per_object(per_object) -> plt.Figure:
    """Fig 4.11: test accuracy of every test object against the number of training objects."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for obj, row in per_object.iterrows():
        ax.plot(per_object.columns, row.to_numpy(), "o-", ms=3, label=obj)
    ax.set(xlabel="training objects", ylabel="test accuracy (mean over folds)", ylim=(-0.02, 1.02),
           xticks=list(per_object.columns))
    ax.legend(fontsize=6.5, ncol=2, loc="lower right")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- new-object settings
#: How each method's grasp is drawn (matplotlib colours).
SETTING_COLOURS = {"ours": "#e6194b", "thesis-class-mean": "#4363d8", "nearest-object": "#f58231", "truth": "#3cb44b"}


def _arrow(ax: plt.Axes, centre, angle_deg: float, length: float, colour: str, label: str | None = None) -> None:
    a = np.radians(angle_deg)
    dx, dy = np.sin(a) * length, -np.cos(a) * length
    ax.annotate("", xy=(centre[0] + dx, centre[1] + dy), xytext=(centre[0], centre[1]),
                arrowprops=dict(arrowstyle="-|>", color=colour, lw=2, mutation_scale=14))
    if label:
        ax.text(centre[0] + dx * 1.15, centre[1] + dy * 1.15, label, color=colour, fontsize=7, ha="center",
                va="center", bbox=dict(facecolor="white", alpha=0.7, lw=0, pad=1))


def draw_setting(ax: plt.Axes, colour: np.ndarray, prediction, *, truth_box=None, baselines: bool = False,
                 zoom: float = 1.6, title: bool = True) -> None:
    """A capture with its predicted setting: the object's outline, its frame's up (white arrow),
    the direction it is presented in (red arrow, the turn written beside it), the giver's grasp
    rectangle (red, filled), the receiver's free part (green, dashed); with ``truth_box`` the true
    grasp (green), with ``baselines`` the baselines' grasps. Zoomed on the object."""
    from matplotlib.patches import Polygon

    ax.imshow(colour[..., ::-1])
    ax.set_axis_off()
    contours, _ = cv2.findContours((prediction.mask > 0).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    for c in contours:
        ax.plot(*np.vstack([c[:, 0], c[:1, 0]]).T, color="yellow", lw=0.8)
    frame, setting = prediction.alignment.frame, prediction.setting
    if setting.receiver_box is not None:
        ax.add_patch(Polygon(setting.receiver_box, closed=True, fill=False, ec="#3cb44b", lw=1.2, ls="--"))
    if baselines:
        for name, placed in prediction.baselines.items():
            ax.add_patch(Polygon(placed.grasp_box, closed=True, fill=False, ec=SETTING_COLOURS[name], lw=1.2))
    if truth_box is not None:
        ax.add_patch(Polygon(truth_box, closed=True, fill=False, ec=SETTING_COLOURS["truth"], lw=1.6))
    ax.add_patch(Polygon(setting.grasp_box, closed=True, fc=SETTING_COLOURS["ours"], alpha=0.35,
                         ec=SETTING_COLOURS["ours"], lw=1.5))
    reach = 0.5 * frame.length
    _arrow(ax, frame.centre, frame.angle_deg, reach, "white")
    _arrow(ax, frame.centre, setting.presented_deg, reach * 0.8, SETTING_COLOURS["ours"],
           f"turn {setting.rotation_deg:+.0f}°")
    half = zoom * max(frame.length, frame.width) / 2 + 10
    ax.set_xlim(frame.centre[0] - half, frame.centre[0] + half)
    ax.set_ylim(frame.centre[1] + half, frame.centre[1] - half)
    if title:
        end = "end ?" if not prediction.alignment.decided(prediction.end_threshold) else "end"
        ax.set_title(f"{prediction.capture}\nclass {prediction.cls} ({prediction.probability:.2f}), "
                     f"{end} {prediction.alignment.confidence:.2f}", fontsize=7)


def plot_setting(capture, prediction) -> plt.Figure:
    """One capture with its setting drawn (:func:`draw_setting`), the picture ``handover
    settings --draw`` writes."""
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_setting(ax, capture.colour, prediction)
    ax.set_title(f"{prediction.capture}: class {prediction.cls} (p {prediction.probability:.2f}), turn "
                 f"{prediction.setting.rotation_deg:+.0f}° clockwise\nred: grasp here; green dashed: the "
                 f"receiver's part; end confidence {prediction.alignment.confidence:.2f}", fontsize=8)
    fig.tight_layout()
    return fig


def plot_settings_grid(items, ncols: int = 6, *, baselines: bool = False) -> plt.Figure:
    """Many captures with their settings: ``items`` are (colour image, prediction, true grasp
    box or None)."""
    items = list(items)
    fig, axes = _grid(len(items), ncols, size=2.4)
    for ax, (colour, prediction, truth_box) in zip(axes, items):
        draw_setting(ax, colour, prediction, truth_box=truth_box, baselines=baselines)
    fig.tight_layout()
    return fig


def plot_setting_errors(errors) -> plt.Figure:
    """The distributions of the three errors per method (box plots, every capture a dot)."""
    metrics = [("rotation_error_deg", "rotation error (degrees)", 15), ("grasp_error_diag",
               "grasp-centre error (of the diagonal)", 0.10), ("grasp_iou", "grasp rectangle IoU", None)]
    methods = list(dict.fromkeys(errors["method"]))
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    rng = np.random.default_rng(0)
    for ax, (column, label, bound) in zip(axes, metrics):
        data = [errors.loc[errors["method"] == m, column].to_numpy() for m in methods]
        ax.boxplot(data, showfliers=False)
        for i, values in enumerate(data, start=1):
            ax.scatter(i + rng.uniform(-0.15, 0.15, len(values)), values, s=6, alpha=0.5,
                       color=SETTING_COLOURS.get(methods[i - 1], "grey"))
        if bound is not None:
            ax.axhline(bound, color="grey", ls=":", lw=1)
        ax.set_xticks(range(1, len(methods) + 1), methods, fontsize=8)
        ax.set_title(label, fontsize=9)
    fig.tight_layout()
    return fig


def plot_class_settings(settings, references: dict) -> plt.Figure:
    """Each class's learned setting drawn on each of its training objects' reference images:
    the grasp (red) placed by the class's setting in the object's frame (that of its silhouette
    without the tag's label, as the settings were learned), and the presented up (red arrow)
    against the reference up (white)."""
    from matplotlib.patches import Polygon

    from handoverlib.transfer.frame import reference_frame
    from handoverlib.transfer.learn import silhouettes
    from handoverlib.transfer.place import place_setting

    shapes = silhouettes(references.values())
    objects = [(o, c) for o, c in sorted(settings.object_class.items(), key=lambda kv: (kv[1], kv[0])) if o in references]
    fig, axes = _grid(len(objects), 5, size=2.4)
    for ax, (name, cls) in zip(axes, objects):
        obj = references[name]
        frame = reference_frame(shapes[name])
        placed = place_setting(settings.classes[cls], frame, settings.unit)
        ax.imshow(obj.image[..., ::-1])
        ax.add_patch(Polygon(placed.grasp_box, closed=True, fc=SETTING_COLOURS["ours"], alpha=0.4,
                             ec=SETTING_COLOURS["ours"]))
        _arrow(ax, frame.centre, frame.angle_deg, 0.45 * frame.length, "white")
        _arrow(ax, frame.centre, placed.presented_deg, 0.4 * frame.length, SETTING_COLOURS["ours"])
        s = settings.classes[cls]
        ax.set_title(f"{name} (class {cls})\npresented {s.rotation_deg:+.0f}° ± {s.rotation_sd:.0f}°", fontsize=7)
    fig.tight_layout()
    return fig
