"""``python -m synthesis experiment voices CORPUS --model NAME=MODEL ... --voice VOICE_CORPUS ... --out DIR``:
does a face follow whoever speaks?

The models are trained on CORPUS's face. Each voice corpus (CORPUS itself always among them) gives the
sound and its own talker's lips. For every model and voice, per sentence: the Pearson r between the
model's predicted **lip opening** (its parameters through CORPUS's AAM's ``shape``, resampled to the voice
corpus's frame times) and the speaking talker's own (:func:`synthesis.corpus.lip_opening` of its tracked or
ground-truth landmarks), over the sentence's speech frames (its ``phones.lab``); then the mean over the
sentences and its standard error. A predicted opening that does not move at all counts as r = 0. The
**envelope floor** beside it is the same r of the sound's log RMS envelope (25 ms windows centred at the
frame times), a predictor that knows no phonetics. On CORPUS's own voice the sentences are its test
split; on another voice, all of that corpus's sentences.

Writes ``DIR/voices.csv`` (``model``, ``voice``, ``sentences``, ``lip_r``, ``lip_r_se``, ``envelope_r``; one
row per model and voice) and ``DIR/voices.png``. For an any-voice model with its training talker's network,
``DIR/gate.csv`` says how sure its talker gate (:mod:`synthesis.features.talker`) was of each voice: the
sentences' mean scores over their speech frames (``score_min``, ``score_median``, ``score_max``), where its
weight leaves 0 and reaches 1 (``low``, ``high``), and the share of the speech frames at weight 1 and at 0
(``at_one``, ``at_zero``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from synthesis.corpus import Corpus, lip_opening, speech_span
from synthesis.media import mono
from synthesis.objective.experiments import ExperimentError

ENVELOPE_MS = 25.0  # the envelope's window, ms


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson r of two series; 0 where either does not move."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if len(a) < 2 or np.ptp(a) < 1e-12 or np.ptp(b) < 1e-12:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def log_envelope(audio: np.ndarray, rate: int, times: np.ndarray) -> np.ndarray:
    """(frames,) the sound's level in dB (log RMS) over ``ENVELOPE_MS`` windows centred at ``times`` (s)."""
    from synthesis.features.phones import energy_db

    centres = np.round(np.asarray(times) * rate).astype(int)
    return energy_db(mono(np.asarray(audio)).astype(np.float64), centres, int(round(ENVELOPE_MS / 2000 * rate)))


