"""Every notebook runs top to bottom on the ci profile as JupyterLab runs it (kernel in notebooks/,
only `profile` injected), writes every item the registry declares, and the report page loads in
headless Chromium with every image."""
import shutil

import nbformat
import pandas as pd
import pytest

from browser import require_browser
from conftest import REPO, WORKSPACE
from handoverlib.workflow import registry
from handoverlib.workflow.runner import notebook_files, run_notebooks

@pytest.mark.slow
def test_ci_profile_runs_every_notebook_from_notebooks_with_only_the_profile(thesis_data):
    """The runner with the workspace's own reports/ injects nothing but `profile`: this is what a
    `papermill --cwd notebooks -p profile ci` of each notebook does (and Run All in JupyterLab)."""
    report = WORKSPACE.report_dir("ci")
    runs = run_notebooks("ci", WORKSPACE, force=True)
    assert [r.notebook.name for r in runs] == [p.name for p in notebook_files(REPO / "notebooks")]
    assert all(not r.skipped for r in runs)
    executed = nbformat.read(report / "02_clustering.ipynb", as_version=4)
    injected = [c for c in executed.cells if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and injected[0].source.strip().splitlines()[-1] == 'profile = "ci"'
    for item in registry.ITEMS:
        for name in item.files:
            assert (report / name).is_file() and (report / name).stat().st_size > 0, name
    comparison = pd.read_csv(report / "comparison.csv").set_index("quantity")
    row = comparison.loc["test accuracy, mean over folds (Table 4.4)"]
    assert float(row["thesis"]) == 0.906 and 0 <= float(row["ours"]) <= 1
    assert float(row["difference"]) == pytest.approx(float(row["ours"]) - 0.906)
    # every number the thesis reports has ours, but the object-impact steps ci did not train
    trained = set(pd.read_csv(report / "object_impact" / "table4_9_impact.csv")["objects"])
    empty = comparison[comparison["ours"].isna()].index
    assert trained and all("Table 4.9" in q and int(q.split(" with ")[1].split()[0]) not in trained
                           for q in empty), list(empty)
    assert len(comparison) - len(empty) >= 60
    # nothing changed: only the page is written again
    again = run_notebooks("ci", WORKSPACE)
    assert all(r.skipped for r in again)
    check_report_page(report / "index.html", min_images=30)
    # the same notebook from the repository root, as `papermill --cwd .` runs it
    import jupytext
    import papermill

    (report / "reference_objects" / "fig3_4_masks.png").unlink()
    papermill.execute_notebook(jupytext.read(REPO / "notebooks" / "00_reference_objects.py"),
                               str(report / "from_root.ipynb"), parameters={"profile": "ci"}, cwd=str(REPO),
                               progress_bar=False)
    assert (report / "reference_objects" / "fig3_4_masks.png").is_file()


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
    missing_images = [src for src, loaded in images if not loaded]
    assert not missing_images and len(images) >= min_images, (missing_images, len(images))
    for entry in registry.ITEMS:
        assert entry.caption in text, entry.caption
    assert not missing, missing
    for caption in ("Run time of each stage", "Every number the thesis reports"):
        assert caption in text, caption
    kept = WORKSPACE.reports / "browser-tests"
    kept.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(index.with_name("index_browser.png"), kept / "index_ci.png")


@pytest.mark.slow
def test_the_thesis_assets_profile_runs_on_the_real_assets(tmp_path, thesis_data):
    """The thesis-assets profile, made smaller (extends it): Fig 3.3, 3.4, 3.9 and 4.6 on the real
    objects, the network tested on the real prepared test images, the settings of new objects on
    a study whose twin has no test captures. Only the notebooks whose path differs on the real
    assets run; the others (the twin, extraction, object impact, explorer, text vs code) run the
    same code on real objects as on the ci twin's (test_ci_profile_runs_every_notebook_...), and
    the author's extractor is compared on real objects in test_thesis_code_oracle."""
    profile = tmp_path / "thesis-assets-small.yaml"
    profile.write_text(f"extends: {REPO / 'params' / 'thesis-assets.yaml'}\n"
                       "study:\n  participants: 3\n"
                       "  frames_per_phase: {fetching: 1, approach: 1, moment: 2, exchange: 1, after: 1}\n"
                       "classification: {copies_per_photo: 3, folds: 2, epochs: 2, impact_steps: [3], methods: [descriptors]}\n")
    try:
        runs = run_notebooks(profile, WORKSPACE, tmp_path / "reports",
                             only=["reference_objects", "clustering", "classification", "new_object_settings"])
        assert [r.notebook.stem for r in runs if r.selected] == [
            "00_reference_objects", "02_clustering", "03_classification", "07_new_object_settings"]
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
    finally:
        for kind in ("synthetic", "studies", "extracted"):
            shutil.rmtree(WORKSPACE.data / kind / "thesis-assets-small", ignore_errors=True)
