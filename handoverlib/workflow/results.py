"""The headline results: a short table of the report's main numbers, written from the report.

``make figures`` (default profile) calls :func:`write_headline`: it reads the numbers from
``reports/<profile>/`` (each section's ``results.json`` and tables), records them with the commit,
the profile and the date in ``docs/results.json``, renders them as ``docs/results.md`` and puts the
same table into the README between its ``results`` markers. No current result is typed by hand:
``tests/test_results.py`` renders ``docs/results.json`` again and compares it with both.
"""
from __future__ import annotations

import json
import re
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from handoverlib.errors import HandoverError
from handoverlib.files import write_text_atomically

BEGIN = "<!-- results: begin"
END = "<!-- results: end -->"


class ResultsError(HandoverError):
    """A report that lacks a headline number, or a README without the results markers."""


@dataclass(frozen=True)
class Headline:
    """One row of the headline table: where its number is in a report, and how it is shown."""

    stage: str
    quantity: str
    read: Callable[[Path], float | int | str]
    digits: int = 3
    thesis: tuple[str, str] | None = None     # (section, quantity) of the thesis's number in comparison.csv


def _json(section: str, *keys: str) -> Callable[[Path], object]:
    def read(report: Path):
        value = json.loads((report / section / "results.json").read_text())
        for key in keys:
            value = value[key]
        return value
    return read


def _csv(section: str, table: str, row, column: str, index_col=0) -> Callable[[Path], object]:
    def read(report: Path):
        frame = pd.read_csv(report / section / f"{table}.csv", index_col=index_col)
        return frame.loc[row, column]
    return read


def _settings(given: str, method: str, column: str) -> Callable[[Path], object]:
    def read(report: Path):
        frame = pd.read_csv(report / "new_object_settings" / "error_decomposition.csv")
        return frame[(frame["given"] == given) & (frame["method"] == method)][column].iloc[0]
    return read


def _summary(frame: str, column: str) -> Callable[[Path], object]:
    def read(report: Path):
        table = pd.read_csv(report / "new_object_settings" / "errors_summary.csv", index_col=["frame", "method"])
        return table.loc[(frame, "ours"), column]
    return read


HEADLINES = (
    Headline("extraction", "handover moments found: precision", _csv("extraction", "filter_precision_recall",
                                                                   "filter + calibration", "precision")),
    Headline("extraction", "handover moments found: recall", _csv("extraction", "filter_precision_recall",
                                                                "filter + calibration", "recall")),
    Headline("extraction", "rotation error against the truth, median (deg)",
             _csv("extraction", "errors_vs_truth", "rotation_error_deg", "50%")),
    Headline("clustering", "chosen k", _json("clustering", "chosen_k"), thesis=("4.1 clustering", "chosen k")),
    Headline("clustering", "objects' classes against the true classes (adjusted Rand)",
             _csv("clustering", "clusterers", "k-means", "ari_objects_vs_truth", index_col="method")),
    Headline("classification", "learner", _json("classification", "learner")),
    Headline("classification", "twin test accuracy, mean over folds", _json("classification", "table_4_4", "test", "mean"),
             thesis=("4.2 classification", "test accuracy, mean over folds (Table 4.4)")),
    Headline("classification", "validation accuracy, mean over folds",
             _json("classification", "table_4_4", "validation", "mean"),
             thesis=("4.2 classification", "validation accuracy, mean over folds (Table 4.4)")),
    Headline("classification", "the thesis's real test images: balanced accuracy (final model)",
             _json("classification", "real_test_images_balanced_accuracy")),
    Headline("new-object settings", "rotation error, frame from the picture, median (deg)",
             _settings("predicted", "ours", "median_rotation_error_deg"), digits=1),
    Headline("new-object settings", "rotation error, true frame given, median (deg)",
             _settings("frame", "ours", "median_rotation_error_deg"), digits=1),
    Headline("new-object settings", "grasp centre error, true frame given, median (diagonal)",
             _settings("frame", "ours", "median_grasp_error_diag")),
    Headline("new-object settings", "tagged: rotation error, frame from the tag, median (deg)",
             _summary("tag", "median_rotation_error_deg"), digits=1),
    Headline("new-object settings", "tagged: grasp centre error, frame from the tag, median (diagonal)",
             _summary("tag", "median_grasp_error_diag")),
    Headline("new-object settings", "untagged: axis error (modulo the end), median (deg)",
             _summary("shape", "median_axis_error_deg"), digits=1),
    Headline("new-object settings", "untagged: share of ends said (coverage)", _summary("shape", "coverage")),
    Headline("new-object settings", "untagged: ends said right (committed precision)",
             _summary("shape", "committed_precision")),
)


