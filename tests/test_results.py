"""No result number typed by hand: the README's headline table and docs/results.md are what
docs/results.json (written by `make figures` from the default report) renders."""
import json
import shutil
from pathlib import Path

import pytest

from handoverlib.workflow.results import HEADLINES, check_headline, headline_values, render

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_and_the_results_page_are_what_the_recorded_results_render():
    assert check_headline(ROOT / "docs", ROOT / "README.md") == []
    record = json.loads((ROOT / "docs" / "results.json").read_text())
    assert [row["quantity"] for row in record["rows"]] == [h.quantity for h in HEADLINES]


@pytest.mark.parametrize("where", ["README.md", "docs/results.md"])
def test_a_number_edited_by_hand_is_found(tmp_path, where):
    (tmp_path / "docs").mkdir()
    for name in ("README.md", "docs/results.md", "docs/results.json"):
        shutil.copy(ROOT / name, tmp_path / name)
    record = json.loads((ROOT / "docs" / "results.json").read_text())
    shown = render(record).splitlines()
    row = next(line for line in shown if "chosen k" in line)
    path = tmp_path / where
    text = path.read_text()
    assert row in text
    path.write_text(text.replace(row, row.replace(f"| {record['rows'][3]['ours']} |", "| 99 |"), 1))
    problems = check_headline(tmp_path / "docs", tmp_path / "README.md")
    assert len(problems) == 1 and where.split("/")[-1] in problems[0]


def test_the_recorded_results_are_the_reports_when_it_is_here():
    """On a machine that ran `make figures` at the recorded commit, the record is the report's."""
    report = ROOT / "reports" / "default"
    record = json.loads((ROOT / "docs" / "results.json").read_text())
    try:
        rows = headline_values(report)
    except Exception as exc:                      # noqa: BLE001 - no (complete) default report here
        pytest.skip(f"no complete default report here ({exc})")
    stamps = report / ".stamps"
    if not stamps.is_dir() or any(p.stat().st_mtime > (ROOT / "docs" / "results.json").stat().st_mtime
                                  for p in stamps.glob("*.json")):
        pytest.skip("the default report is newer than docs/results.json: `make figures` writes both")
    assert rows == record["rows"]
