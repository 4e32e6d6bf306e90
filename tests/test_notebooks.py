"""The notebooks run headless under papermill on the ci profile and write their outputs."""
import json

import pytest

from handoverlib.report import NOTEBOOKS_DIR, run_notebooks


def test_notebooks_are_committed_without_outputs():
    for path in NOTEBOOKS_DIR.glob("*.ipynb"):
        cells = json.loads(path.read_text())["cells"]
        assert not any(c.get("outputs") for c in cells), path.name
        assert any("parameters" in c.get("metadata", {}).get("tags", []) for c in cells), path.name


@pytest.mark.slow
def test_ci_profile_runs_every_notebook(tmp_path, thesis_data):
    runs = run_notebooks("ci", reports_dir=tmp_path)
    assert [r.notebook.name for r in runs] == sorted(p.name for p in NOTEBOOKS_DIR.glob("*.ipynb"))
    out = tmp_path / "ci" / "00_reference_objects"
    for name in ("fig3_3_reference_objects.png", "fig3_3_reference_objects.svg", "fig3_4_masks.png",
                 "object_properties.csv"):
        assert (out / name).stat().st_size > 0, name
