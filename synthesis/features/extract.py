"""``python -m synthesis features CORPUS``: MFCCs and AAM parameters per utterance, the AAM at the root.

Writes, for every utterance of the corpus, ``mfcc.npy`` ((n_mfcc_frames(duration), 40) float32 at
100 Hz: all 40 cepstra of the default :class:`~synthesis.features.mfcc.FrontEnd`) and ``visual.npy``
((frame_count(duration, fps), n_params) float32: the AAM parameters of each video frame, the speech
motion from the utterance's own reference face) with that reference, ``reference.npz`` (its mean shape
and shape-free texture over the frames at rest: :func:`synthesis.corpus.rest_frames`), and ``aam.npz``
at the root, built from the training split only. ``features.json`` at the root records the
AAM hash and front-end settings the per-utterance files were made with: a second run skips what is
done (every file is written atomically, so an interrupted run resumes), and a rebuilt AAM or changed
front end redoes every file.

``python -m synthesis bench features``: MFCC, AAM-encode and render-and-encode speeds.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from synthesis.features.aam import AAM, AAMConfig, FORMAT as AAM_FORMAT, Reference
from synthesis.features.mfcc import FrontEnd, mfcc
from synthesis.corpus import Corpus, rest_frames
from synthesis.media import atomic_path, frame_count, read_video_frames
from synthesis.workers import stop_on_sigterm, worker_results

MANIFEST = "features.json"


class FeaturesError(ValueError):
    """A corpus whose features cannot be made; the message names the file and the reason."""


def corpus_frontend(corpus: Corpus) -> FrontEnd:
    """The MFCC front end the corpus's ``mfcc.npy`` files were made with: ``features.json``'s
    ``frontend`` (written by :func:`extract_features`), the default when unrecorded."""
    path = corpus.root / MANIFEST
    fe = json.loads(path.read_text()).get("frontend") if path.is_file() else None
    return FrontEnd.from_dict(fe) if fe else FrontEnd()


def refuse_broken_corpus(root: Path) -> None:
    """Raise :class:`FeaturesError` with ``corpus check``'s messages if the corpus breaks the format."""
    from synthesis.corpus.check import check_corpus

    problems, _ = check_corpus(root, progress=sys.stderr.isatty())
    if problems:
        shown = "\n  ".join(str(p) for p in problems[:20])
        more = f"\n  ... and {len(problems) - 20} more" if len(problems) > 20 else ""
        raise FeaturesError(f"{root}: `corpus check` finds {len(problems)} problem{'s' * (len(problems) != 1)}; "
                            f"fix {'them' if len(problems) > 1 else 'it'} first:\n  {shown}{more}")


def fit_aam(corpus: Corpus, config: AAMConfig = AAMConfig(), *, progress: bool = True) -> AAM:
    """Build the AAM of the speech motion from the training split's frames and landmarks (all landmarks;
    ``config.max_frames`` frames, and every frame at rest for the sentences' references)."""
    from tqdm import tqdm

    train = corpus.ids("train")
    if not train:
        raise FeaturesError(f"{corpus.root}: the training split is empty")
    landmarks = [corpus.landmarks(utt) for utt in train]
    lengths = [len(lm) for lm in landmarks]
    rest = np.concatenate([rest_frames(corpus.phones(utt), n, corpus.fps) for utt, n in zip(train, lengths)])
    sentences = np.repeat(np.arange(len(train)), lengths)

    def frames():
        for utt, n in zip(train, lengths):
            video = read_video_frames(corpus.path(utt, "video.mp4"))
            # video and landmarks agree within one frame (corpus check): use the landmarks' count
            for k in range(n):
                yield video[min(k, len(video) - 1)]

    with tqdm(total=sum(lengths), unit="frame", desc="AAM from the training split", disable=not progress,
              file=sys.stderr) as bar:
        aam = AAM(config).fit(frames(), np.concatenate(landmarks), sentences=sentences, rest=rest, progress=bar.update)
    return aam