def headline_values(report: Path) -> list[dict]:
    """Every :data:`HEADLINES` row read from the report folder ``report`` (``reports/<profile>``).

    Raises
    ------
    ResultsError
        A number the report does not hold (a section not run); the message names the section.
    """
    rows = []
    for h in HEADLINES:
        try:
            value = h.read(Path(report))
            thesis = _thesis_value(Path(report), h.thesis) if h.thesis else ""
        except (OSError, KeyError, IndexError, ValueError) as exc:
            raise ResultsError(f"{report}: no {h.stage} number '{h.quantity}' ({type(exc).__name__}: {exc}); "
                               "run every notebook first (make figures)") from None
        value = value.item() if hasattr(value, "item") else value
        rows.append({"stage": h.stage, "quantity": h.quantity, "ours": value, "digits": h.digits, "thesis": thesis})
    return rows


def _thesis_value(report: Path, where: tuple[str, str]) -> str:
    """The thesis's number of one row of the report's ``comparison.csv`` (read from the thesis's
    published numbers by the runner), as that table writes it; "" when the report has none."""
    table = pd.read_csv(report / "comparison.csv", dtype=str, keep_default_na=False)
    found = table[(table["section"] == where[0]) & (table["quantity"] == where[1])]["thesis"]
    if found.empty:
        raise KeyError(f"comparison.csv has no row {where}")
    return found.iloc[0]


def render(record: dict) -> str:
    """The Markdown table of a headline record (:func:`write_headline`'s ``docs/results.json``)."""
    lines = [f"Profile `{record['profile']}`, commit `{record['commit']}`, {record['date']}.", "",
             "| stage | quantity | ours | thesis |", "|---|---|---|---|"]
    for row in record["rows"]:
        value = row["ours"]
        shown = f"{value:.{row['digits']}f}" if isinstance(value, float) else str(value)
        lines.append(f"| {row['stage']} | {row['quantity']} | {shown} | {row['thesis']} |")
    return "\n".join(lines) + "\n"


def _block(readme_text: str) -> re.Match:
    match = re.search(re.escape(BEGIN) + r"[^\n]*\n(.*?)" + re.escape(END), readme_text, re.S)
    if match is None:
        raise ResultsError(f"the README has no results markers ({BEGIN} ... {END})")
    return match


def readme_block(readme_text: str) -> str:
    """What the README holds between its results markers."""
    return _block(readme_text).group(1)


def with_readme_block(readme_text: str, table: str) -> str:
    """The README with ``table`` between its results markers (in place of what was there)."""
    match = _block(readme_text)
    return readme_text[:match.start(1)] + table + readme_text[match.end(1):]


def _commit(root: Path) -> str:
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.stdout.strip() or "unknown"


def write_headline(report: Path, profile: str, docs: Path, readme: Path) -> Path:
    """Record the headline numbers of ``report`` in ``docs/results.json``, render them into
    ``docs/results.md`` and into the README's results block; returns the Markdown page."""
    record = {"profile": profile, "commit": _commit(Path(readme).parent), "date": time.strftime("%Y-%m-%d"),
              "rows": headline_values(Path(report))}
    table = render(record)
    text = with_readme_block(Path(readme).read_text(), table)
    write_text_atomically(Path(docs) / "results.json", json.dumps(record, indent=1) + "\n")
    page = write_text_atomically(Path(docs) / "results.md", "# Current results\n\n" + RESULTS_INTRO + table)
    write_text_atomically(readme, text)
    return page


RESULTS_INTRO = """The default profile's headline numbers, written by `make figures` from its report
(`reports/default/`): the rows are declared in `handoverlib/workflow/results.py`, and
`tests/test_results.py` checks this page and the README's table against `results.json` beside it.
The thesis's number stands beside ours where it reports one; every other number of the thesis is in
the report's `comparison.csv`.

"""


def check_headline(docs: Path, readme: Path) -> list[str]:
    """What differs between ``docs/results.json`` and the tables made from it (``docs/results.md``,
    the README's block): one line per difference, empty when they agree."""
    record = json.loads((Path(docs) / "results.json").read_text())
    table = render(record)
    problems = []
    page = (Path(docs) / "results.md").read_text()
    if not page.endswith(table):
        problems.append(f"{Path(docs) / 'results.md'}: its table is not the one docs/results.json gives")
    block = readme_block(Path(readme).read_text())
    if block != table:
        wrong = [line for line in block.splitlines() if line not in table.splitlines()]
        problems.append(f"{readme}: its results table differs from docs/results.json at: {wrong[:3]}")
    return problems
