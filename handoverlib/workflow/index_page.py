"""``reports/<profile>/index.html``: every figure and table in thesis order, with captions.

Each item names the file a notebook writes (``<section>/<stem>.png`` or ``.csv``) and, where the
thesis published one, its figure from ``thesis-data/published-figures`` (copied next to the page)
or its numbers (in the tables themselves and in ``comparison.csv``).
"""
from __future__ import annotations

import html
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import pandas as pd


@dataclass(frozen=True)
class ReportItem:
    """One figure or table of the report."""

    section: str
    stem: str
    caption: str
    kind: str = "figure"                 # "figure" (png + svg) or "table" (csv)
    thesis: tuple[str, ...] = ()         # published-figures/<name>.jpg shown beside ours


#: The report in thesis order (DESIGN.md's list of figures and tables).
ITEMS: tuple[ReportItem, ...] = (
    ReportItem("reference_objects", "fig3_3_reference_objects", "Fig 3.3: reference objects with the mask outline, "
               "the tag and the centre of mass (cross: computed, circle: objects.db)"),
    ReportItem("reference_objects", "fig3_4_masks", "Fig 3.4: binary masks of the reference objects"),
    ReportItem("reference_objects", "object_properties", "Object areas by both definitions (contour: the thesis's "
               "text; bounding box: its code), diagonal and centre", "table"),
    ReportItem("synthetic_study", "objects_contact_sheet", "The twin's objects: 15 handed over, 12 only photographed"),
    ReportItem("synthetic_study", "phases_hammer", "One handover phase by phase, the truth drawn on it"),
    ReportItem("synthetic_study", "rgbd_captures", "RGB-D captures: the twin next to the thesis's Kinect shots"),
    ReportItem("synthetic_study", "true_handover_styles", "The twin's true handover styles per object"),
    ReportItem("synthetic_study", "extraction_vs_truth", "Per-frame extraction on the handover moments against "
               "the truth", "table"),
    ReportItem("extraction", "fig3_5_3_7_observations", "Fig 3.5-3.7: handover frames, the object masked out, "
               "the grasp region; a false positive (the receiver's grasp) rejected by the filter"),
    ReportItem("extraction", "rejections_by_reason", "Why frames were not taken as handover samples"),
    ReportItem("extraction", "filter_precision_recall", "The handover-frame filter against the truth, next to "
               "the thesis-style extraction", "table"),
    ReportItem("extraction", "errors_vs_truth", "Per-stage error against the truth"),
    ReportItem("extraction", "skin_ranges", "Skin range calibrated per giver (thesis: Cr 133-173, Cb 77-127)", "table"),
    ReportItem("clustering", "table4_1_principal_axes", "Table 4.1: principal axes", "table"),
    ReportItem("clustering", "fig4_1_pca_variance", "Fig 4.1: variance kept by each principal component"),
    ReportItem("clustering", "fig4_2_k_sweep", "Fig 4.2: inertia and mean silhouette against k, the chosen k marked",
               thesis=("sum-sqr-dist", "mean-silhouette")),
    ReportItem("clustering", "k_choice", "The choice of k, ours and the thesis's", "table"),
    ReportItem("clustering", "fig4_3_silhouettes", "Fig 4.3: per-sample silhouettes for k - 1, k, k + 1",
               thesis=("silhouette_6",)),
    ReportItem("clustering", "fig4_4_clusters", "Fig 4.4: samples and centroids in the principal components"),
    ReportItem("clustering", "fig4_5_heat_map", "Fig 4.5: samples of each object in each cluster",
               thesis=("obj-sample-assignment",)),
    ReportItem("clustering", "table4_2_assignment", "Table 4.2: object to class, next to the thesis's", "table"),
    ReportItem("clustering", "clusterers", "Other clusterers on the same features (adjusted Rand index)", "table"),
    ReportItem("clustering", "fig4_6_settings_on_objects", "Fig 4.6: the class settings drawn on the objects",
               thesis=("objects",)),
    ReportItem("classification", "fig3_9_rgbd", "Fig 3.9: colour, depth and the RG-D image the network sees"),
    ReportItem("classification", "table4_3_test_objects", "Table 4.3: the objects never handed over", "table"),
    ReportItem("classification", "table4_4_accuracy", "Table 4.4: validation and test accuracy over the folds", "table"),
    ReportItem("classification", "fig4_7_curves", "Fig 4.7: loss and accuracy per epoch, every fold",
               thesis=("loss", "val", "test")),
    ReportItem("classification", "table4_5_per_object", "Table 4.5: test accuracy per new object", "table"),
    ReportItem("classification", "fig4_8_confusion", "Fig 4.8: confusion matrix of the best fold", thesis=("confmat",)),
    ReportItem("classification", "table4_6_precision_recall", "Table 4.6: precision, recall and F1 per class", "table"),
    ReportItem("classification", "fig4_9_mispredicted", "Fig 4.9 and Appendix A: mispredicted test images"),
    ReportItem("classification", "leave_one_object_out", "Leave one training object out", "table"),
    ReportItem("classification", "real_test_images", "Sim-to-real: the final model on the real thesis test images",
               "table"),
    ReportItem("object_impact", "table4_7_pairs", "Table 4.7: the object pairs in the order they are added", "table"),
    ReportItem("object_impact", "table4_9_impact", "Tables 4.8-4.9: accuracy against the number of objects", "table"),
    ReportItem("object_impact", "fig4_10_object_impact", "Fig 4.10: validation and test accuracy against the "
               "number of training objects", thesis=("object-impact-acc",)),
    ReportItem("object_impact", "fig4_11_per_object", "Fig 4.11: test accuracy of each new object against the "
               "number of training objects", thesis=("object-impact-confmat",)),
    ReportItem("explore_clusters", "explorer", "The cluster explorer (notebook 05) at the profile's k"),
)

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
figure{margin:1.5em 0} figcaption{font-weight:600;margin-bottom:.4em}
.pair{display:flex;gap:1em;align-items:flex-start;flex-wrap:wrap} .pair img{max-width:100%}
.ours{flex:3;min-width:320px} .thesis{flex:2;min-width:240px} .thesis img{max-height:360px}
.label{font-size:.85em;color:#666} table{border-collapse:collapse;font-size:.85em}
td,th{border:1px solid #ddd;padding:2px 6px;text-align:right} .missing{color:#a33}
"""


def _table_html(path: Path, max_rows: int = 40) -> str:
    table = pd.read_csv(path)
    shown = table.head(max_rows).round(3)
    note = f"<p class='label'>first {max_rows} of {len(table)} rows</p>" if len(table) > max_rows else ""
    return shown.to_html(index=False, na_rep="", border=0) + note


def _item_html(item: ReportItem, report_dir: Path, thesis_dir: Path | None) -> str:
    folder = report_dir / item.section
    caption = f"<figcaption>{html.escape(item.caption)}</figcaption>"
    missing = (f"<figure>{caption}<p class='missing'>not produced by this profile "
               f"({item.section}/{item.stem}.{'csv' if item.kind == 'table' else 'png'} is absent)</p></figure>")
    if item.kind == "table":
        path = folder / f"{item.stem}.csv"
        if not path.is_file():
            return missing
        return (f"<figure>{caption}{_table_html(path)}"
                f"<p class='label'><a href='{item.section}/{item.stem}.csv'>{item.stem}.csv</a></p></figure>")
    png = folder / f"{item.stem}.png"
    if not png.is_file():
        return missing
    ours = (f"<div class='ours'><div class='label'>ours (<a href='{item.section}/{item.stem}.svg'>SVG</a>)</div>"
            f"<img src='{item.section}/{item.stem}.png' alt='{html.escape(item.caption)}'></div>")
    published = []
    for name in item.thesis:
        source = thesis_dir / f"{name}.jpg" if thesis_dir else None
        if source is not None and source.is_file():
            target = report_dir / "thesis-figures" / f"{name}.jpg"
            target.parent.mkdir(exist_ok=True)
            shutil.copyfile(source, target)
            published.append(f"<div class='label'>thesis ({name}.jpg)</div>"
                             f"<img src='thesis-figures/{name}.jpg' alt='thesis figure {name}'>")
    thesis = f"<div class='thesis'>{''.join(published)}</div>" if published else ""
    return f"<figure>{caption}<div class='pair'>{ours}{thesis}</div></figure>"


def _title(section: str) -> str:
    return section.replace("_", " ").capitalize()


def write_index(report_dir: str | Path, *, profile: str, description: str, version: str,
                stages: pd.DataFrame, comparison: pd.DataFrame, thesis_figures: Path | None,
                items: Sequence[ReportItem] = ITEMS, profile_text: str = "") -> Path:
    """Write ``index.html`` of a report folder; returns its path.

    Parameters
    ----------
    stages : DataFrame
        One row per notebook: ``notebook``, ``status`` (ran / unchanged), ``seconds``.
    comparison : DataFrame
        :func:`~handoverlib.workflow.comparison.comparison_table`.
    thesis_figures : path or None
        ``thesis-data/published-figures``, copied next to the page where an item names one.
    profile_text : str
        The profile's YAML, shown folded under the title.
    """
    report_dir = Path(report_dir)
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>handoverlib report: {html.escape(profile)}</title>"
             f"<style>{STYLE}</style></head><body>",
             "<h1>Learning handover settings from observation: the thesis regenerated</h1>",
             f"<p>Profile <b>{html.escape(profile)}</b>: {html.escape(description)}. "
             f"Package: handoverlib {html.escape(version)}.</p>",
             (f"<details><summary>the profile's parameters</summary><pre>{html.escape(profile_text)}</pre></details>"
              if profile_text else ""),
             "<nav id='contents'></nav>",
             "<h2>Run time of each stage</h2>", stages.round(1).to_html(index=False, border=0),
             "<p class='label'>unchanged: inputs and parameters as at its last successful run, not re-executed "
             "(seconds of that run)</p>"]
    current = None
    sections: list[str] = []
    for item in items:
        block = _item_html(item, report_dir, thesis_figures)
        if item.section != current:
            current = item.section
            sections.append(current)
            parts.append(f"<h2 id='{current}'>{html.escape(_title(current))}</h2>")
        parts.append(block)
    parts.append("<h2 id='comparison'>Every number the thesis reports, next to ours</h2>")
    links = [f"<a href='#{s}'>{html.escape(_title(s))}</a>" for s in sections] + ["<a href='#comparison'>comparison</a>"]
    parts[parts.index("<nav id='contents'></nav>")] = f"<nav id='contents'><p>{' · '.join(links)}</p></nav>"
    if len(comparison):
        parts.append(comparison.round(3).to_html(index=False, na_rep="", border=0))
        parts.append("<p class='label'><a href='comparison.csv'>comparison.csv</a>; difference = ours - thesis</p>")
    else:
        parts.append("<p class='missing'>the thesis's reference-results.yaml was not found</p>")
    parts.append("</body></html>")
    path = report_dir / "index.html"
    path.write_text("\n".join(parts))
    return path
