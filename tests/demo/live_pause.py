"""The live page's face in a pause and in speech, looked at: a recording played into the fake microphone
between 1.5 s pauses, the page's face captured every 100 ms with the mouth it drew.

    python tests/demo/live_pause.py CORPUS MODEL SOUND OUT [START:END]

SOUND: any recording (a GRID clip, say). OUT gets live-speech.png (the widest mouth), live-closed.png (the
narrowest mouth within START to END s of the recording, its words, by default between its first and last
loud frame: a /b p m/ where the model has it),
live-pause.png (the middle of the pause after the speech) and live-pause.json (the page's own log: per
frame its mouth, px, and latency). Not a test: a page of code on the project's API, run from the repository root.
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from live_helpers import live_page_with_sound  # noqa: E402

PAUSE_S = 1.5


def main(corpus_dir: str, model: str, sound: str, out: str, span: str | None = None) -> None:
    from synthesis.media import mono, read_audio, write_wav

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    x, rate = read_audio(sound)
    pause = np.zeros(int(PAUSE_S * rate), np.float32)
    wav = Path(tempfile.mkdtemp()) / "speech.wav"
    write_wav(wav, np.concatenate([pause, mono(x).astype(np.float32), pause]), rate)
    period = 2 * PAUSE_S + len(x) / rate
    with live_page_with_sound(corpus_dir, model, wav) as (_, page, _, banner, _):
        print(banner.strip())
        face_box = page.locator("#live-face")
        page.click("#live-start")
        page.wait_for_function("window.liveLog.length > 0", timeout=60000)
        shots = []
        for _ in range(int(2 * period * 10)):  # two loops of the file, a capture every 100 ms
            page.wait_for_timeout(100)
            last = page.evaluate("window.liveLog.length ? window.liveLog[window.liveLog.length - 1] : null")
            shots.append((last, face_box.screenshot()))
        log = page.evaluate("window.liveLog")
    # the page's frames know their time in the looped file: the pause is where the file is silent
    rest = float(np.median([f["mouth"] for f in log[:5]]))
    timed = [(f, png) for f, png in shots if f is not None]
    in_file = lambda f: f["time_s"] % period  # noqa: E731
    pause_mid = PAUSE_S + len(x) / rate + PAUSE_S / 2
    speech = max(timed, key=lambda s: s[0]["mouth"])
    quiet = min(timed, key=lambda s: abs(in_file(s[0]) - pause_mid))
    loud = [in_file(f) - PAUSE_S for f in log if f.get("level_db", -120) > -45]
    start, end = map(float, span.split(":")) if span else (min(loud, default=0) + 0.1, max(loud, default=0) - 0.1)
    inside = [s for s in timed if start <= in_file(s[0]) - PAUSE_S <= end]
    closed = min(inside, key=lambda s: s[0]["mouth"]) if inside else None
    if closed is not None:
        (out / "live-closed.png").write_bytes(closed[1])
        print(f"narrowest mouth in the speech {closed[0]['mouth']:.1f} px at {in_file(closed[0]) - PAUSE_S:.2f} s of "
              f"the recording")
    print(f"widest mouth at {in_file(speech[0]) - PAUSE_S:.2f} s of the recording")
    latency = np.array([f["latency_ms"] for f in log])
    print(f"latency p50 {np.percentile(latency, 50):.0f} ms, p95 {np.percentile(latency, 95):.0f} ms")
    (out / "live-speech.png").write_bytes(speech[1])
    (out / "live-pause.png").write_bytes(quiet[1])
    (out / "live-pause.json").write_text(json.dumps(log))
    pauses = [f["mouth"] for f in log if in_file(f) > PAUSE_S + len(x) / rate + 0.2 or in_file(f) < PAUSE_S - 0.2]
    print(f"mouth, px: at the start {rest:.1f}; widest {speech[0]['mouth']:.1f} at {in_file(speech[0]):.2f} s; "
          f"in the pauses median {np.median(pauses):.1f}, max {np.max(pauses):.1f} over {len(pauses)} frames; "
          f"pause shot at {in_file(quiet[0]):.2f} s of the file; written to {out}")


if __name__ == "__main__":
    main(*sys.argv[1:6])
