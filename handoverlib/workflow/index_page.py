"""``reports/<profile>/index.html``: every figure and table in thesis order, with captions.

Each item names the file a notebook writes (``<section>/<stem>.png`` or ``.csv``) and, where the
thesis published one, its figure from ``thesis-data/published-figures`` (copied next to the page)
or its numbers (in the tables themselves and in ``comparison.csv``).
"""
from __future__ import annotations

import html
import shutil
from pathlib import Path
from typing import Sequence

import pandas as pd

from handoverlib.files import write_text_atomically
from handoverlib.workflow.registry import ITEMS, ReportItem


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
               f"({item.section}/{item.key}.{'csv' if item.kind == 'table' else 'png'} is absent)</p></figure>")
    if item.kind == "table":
        path = folder / f"{item.key}.csv"
        if not path.is_file():
            return missing
        return (f"<figure>{caption}{_table_html(path)}"
                f"<p class='label'><a href='{item.section}/{item.key}.csv'>{item.key}.csv</a></p></figure>")
    png = folder / f"{item.key}.png"
    if not png.is_file():
        return missing
    ours = (f"<div class='ours'><div class='label'>ours (<a href='{item.section}/{item.key}.svg'>SVG</a>)</div>"
            f"<img src='{item.section}/{item.key}.png' alt='{html.escape(item.caption)}'></div>")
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
        One row per notebook: ``notebook``, ``status`` (ran / unchanged / not applicable / not
        selected), ``seconds``.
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
             "(seconds of that run); not selected: left out of this run (<code>--only</code>), its section shows "
             "what an earlier run left</p>"]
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
    return write_text_atomically(report_dir / "index.html", "\n".join(parts))
