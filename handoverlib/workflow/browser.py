"""Headless Chromium for the report's screenshot and the browser tests.

Chromium is Debian's package (``apt-get install chromium chromium-driver``); ``$HANDOVER_CHROMIUM``
names another binary. The flags keep it off the network, which this machine does not have.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from contextlib import contextmanager
from pathlib import Path

from handoverlib.errors import HandoverError

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars")


class BrowserError(HandoverError):
    """No Chromium, or it failed."""


def find_chromium() -> str | None:
    """The Chromium binary: ``$HANDOVER_CHROMIUM``, else the first of chromium, chromium-browser, google-chrome."""
    env = os.environ.get("HANDOVER_CHROMIUM")
    if env:
        return env
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


def screenshot(page: str | Path, png: str | Path, size: tuple[int, int] = (1400, 2400), timeout: float = 120) -> Path:
    """Render ``page`` (a file or a URL) headless into ``png`` (``size`` = width, height in px)."""
    binary = find_chromium()
    if binary is None:
        raise BrowserError("no Chromium found (apt-get install chromium, or set HANDOVER_CHROMIUM)")
    url = page if str(page).startswith(("http://", "https://", "file://")) else Path(page).resolve().as_uri()
    png = Path(png).resolve()
    with tempfile.TemporaryDirectory() as profile:
        cmd = [binary, *FLAGS, f"--user-data-dir={profile}", f"--screenshot={png}",
               f"--window-size={size[0]},{size[1]}", "--virtual-time-budget=5000", url]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as exc:
            raise BrowserError(f"chromium timed out rendering {url}") from exc
    if done.returncode != 0 or not png.is_file():
        raise BrowserError(f"chromium failed on {url}: {done.stderr[-500:]}")
    return png


@contextmanager
def webdriver(size: tuple[int, int] = (1400, 1000), logs: bool = False):
    """A Selenium WebDriver on headless Chromium (Debian's chromedriver), closed on exit.

    ``logs``: keep the console's entries (``driver.get_log("browser")``) and the network's events
    (``driver.get_log("performance")``: every request the page made), for a test to read.
    """
    from selenium import webdriver as wd
    from selenium.webdriver.chrome.service import Service

    binary = find_chromium()
    driver_path = os.environ.get("HANDOVER_CHROMEDRIVER") or shutil.which("chromedriver")
    if binary is None or driver_path is None:
        raise BrowserError("no Chromium or chromedriver (apt-get install chromium chromium-driver)")
    options = wd.ChromeOptions()
    options.binary_location = binary
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--window-size={size[0]},{size[1]}")
    if logs:
        options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    with tempfile.TemporaryDirectory() as profile:
        options.add_argument(f"--user-data-dir={profile}")
        driver = wd.Chrome(options=options, service=Service(driver_path))
        try:
            yield driver
        finally:
            driver.quit()


def free_port() -> int:
    """A TCP port free on loopback now."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def jupyter_lab(root: str | Path, timeout: float = 90):
    """A JupyterLab server on loopback serving ``root`` (the app exposed as ``window.jupyterapp``);
    yields its base URL with the token. Stopped on exit."""
    import sys
    import time
    import urllib.request

    port, token = free_port(), os.urandom(8).hex()
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={Path(root).resolve()}",
           "--expose-app-in-browser", "--LabApp.news_url=", "--LabApp.check_for_updates_class="
           "jupyterlab.NeverCheckForUpdate", "--ServerApp.disable_check_xsrf=True"]
    log_file = tempfile.NamedTemporaryFile("w+", suffix=".log", delete=False)
    server = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            try:
                urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    log_file.seek(0)
                    raise BrowserError(f"JupyterLab did not start: {log_file.read()[-2000:]}")
                time.sleep(0.5)
        yield url, token
    finally:
        server.terminate()
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
        log_file.close()
        os.unlink(log_file.name)
