"""Headless Chromium for tests: skipped with a reason when absent, required where CI says so."""
import os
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
