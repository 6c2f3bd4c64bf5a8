"""``python -m synthesis experiment faces CORPUS --model NAME=MODEL ...``: what a viewer sees outside the mouth.

Every condition is drawn as the study bundle draws it (over the sentence's recorded frames, onto its own
reference face) and measured on the pixels, placed by the sentence's tracked landmarks:

- **cheek colour**: the mean CIE Lab colour of one disc per cheek, per frame. The left disc is centred at
  0.55 x ``jaw_01`` + 0.45 x ``outer_lip_left_corner`` moved up by 0.2 mouth widths, with a radius of 0.2
  mouth widths (the mouth width: the distance between the outer lip corners in that frame); the right
  one likewise from ``jaw_09`` and ``outer_lip_right_corner``. Against GT's render over the same frames:
  dE76 (the Euclidean distance in Lab; about 2.3 is just noticeable), median and 95th percentile over the
  frames and discs. A patch that GT has not is a cue to tell the conditions apart without watching the
  mouth.
- **flicker**: the mean frame-to-frame change (dE76) of that colour, and its ratio to GT's.
- **lip sharpness**: the variance of the Laplacian of the grey image over the outer lips' box, median
  over frames: a render is blurrier than its recording.

Besides the models: ``recording`` (the video itself), ``GT``, ``training mean`` and ``still face`` (the
reference alone on every frame, no motion at all: away from the head's own motion it should not move).
Writes ``faces.csv`` and ``faces.json`` in ``--out``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus, choose_sentences
from synthesis.media import atomic_path

DISC_MIX = 0.55  # of the jaw point; the rest is the lip corner
DISC_UP = 0.2  # mouth widths above that point
DISC_RADIUS = 0.2  # mouth widths
JND_DE76 = 2.3  # a just-noticeable colour difference


def cheek_discs(landmarks: np.ndarray, names: list[str]) -> np.ndarray:
    """(frames, 2 discs, 3): centre x, centre y, radius in px of the two cheek discs of tracked (frames, points, 2)."""
    ix = names.index
    width = np.linalg.norm(landmarks[:, ix("outer_lip_left_corner")] - landmarks[:, ix("outer_lip_right_corner")], axis=-1)
    discs = []
    for jaw, corner in (("jaw_01", "outer_lip_left_corner"), ("jaw_09", "outer_lip_right_corner")):
        c = DISC_MIX * landmarks[:, ix(jaw)] + (1 - DISC_MIX) * landmarks[:, ix(corner)]
        c = c - np.stack([np.zeros_like(width), DISC_UP * width], axis=-1)  # y grows downwards
        discs.append(np.concatenate([c, DISC_RADIUS * width[:, None]], axis=-1))
    return np.stack(discs, axis=1)


def disc_lab(frame: np.ndarray, disc: np.ndarray) -> np.ndarray:
    """Mean CIE Lab (L 0-100) of the pixels of an (h, w, 3) uint8 RGB frame inside a disc (x, y, r)."""
    import cv2

    x, y, r = disc
    h, w = frame.shape[:2]
    x0, x1 = max(int(np.floor(x - r)), 0), min(int(np.ceil(x + r)) + 1, w)
    y0, y1 = max(int(np.floor(y - r)), 0), min(int(np.ceil(y + r)) + 1, h)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
    if not inside.any():
        return np.full(3, np.nan)
    lab = cv2.cvtColor(frame[y0:y1, x0:x1].astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB)
    return lab[inside].mean(0)


def lip_sharpness(frame: np.ndarray, lips: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image over the box of the lip points (points, 2) px."""
    import cv2

    (x0, y0), (x1, y1) = np.floor(lips.min(0)).astype(int), np.ceil(lips.max(0)).astype(int) + 1
    grey = cv2.cvtColor(np.ascontiguousarray(frame[max(y0, 0):y1, max(x0, 0):x1]), cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def measure(frames, discs: np.ndarray, lips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cheek Lab (frames, 2, 3), lip sharpness (frames,)) of a sequence of frames."""
    labs, sharp = [], []
    for k, frame in enumerate(frames):
        labs.append([disc_lab(frame, d) for d in discs[k]])
        sharp.append(lip_sharpness(frame, lips[k]))
    return np.array(labs), np.array(sharp)


def summarise(labs: dict[str, list[np.ndarray]], sharp: dict[str, list[np.ndarray]]) -> list[dict]:
    """One row per condition: cheek dE76 against GT (median, p95), flicker (and / GT's), lip sharpness."""
    def flicker(name):
        return float(np.nanmean(np.concatenate([np.linalg.norm(np.diff(x, axis=0), axis=-1).ravel() for x in labs[name]])))

    gt_flicker = flicker("GT")
    rows = []
    for name in labs:
        de = np.concatenate([np.linalg.norm(a - g, axis=-1).ravel() for a, g in zip(labs[name], labs["GT"])])
        de = de[np.isfinite(de)]
        f = flicker(name)
        rows.append({"condition": name, "cheek_de76_median": float(np.median(de)), "cheek_de76_p95": float(np.percentile(de, 95)),
                     "flicker_de76": f, "flicker_vs_gt": f / gt_flicker,
                     "lip_sharpness_median": float(np.median(np.concatenate(sharp[name]))), "frames": int(len(de) // 2)})
    return rows


def experiment_faces(corpus: Corpus, models: dict, out: Path, *, sentences: int = 20, seed: int = 0) -> list[dict]:
    """Render every condition over ``sentences`` test sentences' recorded frames and measure them; see the module."""
    from tqdm import tqdm

    from synthesis.features.aam import AAM
    from synthesis.objective.evaluate import training_mean
    from synthesis.render import recorded_frames

    aam = AAM.load(corpus.aam_path)
    names = list(corpus.meta["landmark_names"])
    outer = [i for i, n in enumerate(names) if n.startswith("outer_lip_")]
    mean = training_mean(corpus).astype(np.float32)
    labs: dict[str, list] = {}
    sharp: dict[str, list] = {}
    for utt in tqdm(choose_sentences(corpus, sentences, seed), desc="faces", unit="sentence", file=sys.stderr):
        video, landmarks, reference = recorded_frames(corpus, utt)
        audio, rate = corpus.audio(utt)
        gt = corpus.visual(utt)[: len(video)]
        params = {"GT": gt, **{n: np.asarray(m.predict(audio, rate), np.float32)[: len(video)] for n, m in models.items()},
                  "training mean": np.repeat(mean[None], len(gt), 0),
                  "still face": np.repeat(aam.rest_params_[None], len(gt), 0).astype(np.float32)}
        discs, lips = cheek_discs(landmarks, names), landmarks[:, outer]
        streams = {"recording": video}
        streams.update({n: aam.render_many(p, frames=video, landmarks=landmarks, reference=reference) for n, p in params.items()})
        for name, frames in streams.items():
            lab, s = measure(frames, discs, lips)
            labs.setdefault(name, []).append(lab)
            sharp.setdefault(name, []).append(s)
    rows = summarise(labs, sharp)
    out.mkdir(parents=True, exist_ok=True)
    import pandas as pd

    with atomic_path(out / "faces.csv") as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)
    (out / "faces.json").write_text(json.dumps({"corpus": str(corpus.root), "sentences": sentences, "seed": seed,
                                                "aam_hash": aam.hash, "rows": rows}, indent=1))
    return rows


def cmd_faces(args) -> int:
    from synthesis.models import load_models_for, parse_named_models

    corpus = Corpus(args.corpus)
    models = load_models_for(corpus.aam_path, parse_named_models(args.model or []),
                             taken=("GT", "recording", "training mean", "still face"))
    out = Path(args.out or corpus.root / "experiments" / "faces")
    rows = experiment_faces(corpus, models, out, sentences=args.sentences, seed=args.seed)
    print(f"{'condition':>14} {'cheek dE76 median':>18} {'p95':>6} {'flicker':>8} {'/ GT':>6} {'lip sharpness':>14}")
    for r in rows:
        print(f"{r['condition']:>14} {r['cheek_de76_median']:18.2f} {r['cheek_de76_p95']:6.2f} {r['flicker_de76']:8.2f} "
              f"{r['flicker_vs_gt']:6.2f} {r['lip_sharpness_median']:14.1f}")
    print(f"cheek colour against GT's render over the same frames (just noticeable: about {JND_DE76}); {out / 'faces.csv'}")
    return 0
