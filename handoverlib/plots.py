"""What every stage's figures share: saving a figure, a grid of image panels.

The figures themselves live with the stage they draw, each in its package's ``figures`` module
(``handoverlib.frames.figures``, ``handoverlib.synth.figures``, ``handoverlib.clustering.figures``,
``handoverlib.classification.figures``, ``handoverlib.transfer.figures``); each returns a
matplotlib Figure and shows nothing. This module is a leaf: it imports no other module of the
library, so any layer may draw with it.
"""
from __future__ import annotations

import math
import os
from collections.abc import Iterable
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np


def save_figure(fig: plt.Figure, folder: str | Path, name: str, formats: Iterable[str] = ("png", "svg")) -> list[Path]:
    """Save a figure once per format.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    folder : str or Path
        Where to write it; created (with its parents) when missing.
    name : str
        The files' stem: ``folder/name.<fmt>``.
    formats : iterable of str, default ("png", "svg")
        The formats, matplotlib's names; a PNG is written at 150 dpi.

    Returns
    -------
    list of Path
        The files written, in the order of ``formats``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = folder / f"{name}.{fmt}"
        # whole or not at all (this leaf writes its own temporary file: a full disk leaves the last figure)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            fig.savefig(tmp, dpi=150 if fmt == "png" else None, bbox_inches="tight", format=fmt)
            os.replace(tmp, path)
        except OSError as exc:
            if exc.filename is None:
                exc.filename = str(path)        # a full disk's error names the figure
            raise
        finally:
            tmp.unlink(missing_ok=True)
        paths.append(path)
    return paths


def grid(n: int, ncols: int, size: float = 2.2) -> tuple[plt.Figure, np.ndarray]:
    """A figure of square-ish panels, axes switched off, for ``n`` images.

    Parameters
    ----------
    n : int
        How many panels are needed; the grid has ``ceil(n / ncols)`` rows, so its last row may
        have panels to spare (left blank).
    ncols : int
        Panels per row.
    size : float, default 2.2
        The width of a panel, inches; its height is 8 % more (room for a title).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure.
    axes : numpy.flatiter
        Its axes in reading order (row by row), ``nrows * ncols`` of them.
    """
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(ncols * size, nrows * size * 1.08), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    return fig, axes.flat
