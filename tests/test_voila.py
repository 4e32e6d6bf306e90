"""The explorer as a page of its own: Voilà serves notebook 05 as ``make explore`` does, headless
Chromium waits for the widgets, counts the scatter's points, hovers over one and clicks it (its
frame must show), moves k with the slider (the heat map must follow); the page shows the app only
(no log line, no report figure), logs no SEVERE console entry and asks nothing from outside the
machine."""
import json
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from browser import (LOG_TEXT, RETRY, external_requests, heat_map_k, hover_and_click_a_point,
                     images_outside_the_explorer, move_k_one_step, require_browser, scatter_points,
                     severe_console_entries, visible_images)
from handoverlib.workflow.explore_page import (EXPLORER_NOTEBOOK, PAGE_EXTENSIONS, REPORT_ONLY, TEMPLATE, TEMPLATE_ROOT,
                                               server_environment, voila_command, write_page)
from handoverlib.workflow.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent

@pytest.fixture(scope="session")
def chromium():
    """Skip (or fail in CI) without Chromium before the twin is generated and extracted."""
    require_browser()


def copy_workspace(root: Path) -> Workspace:
    """The repository's profiles and notebook 05 in a workspace of their own."""
    shutil.copytree(REPO / "params", root / "params")
    (root / "notebooks").mkdir()
    shutil.copy(REPO / "notebooks" / EXPLORER_NOTEBOOK, root / "notebooks")
    return Workspace.at(root)


@pytest.fixture()
def page_workspace(ci_study, tmp_path):
    """A workspace in which the ci twin's extraction is cached (as notebook 01 leaves it): the page
    opens at once and writes nothing in the checkout."""
    from handoverlib.workflow.pipeline import study_extraction

    workspace = copy_workspace(tmp_path / "workspace")
    study_extraction(ci_study, workspace.extraction_dir("ci"), progress=False)
    return workspace


def test_handover_explore_writes_the_page_with_the_profile_injected(tmp_path, monkeypatch, capsys):
    from handoverlib.workflow.cli import main

    workspace = copy_workspace(tmp_path / "workspace")
    monkeypatch.setenv("HANDOVER_WORKSPACE", str(workspace.root))
    assert main(["explore", "--profile", "ci", "--prepare-only"]) == 0
    page = Path(capsys.readouterr().out.strip())
    assert page == workspace.reports / "explore" / "ci" / "05_explore_clusters.ipynb"
    cells = json.loads(page.read_text())["cells"]
    injected = next(c for c in cells if "injected-parameters" in c["metadata"].get("tags", []))
    assert 'profile = "ci"' in "".join(injected["source"])
    assert any("ExplorerApp(" in "".join(c["source"]) for c in cells if c["cell_type"] == "code")
    source = (REPO / "notebooks" / EXPLORER_NOTEBOOK).read_text()
    assert f'# %% tags=["{REPORT_ONLY}"]' in source and 'nb.figure("explorer"' in source
    assert not any(REPORT_ONLY in c["metadata"].get("tags", []) or 'nb.figure("explorer"' in "".join(c["source"])
                   for c in cells)                                   # the report's cells are left out
    cmd = voila_command(page, 8866)
    assert cmd[1:] == [str(page), "--port=8866", "--no-browser", "--Voila.ip=localhost", "--show_tracebacks=True",
                       "--template=handover", *(f"--VoilaConfiguration.extension_allowlist={e}" for e in PAGE_EXTENSIONS)]
    assert (TEMPLATE_ROOT / "voila" / "templates" / TEMPLATE / "index.html.j2").is_file()
    assert server_environment(workspace)["JUPYTER_PATH"].split(os.pathsep)[0] == str(TEMPLATE_ROOT)
    assert main(["explore", "--profile", "no-such", "--prepare-only"]) == 2     # before any server starts
    assert "no profile 'no-such'" in capsys.readouterr().err