def utterance_reference(aam: AAM, phones, video: np.ndarray, landmarks: np.ndarray, fps: float) -> Reference:
    """The utterance's reference face, from its frames at rest (:func:`synthesis.corpus.rest_frames`)."""
    rest = rest_frames(phones, len(landmarks), fps)
    return aam.reference_of(video[rest], landmarks[rest])


def utterance_features(corpus: Corpus, utt: str, aam: AAM,
                       frontend: FrontEnd) -> tuple[np.ndarray, np.ndarray, Reference | None]:
    """(mfcc (n_mfcc_frames, n_ceps), visual (frame_count(duration, fps), n_params), reference) of one
    utterance, float32; the reference is None for an AAM of whole faces (format 3 and before).

    Video and landmarks may differ from the audio's frame count by one frame (corpus check allows it):
    the last frame is repeated or dropped so ``visual`` has exactly the count the models are held to.
    """
    audio, rate = corpus.audio(utt)
    ceps = mfcc(audio, rate, frontend=frontend)
    n = frame_count(len(audio) / rate, corpus.fps)
    video = read_video_frames(corpus.path(utt, "video.mp4"))
    lms = corpus.landmarks(utt)
    m = min(len(video), len(lms))
    video, lms = video[:m], lms[:m]
    reference = utterance_reference(aam, corpus.phones(utt), video, lms, corpus.fps) if aam.models_motion else None
    visual = aam.encode_many(video, lms, reference)
    visual = visual[np.minimum(np.arange(n), m - 1)]
    return ceps, visual.astype(np.float32), reference


