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
