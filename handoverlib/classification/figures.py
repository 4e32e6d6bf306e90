"""Figures of the classification (thesis section 4.2): RG-D panels (Fig 3.9), image grids and
predictions, training curves (Fig 4.7), confusion matrices (Fig 4.8) and the impact of the
number of training objects (Figs 4.10, 4.11). Loads no PyTorch.

Each ``plot_*`` function returns a matplotlib Figure and shows nothing. Images are shown the way
a person saw the scene (flipped, not mirrored); coordinates are the library's (px, x right, y down).
"""
from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.plots import grid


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
    fig, axes = grid(max(len(images), 1), ncols, size=1.9)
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
    fig, axes = grid(max(len(images), 1), ncols, size=1.9)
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
