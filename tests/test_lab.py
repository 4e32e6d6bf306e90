"""The explorer in a real JupyterLab, as an analyst opens it: headless Chromium opens
``notebooks/05_explore_clusters.py`` (jupytext) in a workspace, runs all cells from ``notebooks/``,
counts the scatter's points, hovers over one and clicks it, moves k with the slider; the frame view
and the heat map must follow. The cells' outputs are the app only (no log line, no report figure),
the console has no SEVERE entry and nothing is asked from outside the machine. Saving the notebook
afterwards leaves its source as it was (no outputs reach the file)."""
import time

import pytest

from browser import (LOG_TEXT, RETRY, external_requests, heat_map_k, hover_and_click_a_point,
                     images_outside_the_explorer, move_k_one_step, require_browser, scatter_points,
                     severe_console_entries, visible_images)
from conftest import REPO, WORKSPACE

pytestmark = pytest.mark.slow

FIND_NOTEBOOK = ("const w = Array.from(window.jupyterapp ? window.jupyterapp.shell.widgets('main') : [])"
                 ".find(w => w.sessionContext);")
KERNEL_IDLE = FIND_NOTEBOOK + ("return !!(w && w.sessionContext.session && w.sessionContext.session.kernel"
                               " && w.sessionContext.session.kernel.status === 'idle');")
RUN_ALL = FIND_NOTEBOOK + ("window.jupyterapp.shell.activateById(w.id);"
                           "window.jupyterapp.commands.execute('notebook:run-all-cells');")
SAVE = ("const done = arguments[arguments.length - 1];" + FIND_NOTEBOOK +
        "w.context.save().then(() => done(true), e => done(String(e)));")


def analyst_workspace(root, study):
    """A copy of the repository's profiles and notebooks, the ci twin in its data/ and its
    extraction cached (as notebook 01 leaves it); notebook 05's parameters cell edited to the ci
    profile, as an analyst would."""
    import shutil

    from handoverlib.workflow.pipeline import study_extraction
    from handoverlib.workflow.workspace import Workspace

    shutil.copytree(REPO / "params", root / "params")
    shutil.copytree(REPO / "notebooks", root / "notebooks")
    workspace = Workspace(root.resolve(), WORKSPACE.thesis_data)
    (workspace.data / "synthetic").mkdir(parents=True)
    (workspace.data / "synthetic" / "ci").symlink_to(study.root, target_is_directory=True)
    study_extraction(study, workspace.extraction_dir("ci"), progress=False)
    notebook = root / "notebooks" / "05_explore_clusters.py"
    text = notebook.read_text()
    for old, new in (('profile = "default"', 'profile = "ci"'),
                     ("overrides = {}", 'overrides = {"clustering": {"n_init": 3}}')):
        assert old in text
        text = text.replace(old, new, 1)
    notebook.write_text(text)
    return workspace, notebook


def test_the_explorer_runs_in_jupyterlab_shows_its_scatter_and_follows_the_k_slider(ci_study, tmp_path):
    import pandas as pd
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from handoverlib.workflow.browser import jupyter_lab, webdriver

    require_browser()
    workspace, notebook = analyst_workspace(tmp_path / "lab", ci_study)
    samples = pd.read_parquet(workspace.extraction_dir("ci") / "samples.parquet")
    source = notebook.read_text()
    heat = (By.CSS_SELECTOR, "table.heat-map")
    with jupyter_lab(workspace.root) as (url, token), webdriver((1600, 1300), logs=True) as driver:
        driver.get(f"{url}/lab/tree/notebooks/05_explore_clusters.py?token={token}")
        WebDriverWait(driver, 120).until(lambda d: d.execute_script(KERNEL_IDLE))
        driver.execute_script(RUN_ALL)
        WebDriverWait(driver, 300).until(lambda d: d.find_elements(*heat))
        k = WebDriverWait(driver, 30, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d))
        # dismiss the news prompt, then move k one step with the keyboard on the slider's handle
        driver.execute_script("Array.from(document.querySelectorAll('button')).filter(b => b.textContent.trim() "
                              "=== 'No').forEach(b => b.click())")
        move_k_one_step(driver, k)
        # the scatter holds every sample; hovering names one, a click shows its frame with the grasp
        WebDriverWait(driver, 60).until(lambda d: scatter_points(d) == len(samples))
        hover, caption = hover_and_click_a_point(driver)
        assert hover[0] in samples["object"].tolist() and f"{hover[0]}, {hover[-1]}" in caption
        # the curves, Fig 4.6 on the objects and now the clicked sample's frame: three images shown
        WebDriverWait(driver, 60).until(lambda d: visible_images(d) >= 3)
        # the cells show the app only: no log line, no figure saved for the report (the last cell ran)
        WebDriverWait(driver, 120).until(lambda d: d.execute_script(KERNEL_IDLE))
        outputs = "\n".join(o.text for o in driver.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output"))
        assert not LOG_TEXT.search(outputs), LOG_TEXT.search(outputs)
        assert "sweep cached" not in outputs and images_outside_the_explorer(driver, ".jp-OutputArea-output") == 0
        time.sleep(1)                               # let it paint before the screenshot
        assert severe_console_entries(driver) == []
        assert external_requests(driver) == []
        kept = WORKSPACE.reports / "browser-tests"
        kept.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(kept / "explorer.png"))
        # saving from JupyterLab writes the source back through jupytext: outputs never reach it
        assert driver.execute_async_script(SAVE) is True
    assert (kept / "explorer.png").stat().st_size > 10_000
    assert notebook.read_text() == source
    assert sorted(p.name for p in notebook.parent.glob("05_*")) == [notebook.name]
    report = workspace.reports / "ci" / "explore_clusters"            # anchored at the workspace
    assert (report / "explorer.png").is_file() and "sweep cached" in (report / "log.txt").read_text()
