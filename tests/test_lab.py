"""The explorer in a real JupyterLab, as an analyst opens it: headless Chromium opens
``notebooks/05_explore_clusters.py`` (jupytext) in a workspace, runs all cells from ``notebooks/``,
moves k with the slider and clicks a point of the scatter; the heat map and the frame view must
follow. Saving the notebook afterwards leaves its source as it was (no outputs reach the file)."""
import time

import pytest

from browser import RETRY, heat_map_k, move_k_one_step, require_browser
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


def test_the_explorer_runs_in_jupyterlab_and_follows_the_k_slider(ci_study, tmp_path):
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from handoverlib.workflow.browser import jupyter_lab, webdriver

    require_browser()
    workspace, notebook = analyst_workspace(tmp_path / "lab", ci_study)
    source = notebook.read_text()
    heat = (By.CSS_SELECTOR, "table.heat-map")
    with jupyter_lab(workspace.root) as (url, token), webdriver((1600, 1300)) as driver:
        driver.get(f"{url}/lab/tree/notebooks/05_explore_clusters.py?token={token}")
        WebDriverWait(driver, 120).until(lambda d: d.execute_script(KERNEL_IDLE))
        driver.execute_script(RUN_ALL)
        WebDriverWait(driver, 300).until(lambda d: d.find_elements(*heat))
        k = WebDriverWait(driver, 30, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d))
        # dismiss the news prompt, then move k one step with the keyboard on the slider's handle
        driver.execute_script("Array.from(document.querySelectorAll('button')).filter(b => b.textContent.trim() "
                              "=== 'No').forEach(b => b.click())")
        move_k_one_step(driver, k)
        # a click on a point of the scatter shows that sample's frame
        driver.execute_script("arguments[0].scrollIntoView({block: 'center'})",
                              driver.find_element(By.CSS_SELECTOR, ".js-plotly-plot"))
        time.sleep(1)
        point = WebDriverWait(driver, 30).until(
            lambda d: (d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer path.point") or [None])[0])
        for attempt in range(3):
            ActionChains(driver).move_to_element(point).click().perform()
            try:
                WebDriverWait(driver, 20).until(
                    lambda d: "sample " in d.find_element(By.CSS_SELECTOR, ".handover-explorer").text)
                break
            except TimeoutException:
                point = driver.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer path.point")[0]
        assert "sample " in driver.find_element(By.CSS_SELECTOR, ".handover-explorer").text
        # the curves, Fig 4.6 on the objects and now the clicked sample's frame: three images shown
        WebDriverWait(driver, 60).until(lambda d: d.execute_script(
            "return Array.from(document.querySelectorAll('.handover-explorer img'))"
            ".filter(i => i.offsetParent !== null && i.naturalWidth > 0).length") >= 3)
        time.sleep(1)                               # let it paint before the screenshot
        kept = WORKSPACE.reports / "browser-tests"
        kept.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(kept / "explorer.png"))
        # saving from JupyterLab writes the source back through jupytext: outputs never reach it
        assert driver.execute_async_script(SAVE) is True
    assert (kept / "explorer.png").stat().st_size > 10_000
    assert notebook.read_text() == source
    assert sorted(p.name for p in notebook.parent.glob("05_*")) == [notebook.name]
    assert (workspace.reports / "ci" / "explore_clusters" / "explorer.png").is_file()   # anchored at the workspace
