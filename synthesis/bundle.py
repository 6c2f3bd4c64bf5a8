"""Study bundles for the perceptual test: GT and one clip per model for N test sentences, in a zip.

The bundle format is the contract with the site (``evaluation``), see DESIGN.md: ``manifest.json`` and
the MP4 clips it names, nothing else. All conditions, GT included, go through the same AAM renderer and
encoder, as in the paper, over the same recorded frames of the sentence (its head pose, eyes and
blinks), so that only the lower face's motion differs between them.
"""
from __future__ import annotations

import json
import multiprocessing
import os
import random
import tempfile
import zipfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus
from synthesis.media import atomic_path

REAL_CONDITION = "GT"
BUNDLE_FORMAT = 1


def choose_sentences(corpus: Corpus, n: int, seed: int) -> list[str]:
    """``n`` test utterances drawn at random with ``seed`` (all of them when the split is smaller), in split order."""
    test = corpus.ids("test")
    if not test:
        raise ValueError(f"{corpus.root}: the test split is empty")
    if n < 1:
        raise ValueError(f"--sentences={n} must be at least 1")
    chosen = set(random.Random(seed).sample(test, min(n, len(test))))
    return [u for u in test if u in chosen]


_AAM = None


def _init_worker(aam_path: str) -> None:
    global _AAM
    from synthesis.features.aam import AAM

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _AAM = AAM.load(aam_path)


def _render_job(job: tuple[str, str, str, str]) -> str:
    """(params .npy, corpus root, utterance, out .mp4) -> out; runs in a worker holding the AAM.

    Every condition of a sentence is drawn over that sentence's recorded frames at their head poses."""
    from synthesis.render import recorded_frames, render_clip

    params_path, root, utt, out_path = job
    corpus = Corpus(root)
    audio, rate = corpus.audio(utt)
    frames, landmarks = recorded_frames(corpus, utt)
    render_clip(_AAM, np.load(params_path), audio, rate, out_path, fps=corpus.fps, frames=frames, landmarks=landmarks)
    return out_path


def make_bundle(corpus: Corpus, named_models: list[tuple[str | None, str]], out: Path, *,
                sentences: int = 20, seed: int = 0, workers: int | None = None, force: bool = False) -> dict:
    """Predict, render and zip. Returns the manifest. Nothing is left at ``out`` if anything fails."""
    from tqdm import tqdm

    from synthesis.models import load_models_for

    out = Path(out)
    if out.exists() and not force:
        raise ValueError(f"{out}: already exists (use --force to replace it)")
    models = load_models_for(corpus.aam_path, named_models, taken=(REAL_CONDITION,))
    conditions = [REAL_CONDITION, *models]
    utts = choose_sentences(corpus, sentences, seed)
    ids = {u: f"test-{i:03d}" for i, u in enumerate(utts, 1)}

    with tempfile.TemporaryDirectory(prefix=".bundle-", dir=out.parent if out.parent.exists() else None) as tmp:
        tmp = Path(tmp)
        (tmp / "clips").mkdir()
        jobs = []
        for utt in tqdm(utts, desc="predict", unit="sentence"):
            audio, rate = corpus.audio(utt)
            params = {REAL_CONDITION: corpus.visual(utt)}
            for name, model in models.items():
                params[name] = model.predict(audio, rate)
            for name, p in params.items():
                p_path = tmp / f"{ids[utt]}-{name}.npy"
                np.save(p_path, np.asarray(p, dtype=np.float32))
                jobs.append((str(p_path), str(corpus.root), utt, str(tmp / "clips" / f"{ids[utt]}-{name}.mp4")))
        workers = workers or min(len(jobs), os.cpu_count() or 1)
        # spawn, not fork: the parent has run torch and OpenCV threads, and a forked child can deadlock
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_worker, initargs=(str(corpus.aam_path),)) as pool:
            for _ in tqdm(pool.map(_render_job, jobs), total=len(jobs), desc="render", unit="clip"):
                pass
        manifest = {
            "format": BUNDLE_FORMAT,
            "name": f"{corpus.name}, test sentences",
            "conditions": conditions,
            "real_condition": REAL_CONDITION,
            "sentences": [{"id": ids[u], "text": corpus.text(u),
                           "clips": {c: f"clips/{ids[u]}-{c}.mp4" for c in conditions}} for u in utts],
        }
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as part:
            with zipfile.ZipFile(part, "w") as z:
                z.writestr("manifest.json", json.dumps(manifest, indent=2))
                for s in manifest["sentences"]:
                    for path in s["clips"].values():
                        z.write(tmp / path, path, compress_type=zipfile.ZIP_STORED)  # MP4 does not deflate
    return manifest


def cmd_bundle(args) -> int:
    from synthesis.models import parse_named_models

    manifest = make_bundle(Corpus(args.corpus), parse_named_models(args.model), Path(args.out),
                           sentences=args.sentences, seed=args.seed, workers=args.workers, force=args.force)
    n = len(manifest["sentences"])
    print(f"{args.out}: {n} sentences x {len(manifest['conditions'])} conditions "
          f"({', '.join(manifest['conditions'])}) = {n * len(manifest['conditions'])} clips")
    return 0
