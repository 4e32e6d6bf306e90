"""Plotting functions the notebooks call; each returns a matplotlib Figure and shows nothing.

Images are shown the way a person saw the scene (flipped, not mirrored); coordinates are the
library's (px, x right, y down).
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import cv2
import matplotlib


import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .objects import ReferenceObject  # noqa: E402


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
