"""The live page on a real talker, looked at: screenshots at desktop and phone size while a GRID sentence
plays into the fake microphone, a short screen recording (WebM) of the page, and a strip of its frames.

    python tests/grid/live_page.py CORPUS MODEL OUT

CORPUS: an imported corpus (GRID s1); MODEL: a SW-DNN of it. OUT gets live-grid-desktop.png,
live-grid-phone.png, live-grid.mp4 (the face on the desktop page for 5 s, from Chromium's own screencast,
at 25 fps) and live-grid-strip.jpg (every third frame of it from the start of speech, 30 frames at half
size: blinks
and head motion from the rest loop, the mouth from the voice).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from chromium import PHONE  # noqa: E402
from live_helpers import live_page_with_sound  # noqa: E402


def main(corpus_dir: str, model: str, out: str) -> None:
    import base64

    import cv2

    from synthesis.corpus import Corpus
    from synthesis.media import mono, write_mp4, write_wav

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    corpus = Corpus(corpus_dir)
    tmp = Path(tempfile.mkdtemp())
    x, rate = corpus.audio(corpus.ids("test")[0])
    pause = np.zeros(rate, np.float32)
    wav = tmp / "speech.wav"
    write_wav(wav, np.concatenate([pause, mono(x), pause]), rate)
    with live_page_with_sound(corpus_dir, model, wav) as (browser, page, base, banner, face):
        print(banner.strip())
        box = page.locator("#live-face").bounding_box()
        cast, shots = page.context.new_cdp_session(page), []

        def frame(event):
            shots.append((event["metadata"]["timestamp"], event["data"]))
            cast.send("Page.screencastFrameAck", {"sessionId": event["sessionId"]})

        cast.on("Page.screencastFrame", frame)
        cast.send("Page.startScreencast", {"format": "png", "everyNthFrame": 1})
        cast_start = time.time()  # the screencast stamps frames on a clock of its own
        page.click("#live-start")
        page.wait_for_function("window.liveLog.length > 0", timeout=60000)
        start = time.time()
        page.wait_for_function("window.liveLog.some(f => f.mouth > %f)" % (
            float(page.get_attribute("#live-face", "data-mouth")) + 2), timeout=60000)
        page.screenshot(path=str(out / "live-grid-desktop.png"))
        page.wait_for_timeout(5000 - 1000 * (time.time() - start))
        cast.send("Page.stopScreencast")
        phone = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True).new_page()
        phone.goto(base + "/")
        phone.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
        phone.click("#live-start")
        phone.wait_for_function("window.liveLog.length > 10", timeout=60000)
        phone.screenshot(path=str(out / "live-grid-phone.png"), full_page=True)
    # the screencast's frames, held to a steady 25 fps from the start of speech, cropped to the canvas
    x0, y0, w, h = (int(round(v)) for v in (box["x"], box["y"], box["width"], box["height"]))
    times = np.array([t for t, _ in shots])
    decoded = [cv2.imdecode(np.frombuffer(base64.b64decode(d), np.uint8), cv2.IMREAD_COLOR) for _, d in shots]
    ticks = np.arange(times[0] + start - cast_start, times[-1], 1 / 25)
    video = [cv2.cvtColor(decoded[max(0, int(np.searchsorted(times, t, "right")) - 1)][y0:y0 + h - h % 2, x0:x0 + w - w % 2],
                          cv2.COLOR_BGR2RGB) for t in ticks]
    write_mp4(out / "live-grid.mp4", video, fps=25)
    crops = [cv2.resize(f[h // 10:, w // 6: w - w // 6], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
             for f in video[:90:3]]
    strip = np.concatenate([np.concatenate(crops[i:i + 10], axis=1) for i in range(0, len(crops) - 9, 10)], axis=0)
    cv2.imwrite(str(out / "live-grid-strip.jpg"), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
    print(f"rest loop: {face['loop']['about']}; canvas {box['width']:.0f} x {box['height']:.0f} px on the page "
          f"({box['width'] / box['height']:.3f}; the recording {face['canvas'][0] / face['canvas'][1]:.3f}); "
          f"{len(shots)} screencast frames in {times[-1] - times[0]:.1f} s; written to {out}")


if __name__ == "__main__":
    main(*sys.argv[1:4])