def own_lips(voice: Corpus, utt: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the voice talker's lip opening at its frames, the frames' times in s, which frames are speech)."""
    truth = lip_opening(voice.landmarks(utt), list(voice.meta["landmark_names"]))
    times = np.arange(len(truth)) / float(voice.fps)
    start, end = speech_span(voice.phones(utt))
    return truth, times, (times >= start) & (times < end)


def voice_sentences(corpus: Corpus, voice: Corpus) -> list[str]:
    """The voice corpus's sentences to drive the models with: the test split of CORPUS's own voice, else all."""
    return voice.ids("test") if voice.root.resolve() == corpus.root.resolve() else voice.ids()


def experiment_voices(corpus: Corpus, models: dict, voices: list[Corpus], out: Path, *, progress: bool = True) -> list[dict]:
    """Every model driven by every voice (see the module); returns the rows of ``voices.csv``."""
    from tqdm import tqdm

    from synthesis.features.aam import AAM

    aam, names = AAM.load(corpus.aam_path), list(corpus.meta["landmark_names"])
    if not any(v.root.resolve() == corpus.root.resolve() for v in voices):
        voices = [corpus, *voices]
    out.mkdir(parents=True, exist_ok=True)
    work = [(v, u) for v in voices for u in voice_sentences(corpus, v)]
    scores: dict[tuple[str, str], list[float]] = {}
    gates: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
    bar = tqdm(total=len(work), unit="sentence", desc="voices", disable=not progress, file=sys.stderr)
    for voice, utt in work:
        truth, times, speech = own_lips(voice, utt)
        audio, rate = voice.audio(utt)
        scores.setdefault(("envelope", voice.name), []).append(
            pearson(log_envelope(audio, rate, times)[speech], truth[speech]))
        for name, model in models.items():
            talker = getattr(getattr(model, "phones", None), "talker", None)
            if talker is not None:
                gates.setdefault((name, voice.name), []).append(_gate(model.phones, audio, rate))
            y = np.asarray(model.predict(audio, rate), np.float32)
            predicted = lip_opening(aam.shape(y).reshape(len(y), -1, 2), names)
            at = np.interp(times, np.arange(len(y)) / float(model.fps), predicted)
            scores.setdefault((name, voice.name), []).append(pearson(at[speech], truth[speech]))
        bar.update(1)
    bar.close()
    rows = []
    for name in models:
        for voice in voices:
            r = np.array(scores[(name, voice.name)])
            rows.append({"model": name, "voice": voice.name, "sentences": len(r), "lip_r": round(float(r.mean()), 4),
                         "lip_r_se": round(float(r.std(ddof=1) / np.sqrt(len(r))) if len(r) > 1 else float("nan"), 4),
                         "envelope_r": round(float(np.mean(scores[("envelope", voice.name)])), 4)})
    pd.DataFrame(rows, columns=["model", "voice", "sentences", "lip_r", "lip_r_se", "envelope_r"]).to_csv(
        out / "voices.csv", index=False, lineterminator="\r\n")
    _plot(rows, out / "voices.png", title=f"Models of {corpus.name}'s face driven by each voice")
    (out / "gate.csv").unlink(missing_ok=True)  # a file of an earlier run's models
    if gates:
        gate_rows = []
        for (name, voice), g in gates.items():
            talker, (score, one, zero) = models[name].phones.talker, np.array(g).T
            gate_rows.append({"model": name, "voice": voice, "sentences": len(g), "score_min": np.nanmin(score),
                              "score_median": np.nanmedian(score), "score_max": np.nanmax(score), "low": talker.low,
                              "high": talker.high, "at_one": np.nanmean(one), "at_zero": np.nanmean(zero)})
        pd.DataFrame(gate_rows).round(3).to_csv(out / "gate.csv", index=False, lineterminator="\r\n")
    return rows


def _gate(frontend, audio: np.ndarray, rate: int) -> tuple[float, float, float]:
    """(the sentence's mean talker score over its speech frames, the share of them at weight 1, at weight 0)."""
    streams, background, speech = frontend.talker_frames(mono(audio), rate)
    scores = frontend.talker.scores(streams, background)
    w = frontend.talker.gate().frames(scores, speech)[speech]  # the weights the front end's last column carries
    return (float(scores[speech].mean()), float((w == 1).mean()), float((w == 0).mean())) if speech.any() \
        else (np.nan,) * 3


def _plot(rows: list[dict], path: Path, *, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    voices = list(dict.fromkeys(r["voice"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    width = 0.8 / max(len(models), 1)
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(voices) * max(1, len(models) / 2), 3.8), dpi=120)
    for i, m in enumerate(models):
        mine = {r["voice"]: r for r in rows if r["model"] == m}
        x = np.arange(len(voices)) + (i - (len(models) - 1) / 2) * width
        ax.bar(x, [mine[v]["lip_r"] for v in voices], width * 0.9, yerr=[mine[v]["lip_r_se"] for v in voices],
               capsize=3, label=m)
    floor = {r["voice"]: r["envelope_r"] for r in rows}
    for j, v in enumerate(voices):
        ax.hlines(floor[v], j - 0.45, j + 0.45, colors="black", linestyles="--", lw=1.2,
                  label="the sound's loudness envelope" if j == 0 else None)
    ax.set_xticks(np.arange(len(voices)), [f"{v}'s voice" for v in voices])
    ax.set_ylabel("lip-opening r (mean over sentences)")
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_ylim(min(-0.1, min(r["lip_r"] for r in rows) - 0.1), 1)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def cmd_voices(args) -> int:
    from synthesis.models import load_models_for, parse_named_models

    corpus = Corpus(args.corpus)
    if not args.model:
        raise ExperimentError("experiment voices: give at least one --model NAME=MODEL (trained on CORPUS's face)")
    models = load_models_for(corpus.aam_path, parse_named_models(args.model))
    voices = [Corpus(v) for v in (args.voice or [])]
    seen = {}
    for v in [corpus, *voices]:
        if v.name in seen and seen[v.name] != v.root.resolve():
            raise ExperimentError(f"experiment voices: {v.root} and {seen[v.name]} are both named {v.name!r} in their "
                             "corpus.json; the rows of voices.csv are told apart by that name")
        seen[v.name] = v.root.resolve()
    out = Path(args.out) if args.out else corpus.root / "experiments" / "voices"
    rows = experiment_voices(corpus, models, voices, out)
    print(f"{'model':>16} {'voice':>16} {'sentences':>9} {'lip r':>12} {'envelope r':>10}")
    for r in rows:
        print(f"{r['model']:>16} {r['voice']:>16} {r['sentences']:9d} {r['lip_r']:6.3f} ± {r['lip_r_se']:.3f} "
              f"{r['envelope_r']:10.3f}")
    print(f"{out / 'voices.csv'}, {out / 'voices.png'}" + (", " + str(out / "gate.csv") if (out / "gate.csv").is_file()
                                                           else ""), file=sys.stderr)
    return 0
