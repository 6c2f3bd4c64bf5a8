"""A participant completes a served study in headless Chromium (the `make demo` check of issue 7).

    .venv/bin/python tests/demo_participant.py http://127.0.0.1:8000/s/demo/ [--screenshots DIR]

Consents, presses Play on every clip, checks that the clip really decodes and plays to its end before
the answer buttons enable, answers (alternating, from the keyboard every third trial), and prints the
completion code, the number of trials and the time taken. Exits non-zero on any failure.
"""
from __future__ import annotations

import argparse
import re
import secrets
import sys
import time
from pathlib import Path

from browser_wait import wait_until
from chromium import DESKTOP, launch


def run(url: str, screenshots: Path | None) -> dict:
    from playwright.sync_api import sync_playwright

    t0 = time.time()
    with sync_playwright() as p:
        browser = launch(p)
        page = browser.new_context(viewport=DESKTOP).new_page()
        page.goto(url + ("&" if "?" in url else "?") + "PROLIFIC_PID=demo-check-" + secrets.token_hex(3))

        def shot(name):
            if screenshots:
                screenshots.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(screenshots / f"demo-{name}.png"), full_page=True)

        shot("consent")
        page.get_by_label("I have read the above and agree to take part.").check()
        page.get_by_role("button", name="Continue").click()
        page.wait_for_selector("#sound-check, ul.facts")  # the sound check (on by default) or the instructions
        if page.query_selector("#sound-check"):  # tones made by the browser: play them, type their number
            page.get_by_role("button", name="Play the tones").click()
            wait_until(page, "!document.getElementById('id_heard').disabled", timeout=15000)
            page.fill("#id_heard", page.get_attribute("#sound-check", "data-tones"))
            page.get_by_role("button", name="Continue").click()
        page.get_by_role("link", name="Start").click()
        number, total, decoded = 0, None, []
        while True:
            wait_until(page, "document.querySelector('#completion-code') || "
                                   "/Trial \\d+ of \\d+/.test(document.body.innerText)", timeout=30000)
            if page.query_selector("#completion-code"):
                break
            m = re.search(r"Trial (\d+) of (\d+)", page.inner_text("body"))
            number, total = int(m.group(1)), int(m.group(2))
            real = page.get_by_role("button", name="Real", exact=True)
            synth = page.get_by_role("button", name="Synthesised")
            assert real.is_disabled() and synth.is_disabled(), f"trial {number}: answers enabled before playing"
            page.get_by_role("button", name="Play the video").click()
            wait_until(page, "document.getElementById('clip').currentTime > 0", timeout=15000)
            wait_until(page, "document.getElementById('clip').ended", timeout=30000)
            v = page.evaluate("""(() => { const v = document.getElementById('clip');
                return {t: v.currentTime, d: v.duration, frames: v.webkitDecodedFrameCount,
                        audio: v.webkitAudioDecodedByteCount}; })()""")
            assert v["frames"] > 10 and v["audio"] > 0, f"trial {number}: the clip did not really play: {v}"
            decoded.append(v)
            wait_until(page, "!document.querySelector('button.answer').disabled")
            if number == 2:
                shot("trial")
            if number % 3 == 0:
                page.keyboard.press("r" if number % 2 else "s")
            else:
                (real if number % 2 else synth).click()
            wait_until(page, f"!document.body.innerText.includes('Trial {number} of')", timeout=15000)
        shot("completion")
        code = page.inner_text("#completion-code")
        browser.close()
    return {"trials": number, "of": total, "code": code, "seconds": time.time() - t0,
            "mean_clip_s": sum(v["d"] for v in decoded) / len(decoded)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("url")
    ap.add_argument("--screenshots", type=Path, default=None)
    args = ap.parse_args()
    r = run(args.url, args.screenshots)
    print(f"completed {r['trials']} of {r['of']} trials in {r['seconds']:.0f} s "
          f"(clips {r['mean_clip_s']:.2f} s on average, each played to its end); completion code {r['code']}")
    return 0 if r["trials"] == r["of"] else 1


if __name__ == "__main__":
    sys.exit(main())
