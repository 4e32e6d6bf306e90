"""The explorer as a page of its own: Voilà serves notebook 05 as ``make explore`` does, headless
Chromium waits for the widgets, moves k with the slider and the heat map must follow."""
import json
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from browser import RETRY, heat_map_k, move_k_one_step, require_browser
from handoverlib.workflow.explore_page import EXPLORER_NOTEBOOK, server_environment, voila_command, write_page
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
    cmd = voila_command(page, 8866)
    assert cmd[1:] == [str(page), "--port=8866", "--no-browser", "--Voila.ip=localhost", "--show_tracebacks=True"]
    assert main(["explore", "--profile", "no-such", "--prepare-only"]) == 2     # before any server starts
    assert "no profile 'no-such'" in capsys.readouterr().err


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
def test_the_explorer_page_renders_without_code_and_follows_the_k_slider(chromium, ci_study, page_workspace,
                                                                        tmp_path):
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from handoverlib.workflow.browser import free_port, webdriver

    page = write_page("ci", page_workspace, tmp_path / "pages",
                      overrides={"study_dir": str(ci_study.root), "clustering": {"n_init": 3}})
    assert page == (tmp_path / "pages" / "ci" / "05_explore_clusters.ipynb").resolve()
    port, log = free_port(), tmp_path / "voila.log"
    with open(log, "w") as out:
        server = subprocess.Popen(voila_command(page, port, ip="127.0.0.1", port_retries=0), stdout=out,
                                  stderr=subprocess.STDOUT, env=server_environment(page_workspace))
    try:
        wait_listening(port, server, log)
        with webdriver((1600, 1300)) as driver:
            driver.get(f"http://127.0.0.1:{port}/")
            try:
                WebDriverWait(driver, 300).until(lambda d: d.find_elements(By.CSS_SELECTOR, "table.heat-map"))
            except TimeoutException:
                pytest.fail(f"no heat map on the page: {driver.find_element(By.TAG_NAME, 'body').text[-2000:]}\n"
                            f"{log.read_text()[-2000:]}")
            k = WebDriverWait(driver, 30, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d))
            text = driver.find_element(By.TAG_NAME, "body").text
            assert "Cluster explorer" in text and "open_section" not in text     # the text, not the code
            study = driver.find_element(By.CSS_SELECTOR, ".handover-explorer select")   # the study control
            assert [o.text for o in study.find_elements(By.TAG_NAME, "option")] == ["ci"]
            want = move_k_one_step(driver, k)
            assert f"k = {want}" in driver.find_element(By.CSS_SELECTOR, ".handover-explorer").text
            # the curves and Fig 4.6 on the objects are drawn
            WebDriverWait(driver, 60).until(lambda d: d.execute_script(
                "return Array.from(document.querySelectorAll('.handover-explorer img'))"
                ".filter(i => i.offsetParent !== null && i.naturalWidth > 0).length") >= 2)
            time.sleep(1)                               # let it paint before the screenshot
            kept = Workspace.at(REPO).reports / "browser-tests"
            kept.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(kept / "voila.png"))
    finally:
        stop(server)
    assert server.returncode is not None
    assert (kept / "voila.png").stat().st_size > 10_000
