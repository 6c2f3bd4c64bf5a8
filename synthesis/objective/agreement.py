"""``python -m synthesis experiment agreement --voice VOICE_CORPUS ... --out DIR``: how faithfully does the
demo talker's own articulation follow another talker's lips?

A model of the demo talker's face is trained to move its lips as the demo talker does. Driven by another
voice, the best it could do on the phones is what the demo talker itself would do saying that voice's
words with that voice's timing. So for every sentence of each voice corpus the demo talker (VocalTractLab
and its rendered face, :func:`synthesis.corpus.demo_talker.build.say_timed`) says the sentence's aligned
phones with their own durations, and its lip opening (:func:`synthesis.corpus.lip_opening`), resampled to
the voice's frame times, is held to the voice's own talker's over the sentence's speech frames: the
Pearson r of ``experiment voices``, with the same envelope floor beside it. It is the reference for that
experiment's ``lip_r`` of a demo-talker face on that voice.

Writes ``DIR/agreement.csv`` (``voice``, ``sentences``, ``skipped``, ``lip_r``, ``lip_r_se``, ``envelope_r``;
one row per voice) and ``DIR/agreement-sentences.csv`` (``voice``, ``utt``, ``lip_r``, ``envelope_r``,
``error``: one row per sentence, an alignment the talker cannot say skipped with the reason). The
synthesiser needs about 10 CPU s a sentence; finished sentences are kept in the second file as they come,
and a rerun goes on from them.
"""
from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from synthesis.corpus import Corpus, lip_opening, read_lab
from synthesis.objective.experiments import ExperimentError
from synthesis.objective.voices import log_envelope, own_lips, pearson

SENTENCE_COLUMNS = ["voice", "utt", "lip_r", "envelope_r", "error"]
COLUMNS = ["voice", "sentences", "skipped", "lip_r", "lip_r_se", "envelope_r"]

def sentence_agreement(voice: Corpus, utt: str, workdir: Path) -> tuple[float, float]:
    """(the demo talker's lip-opening r against the voice's own talker, the envelope's) for one sentence."""
    from synthesis.corpus.demo_talker import build, face

    words = voice.path(utt, "words.lab")
    landmarks = build.say_timed(voice.phones(utt), read_lab(words) if words.is_file() else [], workdir)
    said = lip_opening(landmarks, list(face.LANDMARK_NAMES))
    truth, times, speech = own_lips(voice, utt)
    at = np.interp(times, np.arange(len(said)) / build.FPS, said)
    audio, rate = voice.audio(utt)
    return pearson(at[speech], truth[speech]), pearson(log_envelope(audio, rate, times)[speech], truth[speech])


def _one(job: tuple[str, str]) -> dict:
    root, utt = job
    voice = Corpus(root)
    try:
        with tempfile.TemporaryDirectory(prefix="vtl-agreement-") as workdir:  # the synthesiser's files
            lip_r, envelope_r = sentence_agreement(voice, utt, Path(workdir))
    except Exception as e:  # one sentence's fault (an unsayable alignment, a broken file) skips that sentence
        return {"voice": voice.name, "utt": utt, "lip_r": np.nan, "envelope_r": np.nan,
                "error": f"{type(e).__name__}: {e}"}
    return {"voice": voice.name, "utt": utt, "lip_r": lip_r, "envelope_r": envelope_r, "error": ""}


def experiment_agreement(voices: list[Corpus], out: Path, *, workers: int = 2, progress: bool = True) -> list[dict]:
    """Every sentence of every voice (see the module); returns the rows of ``agreement.csv``."""
    from tqdm import tqdm

    from synthesis.workers import worker_results

    out.mkdir(parents=True, exist_ok=True)
    done_path = out / "agreement-sentences.csv"
    done = pd.read_csv(done_path, keep_default_na=False) if done_path.is_file() else pd.DataFrame(
        columns=SENTENCE_COLUMNS)
    if list(done.columns) != SENTENCE_COLUMNS:
        raise ExperimentError(f"{done_path}: not a file of this experiment (columns {list(done.columns)}); move it "
                              "away or choose another --out")
    have = set(zip(done["voice"].astype(str), done["utt"].astype(str)))
    todo = [(str(v.root), u) for v in voices for u in v.ids() if (v.name, u) not in have]
    total = sum(len(v.ids()) for v in voices)
    bar = tqdm(total=total, initial=total - len(todo), unit="sentence", desc="agreement", disable=not progress,
               file=sys.stderr)
    new = not done_path.is_file()
    with open(done_path, "a", newline="") as f:
        writer = csv.DictWriter(f, SENTENCE_COLUMNS, lineterminator="\r\n")
        if new:
            writer.writeheader()
        try:
            with worker_results(_one, todo, workers=workers) as results:
                for row in results:
                    writer.writerow(row)
                    f.flush()  # each finished sentence is kept, whatever stops the run
                    bar.update(1)
        finally:
            bar.close()
    table = pd.read_csv(done_path, keep_default_na=False)
    table["lip_r"] = pd.to_numeric(table["lip_r"], errors="coerce")
    table["envelope_r"] = pd.to_numeric(table["envelope_r"], errors="coerce")
    rows = []
    for v in voices:
        mine = table[(table["voice"].astype(str) == v.name) & table["utt"].astype(str).isin(v.ids())]
        ok = mine[mine["error"] == ""]
        r = ok["lip_r"].to_numpy(float)
        rows.append({"voice": v.name, "sentences": len(ok), "skipped": len(mine) - len(ok),
                     "lip_r": round(float(r.mean()), 4) if len(r) else float("nan"),
                     "lip_r_se": round(float(r.std(ddof=1) / np.sqrt(len(r))), 4) if len(r) > 1 else float("nan"),
                     "envelope_r": round(float(ok["envelope_r"].mean()), 4) if len(r) else float("nan")})
    pd.DataFrame(rows, columns=COLUMNS).to_csv(out / "agreement.csv", index=False, lineterminator="\r\n")
    return rows


def cmd_agreement(args) -> int:
    voices = [Corpus(v) for v in (args.voice or [])]
    if not voices:
        raise ExperimentError("experiment agreement: give at least one --voice VOICE_CORPUS")
    names = [v.name for v in voices]
    if len(set(names)) < len(names):
        raise ExperimentError(f"experiment agreement: two voice corpora share a name in their corpus.json ({names}); "
                              "the rows of agreement.csv are told apart by that name")
    out = Path(args.out) if args.out else voices[0].root / "experiments" / "agreement"
    rows = experiment_agreement(voices, out, workers=args.workers)
    print(f"{'voice':>16} {'sentences':>9} {'skipped':>7} {'demo talker lip r':>17} {'envelope r':>10}")
    for r in rows:
        print(f"{r['voice']:>16} {r['sentences']:9d} {r['skipped']:7d} {r['lip_r']:9.3f} ± {r['lip_r_se']:.3f} "
              f"{r['envelope_r']:10.3f}")
    print(f"{out / 'agreement.csv'}, {out / 'agreement-sentences.csv'}", file=sys.stderr)
    return 0