def test_a_quiet_section_logs_to_its_file_not_to_the_cell(tmp_path):
    """Notebook 05 opens its section quiet: the library's records, other loggers' warnings and
    Python's warnings go to log.txt, none to stderr (a cell's output; a pink box on the page)."""
    import sys

    workspace = copy_workspace(tmp_path / "workspace")
    code = ("import logging, warnings; from handoverlib.workflow.notebook import open_section; "
            "from handoverlib.workflow.workspace import Workspace; "
            f"nb = open_section('ci', 'explore_clusters', quiet=True, workspace=Workspace.at({str(workspace.root)!r})); "
            "logging.getLogger('handoverlib.study').info('one'); nb.log('two'); "
            "logging.getLogger('elsewhere').warning('three'); warnings.warn('four'); "
            "print(nb.output_dir, nb.quiet)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    folder, quiet = done.stdout.split()
    assert done.stderr == "" and quiet == "True"
    logged = (Path(folder) / "log.txt").read_text()
    assert all(f"{level} {name}: {message}" in logged for level, name, message in (
        ("INFO", "handoverlib.study", "one"), ("INFO", "handoverlib.notebooks.explore_clusters", "two"),
        ("WARNING", "elsewhere", "three"))) and "UserWarning: four" in logged


def wait_listening(port: int, server: subprocess.Popen, log: Path, timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while True:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        if server.poll() is not None or time.monotonic() > deadline:
            pytest.fail(f"Voila did not start: {log.read_text()[-2000:]}")
        time.sleep(0.5)


def stop(server: subprocess.Popen) -> None:
    """SIGTERM by process id (Voilà then shuts its kernels down), SIGKILL if it hangs."""
    if server.poll() is None:
        os.kill(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.kill(server.pid, signal.SIGKILL)
            server.wait()


@pytest.mark.slow
def test_the_explorer_page_shows_the_app_its_scatter_and_follows_the_k_slider(chromium, ci_study, page_workspace,
                                                                               tmp_path):
    import pandas as pd
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from handoverlib.workflow.browser import free_port, webdriver

    samples = pd.read_parquet(page_workspace.extraction_dir("ci") / "samples.parquet")   # the page's samples
    page = write_page("ci", page_workspace, tmp_path / "pages",
                      overrides={"study_dir": str(ci_study.root), "clustering": {"n_init": 3}})
    assert page == (tmp_path / "pages" / "ci" / "05_explore_clusters.ipynb").resolve()
    port, log = free_port(), tmp_path / "voila.log"
    with open(log, "w") as out:
        server = subprocess.Popen(voila_command(page, port, ip="127.0.0.1", port_retries=0), stdout=out,
                                  stderr=subprocess.STDOUT, env=server_environment(page_workspace))
    try:
        wait_listening(port, server, log)
        with webdriver((1600, 1300), logs=True) as driver:
            driver.get(f"http://127.0.0.1:{port}/")
            try:
                WebDriverWait(driver, 300).until(lambda d: d.find_elements(By.CSS_SELECTOR, "table.heat-map"))
            except TimeoutException:
                pytest.fail(f"no heat map on the page: {driver.find_element(By.TAG_NAME, 'body').text[-2000:]}\n"
                            f"{log.read_text()[-2000:]}")
            k = WebDriverWait(driver, 30, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d))
            # the scatter holds every sample, and a click on one shows its frame with the grasp
            try:
                WebDriverWait(driver, 60).until(lambda d: scatter_points(d) >= len(samples))
            except TimeoutException:
                pass
            assert scatter_points(driver) == len(samples)
            hover, caption = hover_and_click_a_point(driver)
            assert hover[0] in samples["object"].tolist() and f"{hover[0]}, {hover[-1]}" in caption
            WebDriverWait(driver, 60).until(lambda d: visible_images(d) >= 3)    # curves, Fig 4.6, the frame
            # the app only: the introduction, no code, no log line, no figure saved for the report
            text = driver.find_element(By.TAG_NAME, "body").text
            assert "Cluster explorer" in text and "open_section" not in text     # the text, not the code
            assert "JupyterLab" not in text and "papermill" not in text
            assert not LOG_TEXT.search(text), LOG_TEXT.search(text)
            assert "sweep cached" not in text and images_outside_the_explorer(driver, "body") == 0
            study = driver.find_element(By.CSS_SELECTOR, ".handover-explorer select")   # the study control
            assert [o.text for o in study.find_elements(By.TAG_NAME, "option")] == ["ci"]
            want = move_k_one_step(driver, k)
            assert f"k = {want}" in driver.find_element(By.CSS_SELECTOR, ".handover-explorer").text
            WebDriverWait(driver, 60).until(lambda d: scatter_points(d) == len(samples))   # redrawn at the new k
            time.sleep(1)                               # let it paint before the screenshot
            assert severe_console_entries(driver) == []
            assert external_requests(driver) == []
            kept = Workspace.at(REPO).reports / "browser-tests"
            kept.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(kept / "voila.png"))
    finally:
        stop(server)
    assert server.returncode is not None
    assert (kept / "voila.png").stat().st_size > 10_000
