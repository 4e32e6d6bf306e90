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

from .objects import ReferenceObject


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
        values = errors[column].dropna()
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
