"""The one place that launches Debian's Chromium for the browser tests and the demo's participant check.

Playwright cannot download its own browsers here, so every launch names ``/usr/bin/chromium`` (which
decodes H.264) and the flags a headless run in a container needs. ``BROWSER_TEST_MARKS`` marks a test
module as a browser test that is skipped, with the apt command, where Chromium is not installed.
"""
from __future__ import annotations

import os

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--no-first-run"]
# a microphone (a file's sound, or Chromium's beep) granted without asking; media plays without a gesture
FAKE_MEDIA = ["--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
              "--autoplay-policy=no-user-gesture-required"]
DESKTOP = {"width": 1280, "height": 860}
PHONE = {"width": 390, "height": 844}
MISSING = f"Debian chromium not installed at {CHROMIUM} (apt-get install -y chromium)"


def launch(playwright, *extra: str):
    """Headless Chromium from a ``sync_playwright()`` context, with ``extra`` flags after the common ones."""
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=[*ARGS, *extra])


def browser_marks() -> list:
    """``pytestmark`` of a browser test module: browser, slow, skipped without Chromium."""
    import pytest

    return [pytest.mark.browser, pytest.mark.slow, requires_chromium()]


def requires_chromium():
    import pytest

    return pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=MISSING)
