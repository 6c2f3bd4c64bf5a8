"""The one place that launches Debian's Chromium for the browser tests and the demo's participant check.

Playwright cannot download its own browsers here, so every launch names ``/usr/bin/chromium`` (which
decodes H.264) and the flags a headless run in a container needs. ``browser_marks()`` marks a test
module as a browser test that is skipped, with the apt command, where Chromium is not installed.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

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


def screenshot(page, name: str, tmp_path: Path, *, prefix: str, env: str) -> Path:
    """A full-page PNG ``PREFIX-NAME.png`` in ``tmp_path``, copied to the folder ``$ENV`` names when set
    (how docs/ gets its committed screenshots)."""
    path = Path(tmp_path) / f"{prefix}-{name}.png"
    page.screenshot(path=str(path), full_page=True)
    target = os.environ.get(env)
    if target:
        Path(target).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(target) / path.name)
    return path
