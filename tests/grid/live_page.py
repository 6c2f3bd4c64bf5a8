"""The live page on a real talker, looked at: screenshots at desktop and phone size while a GRID sentence
plays into the fake microphone, a short screen recording (WebM) of the page, and a strip of its frames.

    python tests/grid/live_page.py CORPUS MODEL OUT

CORPUS: an imported corpus (GRID s1); MODEL: a SW-DNN of it. OUT gets live-grid-desktop.png,
live-grid-phone.png, live-grid.webm and live-grid-strip.png (every third frame of the recording's
last 3.6 s, cropped to the face: blinks and head motion from the rest loop, the mouth from the voice).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from chromium import DESKTOP, FAKE_MEDIA, PHONE, launch  # noqa: E402
from net import free_port  # noqa: E402


def main(corpus_dir: str, model: str, out: str) -> None:
    import av
    import cv2
    from playwright.sync_api import sync_playwright

    from synthesis.corpus import Corpus
    from synthesis.media import mono, write_wav

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    corpus = Corpus(corpus_dir)
    tmp = Path(tempfile.mkdtemp())
    x, rate = corpus.audio(corpus.ids("test")[0])
    pause = np.zeros(rate, np.float32)
    wav = tmp / "speech.wav"
    write_wav(wav, np.concatenate([pause, mono(x), pause]), rate)
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "synthesis", "live", corpus_dir, model, "--bind",
                             f"127.0.0.1:{port}"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}"
    try:
        print(proc.stdout.readline().strip())
        for _ in range(600):
            try:
                face = json.load(urllib.request.urlopen(base + "/face.json", timeout=1))
                break
            except OSError:
                time.sleep(0.1)
        with sync_playwright() as p:
            browser = launch(p, *FAKE_MEDIA, f"--use-file-for-fake-audio-capture={wav}")
            context = browser.new_context(viewport=DESKTOP, record_video_dir=str(tmp), record_video_size=DESKTOP)
            page = context.new_page()
            page.goto(base + "/")
            page.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
            page.click("#live-start")
            page.wait_for_function("window.liveLog.length > 0", timeout=60000)
            page.wait_for_function("window.liveLog.some(f => f.mouth > %f)" % (
                float(page.get_attribute("#live-face", "data-mouth")) + 2), timeout=60000)
            page.screenshot(path=str(out / "live-grid-desktop.png"))
            box = page.locator("#live-face").bounding_box()
            page.wait_for_timeout(4000)
            video = page.video.path()
            context.close()
            shutil.copy(video, out / "live-grid.webm")
            phone = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True).new_page()
            phone.goto(base + "/")
            phone.wait_for_function("!document.getElementById('live-start').disabled", timeout=60000)
            phone.click("#live-start")
            phone.wait_for_function("window.liveLog.length > 10", timeout=60000)
            phone.screenshot(path=str(out / "live-grid-phone.png"), full_page=True)
            browser.close()
    finally:
        proc.terminate()
        proc.wait(30)
    frames = [f.to_ndarray(format="rgb24") for f in av.open(str(out / "live-grid.webm")).decode(video=0)]
    x0, y0, w, h = (int(round(v)) for v in (box["x"], box["y"], box["width"], box["height"]))
    crops = [f[y0 + h // 8: y0 + h, x0 + w // 5: x0 + w - w // 5] for f in frames[-90::3]]
    strip = np.concatenate([np.concatenate(crops[i:i + 10], axis=1) for i in range(0, 30, 10)], axis=0)
    cv2.imwrite(str(out / "live-grid-strip.png"), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
    print(f"rest loop: {face['loop']['about']}; canvas {box['width']:.0f} x {box['height']:.0f} px on the page "
          f"({box['width'] / box['height']:.3f}; the recording {face['canvas'][0] / face['canvas'][1]:.3f}); "
          f"{len(frames)} recorded frames; written to {out}")


if __name__ == "__main__":
    main(*sys.argv[1:4])
