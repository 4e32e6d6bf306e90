"""Headless Chromium for tests: skipped with a reason when absent, required where CI says so."""
import os
import re
import shutil

import pytest

from handoverlib.workflow.browser import find_chromium


def require_browser():
    """Skip (or, with ``HANDOVER_REQUIRE_BROWSER=1`` as in CI, fail) without Chromium and chromedriver."""
    if find_chromium() and (os.environ.get("HANDOVER_CHROMEDRIVER") or shutil.which("chromedriver")):
        return
    message = "no Chromium and chromedriver (apt-get install chromium chromium-driver)"
    if os.environ.get("HANDOVER_REQUIRE_BROWSER") == "1":
        pytest.fail(message + "; required in CI")
    pytest.skip(message)


try:
    from selenium.common.exceptions import NoSuchElementException, StaleElementReferenceException
    RETRY = (NoSuchElementException, StaleElementReferenceException)
except ImportError:         # selenium is pinned; without it the browser tests fail on import anyway
    RETRY = ()


def heat_map_k(driver):
    """The explorer heat map's k, checked against its columns (None while it is being redrawn)."""
    from selenium.webdriver.common.by import By

    table = driver.find_element(By.CSS_SELECTOR, "table.heat-map")
    k = int(table.get_attribute("data-k"))
    first = table.find_elements(By.CSS_SELECTOR, "tr:nth-child(2) td")
    return k if len(first) == k else None


def k_slider_handle(driver):
    """The handle of the explorer's k slider (None until it is drawn)."""
    from selenium.webdriver.common.by import By

    for slider in driver.find_elements(By.CSS_SELECTOR, ".widget-slider"):
        if slider.text.startswith("k"):
            return slider.find_element(By.CSS_SELECTOR, ".noUi-handle")
    return None


def move_k_one_step(driver, k: int) -> int:
    """Move the explorer's k slider one step with the keyboard (left from 15, ci's largest k, else
    right) until the heat map follows; returns the new k. A key press can land before the slider
    listens: it is tried again."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    handle = WebDriverWait(driver, 60, ignored_exceptions=RETRY).until(lambda d: k_slider_handle(d))
    driver.execute_script("arguments[0].scrollIntoView(); arguments[1].focus();",
                          driver.find_element(By.CSS_SELECTOR, ".handover-explorer"), handle)
    key, want = (Keys.ARROW_LEFT, k - 1) if k == 15 else (Keys.ARROW_RIGHT, k + 1)
    for _ in range(3):
        if WebDriverWait(driver, 10, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d)) == k:
            handle.send_keys(key)
        try:
            WebDriverWait(driver, 20, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d) == want)
            break
        except TimeoutException:
            handle = WebDriverWait(driver, 10, ignored_exceptions=RETRY).until(lambda d: k_slider_handle(d))
            driver.execute_script("arguments[0].focus();", handle)
    assert WebDriverWait(driver, 10, ignored_exceptions=RETRY).until(lambda d: heat_map_k(d)) == want
    return want


# ----------------------------------------------------------------------------- the page as a person sees it
#: The scatter's points (2-D: one ``path.point`` per sample).
SCATTER_POINTS = ".handover-scatter .js-plotly-plot .scatterlayer .point"
#: The lines of the scatter's hover label (null while none is shown).
HOVER_LINES = ("const t = document.querySelector('.handover-scatter .hoverlayer .hovertext text.nums');"
               "if (!t) return null;"
               "const lines = Array.from(t.querySelectorAll('tspan.line')).map(s => s.textContent);"
               "return lines.length ? lines : [t.textContent];")
#: Log records' levels, as a cell's stderr would show them.
LOG_TEXT = re.compile(r"\b(INFO|WARNING)\b")


def scatter_points(driver) -> int:
    """How many points the explorer's scatter draws."""
    from selenium.webdriver.common.by import By

    return len(driver.find_elements(By.CSS_SELECTOR, SCATTER_POINTS))


def visible_images(driver, selector: str = ".handover-explorer img") -> int:
    """Images matching ``selector`` that are shown and loaded."""
    return driver.execute_script("return Array.from(document.querySelectorAll(arguments[0]))"
                                 ".filter(i => i.offsetParent !== null && i.naturalWidth > 0).length", selector)


def images_outside_the_explorer(driver, within: str) -> int:
    """Images under ``within`` (a CSS selector) that are not the explorer's: a report figure drawn on the page."""
    return driver.execute_script("return Array.from(document.querySelectorAll(arguments[0] + ' img'))"
                                 ".filter(i => !i.closest('.handover-explorer')).length", within)


def hover_and_click_a_point(driver) -> tuple[list[str], str]:
    """Hover over a point of the scatter, then click it, as a person would; returns the hover
    label's lines and the frame caption the click shows (``sample N: object, session/frame``).
    A point can be redrawn under the pointer, or the click land before the figure listens: tried
    again, three times."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    def caption(d):
        found = re.search(r"^sample \d+: .*$", d.find_element(By.CSS_SELECTOR, ".handover-explorer").text, re.M)
        return found.group(0) if found else None

    for _ in range(3):
        point = WebDriverWait(driver, 30, ignored_exceptions=RETRY).until(
            lambda d: (d.find_elements(By.CSS_SELECTOR, SCATTER_POINTS) or [None])[0])
        driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", point)
        try:
            ActionChains(driver).move_to_element(point).perform()
            hover = WebDriverWait(driver, 10, ignored_exceptions=RETRY).until(lambda d: d.execute_script(HOVER_LINES))
            ActionChains(driver).move_to_element(point).click().perform()
            return hover, WebDriverWait(driver, 20, ignored_exceptions=RETRY).until(caption)
        except (TimeoutException, *RETRY):
            continue
    pytest.fail("a click on the scatter showed no sample's frame: "
                + driver.find_element(By.CSS_SELECTOR, ".handover-explorer").text[-1000:])


def severe_console_entries(driver) -> list[str]:
    """The browser console's SEVERE entries since the last call (a ``webdriver(logs=True)``)."""
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def external_requests(driver) -> list[str]:
    """What the page asked for from outside this machine since the last call (a
    ``webdriver(logs=True)``): every request and websocket over the network (http, https, ws,
    wss) not to a loopback address; ``data:``, ``blob:`` and Chromium's own ``chrome:`` URLs stay
    in the browser."""
    import json
    from urllib.parse import urlsplit

    urls = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            url = message["params"]["request"]["url"]
        elif message["method"] == "Network.webSocketCreated":
            url = message["params"]["url"]
        else:
            continue
        parts = urlsplit(url)
        if parts.scheme in ("http", "https", "ws", "wss") and parts.hostname not in ("127.0.0.1", "localhost", "::1"):
            urls.append(url)
    return urls
