"""``python -m synthesis bench render CORPUS [--frames N]``: how fast clips are drawn and encoded.

Two figures, each in frames per second of wall time:

- ``render`` as a user runs it: ``python -m synthesis render`` of an N-frame parameter file (the test
  sentences' ground truth, repeated) with its sound, over the canvas frame, timed as a whole process
  (start-up, loading the AAM, drawing, H.264/AAC encoding, writing);
- over recorded frames, as ``bundle`` draws every clip: each test sentence's ground truth over its own
  frames onto its reference, in this process (:func:`synthesis.render.render_clip`).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus
from synthesis.features.aam import AAM
from synthesis.media import frame_count, write_wav
from synthesis.render import recorded_frames, render_clip


def bench(corpus: Corpus, *, frames: int = 4000, sentences: int = 10) -> dict:
    """``render_fps`` (the whole ``render`` process of ``frames`` frames) and ``over_recorded_fps``."""
    utts = corpus.ids("test") or corpus.ids()
    params = np.concatenate([corpus.visual(u) for u in utts])
    params = params[np.arange(frames) % len(params)]
    audio = np.concatenate([np.asarray(corpus.audio(u)[0], np.float32).reshape(-1) for u in utts])
    rate = corpus.audio_rate
    n_audio = int(round(frames / corpus.fps * rate))
    audio = audio[np.arange(n_audio) % len(audio)]
    assert frame_count(n_audio / rate, corpus.fps) in (frames - 1, frames, frames + 1)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        np.save(tmp / "params.npy", params)
        write_wav(tmp / "audio.wav", audio, rate)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "synthesis", "render", str(corpus.root), str(tmp / "params.npy"),
                        "--audio", str(tmp / "audio.wav"), "--out", str(tmp / "out.mp4")], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        render_s = time.perf_counter() - t

        aam = AAM.load(corpus.aam_path)
        drawn, over_s = 0, 0.0
        for i, u in enumerate(utts[:sentences]):
            video, landmarks, reference = recorded_frames(corpus, u)
            a, r = corpus.audio(u)
            t = time.perf_counter()
            drawn += render_clip(aam, corpus.visual(u), a, r, tmp / f"{i}.mp4", fps=corpus.fps, frames=video,
                                 landmarks=landmarks, reference=reference)
            over_s += time.perf_counter() - t
    return {"frames": frames, "render_s": render_s, "render_fps": frames / render_s,
            "over_recorded_frames": drawn, "over_recorded_fps": drawn / over_s, "sentences": min(sentences, len(utts)),
            "frame_size": list(aam.frame_size), "load_average": load}


def cmd_bench(args) -> int:
    corpus = Corpus(args.corpus)
    r = bench(corpus, frames=args.frames)
    h, w = r["frame_size"]
    print(f"{corpus.root}: {w} x {h} frames at {corpus.fps} fps (load average {r['load_average']:.1f} on "
          f"{os.cpu_count()} CPUs before the run)")
    print(f"  `synthesis render` of {r['frames']} frames over the canvas, process start included: "
          f"{r['render_fps']:.0f} frames/s ({r['render_s']:.1f} s)")
    print(f"  {r['sentences']} test sentences' GT over their own recorded frames (as bundle draws them): "
          f"{r['over_recorded_fps']:.0f} frames/s ({r['over_recorded_frames']} frames)")
    return 0
