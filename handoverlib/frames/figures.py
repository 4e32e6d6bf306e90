"""Figures of the frame extraction (thesis section 3.3.2): the reference objects and their
masks (Figs 3.3, 3.4), observations with their grasp (Figs 3.5-3.7), the extraction's error
distributions and rejection counts.

Each ``plot_*`` function returns a matplotlib Figure and shows nothing. Images are shown the way
a person saw the scene (flipped, not mirrored); coordinates are the library's (px, x right, y down).
"""
from __future__ import annotations

from collections.abc import Iterable

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.frames.objects import ReferenceObject
from handoverlib.plots import grid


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
    fig, axes = grid(len(objects), ncols)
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
    fig, axes = grid(len(objects), ncols)
    for ax, obj in zip(axes, objects):
        ax.imshow(obj.mask, cmap="gray", vmin=0, vmax=255)
        ax.set_title(obj.name, fontsize=8)
        _zoom(ax, obj)
    fig.suptitle("Binary masks of the reference objects", fontsize=9)
    fig.tight_layout()
    return fig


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
