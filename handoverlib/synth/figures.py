"""Figures of the digital twin: contact sheets of its objects, frames with their true tag and
hand outlines, RGB-D captures, and the latent truth of how each object is handed over.

Each ``plot_*`` function returns a matplotlib Figure and shows nothing. Images are shown the way
a person saw the scene (flipped, not mirrored); coordinates are the library's (px, x right, y down).
"""
from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.plots import grid


CLASS_COLOURS = {"A": "#1f77b4", "B": "#ff7f0e", "C": "#2ca02c", "D": "#d62728", "E": "#9467bd"}


def plot_contact_sheet(images: list[np.ndarray], titles: list[str], ncols: int = 9,
                       masks: list[np.ndarray] | None = None) -> plt.Figure:
    """A grid of BGR images with titles, each zoomed to its mask when masks are given."""
    fig, axes = grid(len(images), ncols, size=1.7)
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
    fig, axes = grid(len(frames), ncols, size=3.0)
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


def plot_outline_panels(panels, beside: list | None = None, half: int = 260, ncols: int = 3) -> plt.Figure:
    """Frames with outlines drawn on them (:class:`~handoverlib.synth.tagless.OutlinePanel`),
    each zoomed on its centre (``half`` px each way), a legend of the outlines' labels; with
    ``beside`` (one BGR image or None per panel: the author's drawn output), each panel with
    that image to its right."""
    columns = 2 if beside is not None else ncols
    rows = -(-len(panels) // (1 if beside is not None else columns)) if panels else 1
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.6 * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat:
        ax.axis("off")
    for i, panel in enumerate(panels):
        ax = flat[i * 2] if beside is not None else flat[i]
        ax.imshow(cv2.cvtColor(np.ascontiguousarray(panel.image), cv2.COLOR_BGR2RGB))
        for label, outline, colour in panel.outlines:
            closed = np.vstack([outline, outline[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color=colour, linewidth=1.6, label=label)
        cx, cy = panel.centre
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy + half, cy - half)
        ax.set_title(panel.title, fontsize=8)
        if panel.outlines:
            ax.legend(loc="lower right", fontsize=7)
        if beside is not None:
            other = flat[i * 2 + 1]
            if beside[i] is not None:
                other.imshow(cv2.cvtColor(beside[i], cv2.COLOR_BGR2RGB))
                other.set_title("the thesis author's extraction output", fontsize=8)
    fig.tight_layout()
    return fig
