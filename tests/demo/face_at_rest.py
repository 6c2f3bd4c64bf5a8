"""The figures of the "face at rest" issue, on any corpus with features and its models.

    python tests/demo/face_at_rest.py CORPUS [NAME=MODEL ...] [--render]

Prints, in mouth widths (the lip opening of :func:`synthesis.corpus.lip_opening`):
1. the canvas face at rest (``AAM.shape(rest_params_)``), the median of the training sentences' references at
   rest, and an open mouth (the median over the test sentences of each one's 90th percentile);
2. per model, the median (and 95th percentile) distance of the predicted lip opening from rest on the test
   sentences' own frames at rest, 4 s of digital silence, noise at -60 dBFS, white noise at -20 dBFS and a
   chord (220, 277, 330 Hz);
3. with ``--render``: ``render`` of the first test sentence's ``visual.npy`` without ``--over``, PSNR against
   the corpus video over the sentence's rest frames and over the whole frame.
Not a test: a page of code on the project's API, run from the repository root.
"""
from __future__ import annotations

import sys

import numpy as np

from synthesis.corpus import Corpus, lip_opening, rest_frames
from synthesis.features.aam import AAM, Reference, psnr
from synthesis.media import read_video_frames
from synthesis.models import load_model

RATE = 16_000


def opening(aam, y, names, reference=None):
    return lip_opening(aam.shape(np.asarray(y, np.float32), reference).reshape(len(y), -1, 2), names)


def sounds():
    n, t = 4 * RATE, np.arange(4 * RATE) / RATE
    rng = np.random.default_rng(0)
    return {"digital silence": np.zeros(n), "noise -60 dBFS": rng.standard_normal(n) * 10 ** (-60 / 20),
            "white noise -20 dBFS": rng.standard_normal(n) * 10 ** (-20 / 20),
            "chord 220/277/330 Hz": sum(0.2 * np.sin(2 * np.pi * f * t) for f in (220, 277, 330))}


def main(argv):
    corpus = Corpus(argv[0])
    names = corpus.meta["landmark_names"]
    aam = AAM.load(corpus.aam_path)
    rest = aam.rest_params_[None]
    at_rest = opening(aam, rest, names)[0]
    refs = [opening(aam, rest, names, Reference.load(corpus.path(u, "reference.npz")))[0] for u in corpus.ids("train")]
    test = corpus.ids("test")
    p90 = [np.percentile(opening(aam, corpus.visual(u), names, Reference.load(corpus.path(u, "reference.npz"))), 90)
           for u in test]
    print(f"{corpus.root}: AAM format {aam.format_}, hash {aam.hash}")
    print(f"| canvas face at rest | training references at rest (median of {len(refs)}) | open mouth (median p90) |")
    print(f"| {at_rest:.3f} | {np.median(refs):.3f} | {np.median(p90):.3f} |")

    models = [a.split("=", 1) for a in argv[1:] if "=" in a]
    if models:
        print("\nmedian (p95) distance of the lip opening from rest, mouth widths")
        print("| sound | " + " | ".join(n for n, _ in models) + " |")
        loaded = {n: load_model(p) for n, p in models}
        rows = {"the test sentences' own frames at rest": []}
        for name, model in loaded.items():
            d = []
            for u in test:
                audio, rate = corpus.audio(u)
                y = model.predict(audio, rate)
                k = rest_frames(corpus.phones(u), len(y), corpus.fps)
                d.append(np.abs(opening(aam, y[k], names) - at_rest))
            rows["the test sentences' own frames at rest"].append(np.concatenate(d))
        for label, x in sounds().items():
            rows[label] = [np.abs(opening(aam, m.predict(x.astype(np.float32), RATE), names) - at_rest)
                           for m in loaded.values()]
        for label, ds in rows.items():
            print(f"| {label} | " + " | ".join(f"{np.median(d):.3f} ({np.percentile(d, 95):.3f})" for d in ds) + " |")

    if "--render" in argv:
        u = test[0]
        frames = aam.render_many(corpus.visual(u))
        video = read_video_frames(corpus.path(u, "video.mp4"))
        k = rest_frames(corpus.phones(u), len(video), corpus.fps)
        drawn = np.stack([f for f, _ in zip(frames, range(len(video)))])
        n = min(len(drawn), len(video))
        print(f"\nrender of {u}'s visual.npy without --over: PSNR over its {int(k[:n].sum())} rest frames "
              f"{np.mean([psnr(drawn[i], video[i]) for i in np.flatnonzero(k[:n])]):.1f} dB, over all {n} frames "
              f"{np.mean([psnr(drawn[i], video[i]) for i in range(n)]):.1f} dB")
        import PIL.Image

        out = f"/tmp/{corpus.root.name}-render-first-frame.png"
        PIL.Image.fromarray(np.concatenate([drawn[0], video[0]], axis=1)).save(out)
        print(f"first frame (rendered | recorded): {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
