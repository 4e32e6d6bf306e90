"""The notebooks run headless under papermill on the ci profile and write their outputs; the
report page loads in headless Chromium with every image."""
import json
import shutil

import pandas as pd
import pytest

from browser import require_browser
from handoverlib.workflow.runner import NOTEBOOKS_DIR, REPORTS_DIR, run_notebooks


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
        "classification": ("fig3_9_rgbd.png", "table4_4_accuracy.csv", "fig4_7_curves.png", "fig4_8_confusion.png",
                           "table4_6_precision_recall.csv", "fig4_9_mispredicted.png", "model.pt"),
        "object_impact": ("table4_9_impact.csv", "fig4_10_object_impact.png", "fig4_11_per_object.png"),
        "explore_clusters": ("explorer.png",),
    }
    for section, names in expected.items():
        for name in names:
            assert (tmp_path / "ci" / section / name).stat().st_size > 0, f"{section}/{name}"
    report = tmp_path / "ci"
    comparison = pd.read_csv(report / "comparison.csv").set_index("quantity")
    row = comparison.loc["test accuracy, mean over folds (Table 4.4)"]
    assert float(row["thesis"]) == 0.906 and 0 <= float(row["ours"]) <= 1
    assert float(row["difference"]) == pytest.approx(float(row["ours"]) - 0.906)
    # nothing changed: only the page is written again
    again = run_notebooks("ci", reports_dir=tmp_path)
    assert all(r.skipped for r in again)
    check_report_page(report / "index.html", min_images=30)


def check_report_page(index, min_images):
    """Open the page in headless Chromium: every image loads; the screenshot is kept next to it."""
    from handoverlib.workflow.browser import webdriver

    require_browser()
    with webdriver((1400, 1800)) as driver:
        driver.get(index.resolve().as_uri())
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])")
        text = driver.find_element("tag name", "body").text
        missing = driver.execute_script("return Array.from(document.querySelectorAll('figure'))"
                                        ".filter(f => f.querySelector('.missing'))"
                                        ".map(f => f.querySelector('figcaption').textContent)")
        driver.save_screenshot(str(index.with_name("index_browser.png")))
    missing = [src for src, loaded in images if not loaded]
    assert not missing and len(images) >= min_images, (missing, len(images))
    for caption in ("Fig 3.3", "Fig 3.4", "Fig 3.5-3.7", "Table 4.1", "Fig 4.1", "Fig 4.2", "Fig 4.3", "Fig 4.4",
                    "Fig 4.5", "Table 4.2", "Fig 4.6", "Fig 3.9", "Table 4.3", "Table 4.4", "Fig 4.7", "Table 4.5",
                    "Fig 4.8", "Table 4.6", "Fig 4.9", "Table 4.7", "Tables 4.8-4.9", "Fig 4.10", "Fig 4.11",
                    "Run time of each stage", "Every number the thesis reports"):
        assert caption in text, caption
        assert not any(m.startswith(caption) for m in missing), (caption, missing)
    kept = REPORTS_DIR / "browser-tests"
    kept.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(index.with_name("index_browser.png"), kept / "index_ci.png")


@pytest.mark.slow
def test_the_thesis_assets_profile_runs_on_the_real_assets(tmp_path, thesis_data):
    """The thesis-assets profile, made smaller (same keys): Fig 3.3, 3.4, 3.9 and 4.6 on the real
    objects, the network tested on the real prepared test images."""
    import yaml

    from handoverlib.workflow.profiles import PARAMS_DIR

    params = yaml.safe_load((PARAMS_DIR / "thesis-assets.yaml").read_text())
    params["study"].update(participants=3, frames_per_phase={"fetching": 1, "approach": 1, "moment": 2,
                                                             "exchange": 1, "after": 1})
    params["classification"].update(copies_per_photo=3, folds=2, epochs=2, impact_steps=[3])
    profile = tmp_path / "thesis-assets-small.yaml"
    profile.write_text(yaml.safe_dump(params))
    run_notebooks(str(profile), reports_dir=tmp_path / "reports")
    report = tmp_path / "reports" / "thesis-assets-small"
    for name in ("reference_objects/fig3_3_reference_objects.png", "reference_objects/fig3_4_masks.png",
                 "classification/fig3_9_rgbd.png", "clustering/fig4_6_settings_on_objects.png", "index.html"):
        assert (report / name).stat().st_size > 0, name
    objects = pd.read_csv(report / "reference_objects" / "object_properties.csv")
    assert len(objects) == 15 and objects["db_centre_x"].notna().all()        # the real objects.db
    real = pd.read_csv(report / "classification" / "real_test_images.csv")
    assert len(real) == len(pd.read_csv(thesis_data / "test-images-sample" / "labels.csv"))
    tested = pd.read_csv(report / "classification" / "table4_3_test_objects.csv")
    assert tested["images"].sum() == len(real)          # the test set is the real prepared images
    assert "class assignment where the recordings are missing" in (report / "index.html").read_text()
    from handoverlib.workflow.profiles import REPO_ROOT
    for kind in ("synthetic", "studies", "extracted"):
        shutil.rmtree(REPO_ROOT / "data" / kind / "thesis-assets-small", ignore_errors=True)
