"""``python -m synthesis bench features``: the MFCC front end at 16, 44.1 and 48 kHz, AAM encoding, and render
with H.264/AAC encoding, in seconds of media per second; and the MFCCs' agreement with python_speech_features."""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from synthesis.bench import matmul_flops
from synthesis.corpus import Corpus
from synthesis.features.aam import AAM
from synthesis.features.extract import FeaturesError, extract_features
from synthesis.features.mfcc import FrontEnd, mfcc
from synthesis.media import frame_count, read_video_frames
from synthesis.render import render_clip
def mfcc_agreement(recordings, frontend: FrontEnd = FrontEnd()) -> np.ndarray | None:
    """Per-coefficient correlation (n_ceps,) of :func:`mfcc` with ``python_speech_features`` (None if absent).

    ``recordings``: (samples, rate) pairs. The reference gets the same 16 kHz signal, half a window of
    zeros in front (its frames start at sample 0) and the same settings; frames are pooled over recordings.
    """
    try:
        import python_speech_features as psf
    except ImportError:
        return None
    from synthesis.features.mfcc import resample
    from synthesis.media import mono

    ours, ref = [], []
    for samples, rate in recordings:
        a = mfcc(samples, rate, frontend=frontend)
        x = resample(mono(samples), rate, frontend.rate)
        b = psf.mfcc(np.concatenate([np.zeros(frontend.frame_len // 2), x]), samplerate=frontend.rate,
                     winlen=frontend.frame_ms / 1000, winstep=frontend.hop_ms / 1000, numcep=frontend.n_ceps,
                     nfilt=frontend.n_mels, nfft=frontend.n_fft, lowfreq=frontend.fmin, highfreq=frontend.fmax,
                     preemph=frontend.preemphasis, ceplifter=0, appendEnergy=False, winfunc=np.hamming)
        n = min(len(a), len(b)) - 2  # the last frames are padded differently
        ours.append(a[:n]), ref.append(b[:n])
    a, b = np.concatenate(ours), np.concatenate(ref)
    return np.array([np.corrcoef(a[:, k], b[:, k])[0, 1] for k in range(a.shape[1])])


def mfcc_speed(audio: list[tuple[np.ndarray, int]], *, rates=(16000, 44100, 48000), seconds: float = 60.0,
               threads: int | None = None, repeat: int = 3) -> list[dict]:
    """The MFCC front end's speed at each of ``rates``: ``audio`` ((samples, rate) pairs) joined and repeated
    to ``seconds``, resampled to each rate beforehand (not timed), then :func:`mfcc` on it, best of
    ``repeat``, right after a matrix product timed the same way (:func:`synthesis.bench.matmul_flops`).

    Returns per rate: ``rate``, ``x_realtime`` (seconds of audio per wall second), ``x_realtime_per_cpu_s``
    (per CPU second, all threads), ``matmul`` (FLOP/s), ``threads``.
    """
    from synthesis.features.mfcc import resample, threads as default_threads
    from synthesis.media import mono

    threads = threads or default_threads()
    rate0 = audio[0][1]
    joined = np.concatenate([resample(mono(a).astype(np.float32), r, rate0) for a, r in audio])
    joined = np.tile(joined, int(np.ceil(seconds * rate0 / len(joined))))[: int(seconds * rate0)]
    rows = []
    for rate in rates:
        x = resample(joined, rate0, rate)
        mfcc(x[:rate], rate, workers=threads)  # warm-up: imports, the filterbank and resampler caches
        mm = matmul_flops()
        wall = cpu = float("inf")
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            mfcc(x, rate, workers=threads)
            wall, cpu = min(wall, time.perf_counter() - t), min(cpu, time.process_time() - c)
        rows.append({"rate": rate, "x_realtime": seconds / wall, "x_realtime_per_cpu_s": seconds / cpu, "matmul": mm,
                     "threads": threads})
    return rows


def bench(corpus: Corpus, *, utterances: int = 8, threads: int | None = None) -> dict:
    """Speeds on up to ``utterances`` test (then train) utterances: seconds of media per second of wall time."""
    aam = AAM.load(corpus.aam_path)
    utts = (corpus.ids("test") + corpus.ids("val") + corpus.ids("train"))[:utterances]
    audio = [corpus.audio(u) for u in utts]
    audio_s = sum(len(a) / r for a, r in audio)
    mfcc_rows = mfcc_speed(audio, threads=threads)

    videos = [read_video_frames(corpus.path(u, "video.mp4")) for u in utts]
    lms = [corpus.landmarks(u) for u in utts]
    frames = sum(min(len(v), len(l)) for v, l in zip(videos, lms))
    aam.encode(videos[0][0], lms[0][0])
    t, c = time.perf_counter(), time.process_time()
    params = [aam.encode_many(v[: min(len(v), len(l))], l[: min(len(v), len(l))]) for v, l in zip(videos, lms)]
    encode_s, encode_cpu = time.perf_counter() - t, time.process_time() - c

    with tempfile.TemporaryDirectory() as tmp:
        render_clip(aam, params[0][:10], None, None, Path(tmp) / "warm.mp4", fps=corpus.fps)
        t, c = time.perf_counter(), time.process_time()
        for i, ((a, r), p) in enumerate(zip(audio, params)):
            p = p[np.minimum(np.arange(frame_count(len(a) / r, corpus.fps)), len(p) - 1)]
            render_clip(aam, p, a, r, Path(tmp) / f"{i}.mp4", fps=corpus.fps)
        render_s, render_cpu = time.perf_counter() - t, time.process_time() - c
    fps = corpus.fps
    agreement = mfcc_agreement(audio)
    return {"mfcc_agreement_min": None if agreement is None else float(agreement.min()),
            "mfcc_agreement_worst_coefficient": None if agreement is None else int(agreement.argmin()),
            "utterances": len(utts), "audio_s": audio_s, "frames": frames, "load_average": os.getloadavg()[0],
            "mfcc": mfcc_rows,
            "encode_fps": frames / encode_s, "encode_x_realtime": frames / fps / encode_s,
            "encode_fps_per_cpu_s": frames / encode_cpu,
            "render_fps": frames / render_s, "render_x_realtime": frames / fps / render_s,
            "render_fps_per_cpu_s": frames / render_cpu}


def cmd_bench(args) -> int:
    threads = getattr(args, "threads", None)
    if threads is not None:
        if threads < 1:
            raise FeaturesError(f"--threads {threads} must be at least 1")
        import torch

        torch.set_num_threads(threads)  # the matrix product printed beside the MFCC rows uses as many
    if args.corpus is not None:
        corpus = Corpus(args.corpus)
        if not corpus.aam_path.is_file():
            raise FeaturesError(f"{corpus.aam_path}: missing; run `python -m synthesis features {args.corpus}` first")
        result = bench(corpus, threads=threads)
    else:
        from synthesis.corpus.demo_talker.build import build_corpus, harvard_sentences, select_sentences

        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp) / "bench"
            print("building a 6-sentence demo corpus for the benchmark ...", file=sys.stderr)
            build_corpus(root, select_sentences(harvard_sentences()[:6], source="harvard"), seed=0, progress=True)
            extract_features(root, progress=True, check=False)
            result = bench(Corpus(root), threads=threads)
    r = result
    print(f"{r['utterances']} utterances, {r['audio_s']:.1f} s of audio, {r['frames']} video frames "
          f"(one process; {os.cpu_count()} CPUs, load average {r['load_average']:.1f} while it ran)")
    print("  wall clock; in brackets per CPU second (all threads), which a busy machine changes much less")
    for m in r["mfcc"]:
        print(f"  MFCC at {m['rate'] / 1000:4.1f} kHz ({m['threads']} threads) {m['x_realtime']:8.0f} x real time  "
              f"({m['x_realtime_per_cpu_s']:.0f} x per CPU s; matmul {m['matmul'] / 1e9:.0f} GFLOP/s just before)")
    print(f"  AAM encode                      {r['encode_x_realtime']:8.1f} x real time  ({r['encode_fps']:.0f} frames/s; "
          f"{r['encode_fps_per_cpu_s']:.0f} per CPU s)")
    print(f"  render + H.264/AAC encode       {r['render_x_realtime']:8.1f} x real time  ({r['render_fps']:.0f} frames/s; "
          f"{r['render_fps_per_cpu_s']:.0f} per CPU s)")
    if r["mfcc_agreement_min"] is not None:
        print(f"  MFCC agreement with python_speech_features: correlation >= {r['mfcc_agreement_min']:.4f} for every "
              f"coefficient (lowest: c{r['mfcc_agreement_worst_coefficient']})")
    return 0
