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
    expected = {
        "reference_objects": ("fig3_3_reference_objects.png", "fig3_3_reference_objects.svg", "fig3_4_masks.png",
                              "object_properties.csv"),
        "clustering": ("table4_1_principal_axes.csv", "fig4_1_pca_variance.svg", "fig4_2_k_sweep.png",
                       "fig4_3_silhouettes.png", "fig4_4_clusters.png", "fig4_5_heat_map.svg", "table4_2_assignment.csv",
                       "clusterers.csv", "fig4_6_settings_on_objects.png", "fig4_6_settings_on_objects.svg"),
    }
    for section, names in expected.items():
        for name in names:
            assert (tmp_path / "ci" / section / name).stat().st_size > 0, f"{section}/{name}"