def _save(path: Path, array: np.ndarray) -> None:
    with atomic_path(path, suffix=".npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, array)


_WORKER: dict = {}


def _init_worker(root: str, aam_path: str, frontend: dict) -> None:
    _WORKER.update(corpus=Corpus(root), aam=AAM.load(aam_path), frontend=FrontEnd.from_dict(frontend))


def _one(utt: str) -> str:
    c = _WORKER["corpus"]
    ceps, visual, reference = utterance_features(c, utt, _WORKER["aam"], _WORKER["frontend"])
    _save(c.path(utt, "mfcc.npy"), ceps)
    if reference is not None:  # before visual.npy, which a resumed run takes as the sign that both are done
        reference.save(c.path(utt, "reference.npz"))
    _save(c.path(utt, "visual.npy"), visual)
    return utt


def extract_features(root, *, workers: int | None = None, force: bool = False, progress: bool = True,
                     check: bool = True, config: AAMConfig = AAMConfig()) -> AAM:
    """Make (or finish) the features of a corpus; returns its AAM. See the module docstring."""
    from tqdm import tqdm

    root = Path(root)
    if check:
        refuse_broken_corpus(root)
    corpus = Corpus(root)
    frontend = FrontEnd()
    aam = AAM.load(corpus.aam_path) if corpus.aam_path.is_file() and not force else None
    if aam is not None and aam.format_ == 4:
        # an AAM whose canvas rests half open: derived data, rebuilt (and with it every feature and model)
        print(f"{corpus.aam_path}: format {aam.format_}, its canvas face the frame nearest the mean shape (a half-open "
              f"mouth); rebuilding it as format {AAM_FORMAT}, whose canvas rests with the talker's references, and "
              "with it every utterance's features (models trained for the old one must be retrained)", file=sys.stderr)
        aam = None
    if aam is not None:
        print(f"{corpus.aam_path}: kept ({aam.summary()}); --force rebuilds it"
              + ("" if aam.models_motion else f" as a model of the speech motion from each sentence's reference "
                                              f"(this one, format {aam.format_}, models whole faces)"), file=sys.stderr)
    else:
        t0 = time.time()
        aam = fit_aam(corpus, config, progress=progress)
        aam.save(corpus.aam_path)
        print(f"{corpus.aam_path}: {aam.summary()}; built in {time.time() - t0:.0f} s", file=sys.stderr)
        if corpus.ids("test"):
            print(format_report(reconstruction_report(corpus, aam)), file=sys.stderr)

    manifest = {"aam_hash": aam.hash, "frontend": frontend.to_dict(), "mfcc_rate_hz": frontend.frame_rate,
                "visual_fps": corpus.fps, "n_params": aam.n_params}
    mpath = root / MANIFEST
    old = json.loads(mpath.read_text()) if mpath.is_file() else None
    fresh = old == manifest and not force
    with atomic_path(mpath) as tmp:
        Path(tmp).write_text(json.dumps(manifest, indent=1))
    utts = corpus.ids()
    todo = [u for u in utts if not (fresh and corpus.path(u, "mfcc.npy").is_file() and corpus.path(u, "visual.npy").is_file())]
    workers = max(1, min(workers or min(os.cpu_count() or 1, 4), len(todo) or 1))
    bar = tqdm(total=len(utts), initial=len(utts) - len(todo), unit="utt", desc="features", disable=not progress,
               file=sys.stderr)
    try:
        with worker_results(_one, todo, workers=workers, initializer=_init_worker,
                            initargs=(str(root), str(corpus.aam_path), frontend.to_dict())) as results:
            for _ in results:
                bar.update(1)
    finally:
        bar.close()
    print(f"{root}: mfcc.npy, visual.npy and reference.npz for {len(utts)} utterances ({len(utts) - len(todo)} were done)",
          file=sys.stderr)
    return aam


def cmd_features(args) -> int:
    stop_on_sigterm()
    if args.report:
        corpus = Corpus(args.corpus)
        aam = AAM.load(corpus.aam_path)
        print(f"{corpus.aam_path}: {aam.summary()}")
        print(format_report(reconstruction_report(corpus, aam)))
        return 0
    extract_features(args.corpus, workers=args.workers, force=args.force, progress=True)
    return 0


# ------------------------------------------------------------------------------------------- evaluation
def reconstruction_report(corpus: Corpus, aam: AAM, *, split: str = "test", max_frames: int = 600) -> dict:
    """PSNR of ``render(encode(frame))`` inside the face mesh and landmark RMSE on ``split`` frames, each
    frame against its own sentence's reference.

    Frames are taken evenly from the split's utterances, at most ``max_frames``.
    """
    from synthesis.features.aam import psnr

    utts = corpus.ids(split)
    if not utts:
        raise FeaturesError(f"{corpus.root}: the {split} split is empty")
    per_utt = max(1, max_frames // len(utts))
    psnrs, rmses = [], []
    for utt in utts:
        video = read_video_frames(corpus.path(utt, "video.mp4"))
        lms = corpus.landmarks(utt)
        m = min(len(video), len(lms))
        video, lms = video[:m], lms[:m]
        reference = utterance_reference(aam, corpus.phones(utt), video, lms, corpus.fps) if aam.models_motion else None
        for k in np.unique(np.linspace(0, m - 1, min(m, per_utt)).round().astype(int)):
            image, shape = aam.reconstruct(video[k], lms[k], reference)
            psnrs.append(psnr(image, video[k], aam.mesh_mask(lms[k])))
            rmses.append(float(np.sqrt(((shape - lms[k]) ** 2).sum(1).mean())))
    psnrs, rmses = np.array(psnrs), np.array(rmses)
    return {"split": split, "frames": len(psnrs), "psnr_db_mean": float(psnrs.mean()),
            "psnr_db_min": float(psnrs.min()), "psnr_db_p5": float(np.percentile(psnrs, 5)),
            "rmse_px_mean": float(rmses.mean()), "rmse_px_max": float(rmses.max()),
            "n_params": aam.n_params, "combined_share": aam.combined_share_}


def format_report(r: dict) -> str:
    return (f"reconstruction of {r['frames']} {r['split']} frames: PSNR inside the mesh {r['psnr_db_mean']:.1f} dB mean "
            f"({r['psnr_db_p5']:.1f} dB 5th percentile, {r['psnr_db_min']:.1f} dB worst); landmark RMSE "
            f"{r['rmse_px_mean']:.2f} px mean, {r['rmse_px_max']:.2f} px worst; {r['n_params']} parameters keep "
            f"{100 * r['combined_share']:.2f}% of the combined variance")
