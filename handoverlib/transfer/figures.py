"""Figures of the settings for new objects: a capture with its predicted setting (what
``handover settings --draw`` writes), many of them in a grid, the errors per method against
the twin's truth, and each class's learned setting on its training objects.

Each ``plot_*`` function returns a matplotlib Figure and shows nothing. Images are shown the way
a person saw the scene (flipped, not mirrored); coordinates are the library's (px, x right, y down).
"""
from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from handoverlib.plots import grid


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
    grasp (green), with ``baselines`` the baselines' grasps. An end left to confirm shows both
    candidates: the other end's grasp hatched and its presented direction dashed. Zoomed on the object."""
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
    other = prediction.other_end
    if not prediction.end_said and other is not None:
        ax.add_patch(Polygon(other.grasp_box, closed=True, fill=False, hatch="////", ec=SETTING_COLOURS["ours"], lw=1.0))
        _arrow(ax, frame.centre, other.presented_deg, reach * 0.6, "#911eb4", f"or {other.rotation_deg:+.0f}°")
    half = zoom * max(frame.length, frame.width) / 2 + 10
    ax.set_xlim(frame.centre[0] - half, frame.centre[0] + half)
    ax.set_ylim(frame.centre[1] + half, frame.centre[1] - half)
    if title:
        end = ("tag" if prediction.frame_source == "tag" else
               f"end p {prediction.end_probability:.2f}" + ("" if prediction.end_said else ": confirm"))
        ax.set_title(f"{prediction.capture}\nclass {prediction.cls} ({prediction.probability:.2f}), {end}", fontsize=7)


def plot_setting(capture, prediction) -> plt.Figure:
    """One capture with its setting drawn (:func:`draw_setting`), the picture ``handover
    settings --draw`` writes."""
    fig, ax = plt.subplots(figsize=(5, 5))
    draw_setting(ax, capture.colour, prediction)
    if prediction.frame_source == "tag":
        end = f"frame from tag {prediction.tag_id}"
    elif prediction.end_said:
        end = f"end right with p {prediction.end_probability:.2f}"
    else:
        end = (f"END UNCERTAIN (p {prediction.end_probability:.2f}): confirm; hatched/purple: "
               f"the other end, turn {prediction.other_end.rotation_deg:+.0f}°")
    ax.set_title(f"{prediction.capture}: class {prediction.cls} (p {prediction.probability:.2f}), turn "
                 f"{prediction.setting.rotation_deg:+.0f}° clockwise\nred: grasp here; green dashed: the "
                 f"receiver's part; {end}", fontsize=8)
    fig.tight_layout()
    return fig


def plot_settings_grid(items, ncols: int = 6, *, baselines: bool = False) -> plt.Figure:
    """Many captures with their settings: ``items`` are (colour image, prediction, true grasp
    box or None)."""
    items = list(items)
    fig, axes = grid(len(items), ncols, size=2.4)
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
    fig, axes = grid(len(objects), 5, size=2.4)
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


def plot_end_reliability(probability, right, *, training=None, bins: int = 5) -> plt.Figure:
    """The end confidence's reliability diagram: the captures binned by the probability that
    their end is right (0.5-1), each bin's share that was right against its mean probability
    (on the diagonal: calibrated), the captures per bin written beside; ``training`` (probability,
    right) of the left-out training objects' views, the calibration's own data, drawn too."""
    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    ax.plot([0.5, 1], [0.5, 1], color="grey", ls=":", lw=1, label="calibrated")
    edges = np.linspace(0.5, 1.0, bins + 1)
    series = [("new objects (twin test captures)", probability, right, SETTING_COLOURS["ours"])]
    if training is not None:
        series.append(("training objects, each left out", *training, "#4363d8"))
    for label, p, r, colour in series:
        p, r = np.asarray(p, np.float64), np.asarray(r, bool)
        which = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
        xs, ys, ns = [], [], []
        for b in range(bins):
            inside = which == b
            if inside.any():
                xs.append(p[inside].mean()), ys.append(r[inside].mean()), ns.append(int(inside.sum()))
        ax.plot(xs, ys, "o-", color=colour, label=label)
        for x, y, n in zip(xs, ys, ns):
            ax.annotate(str(n), (x, y), textcoords="offset points", xytext=(4, -10), fontsize=7, color=colour)
    ax.set_xlim(0.48, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("probability that the end is right (calibrated)")
    ax.set_ylabel("share of ends right")
    ax.set_title("end confidence: reliability (numbers: captures per bin)", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig
