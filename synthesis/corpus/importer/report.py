"""``python -m synthesis corpus import-report CORPUS [--reference SRC]``: how good an import is.

- what was imported and what was refused, by reason (from ``import_report.json``);
- the forced alignment against a reference word alignment of the same stems (GRID's ``.align`` files,
  TextGrids, HTK labels under SRC): the error of every word boundary, median and 90th percentile, ms;
- the inner-lip opening: the closest the lips come in each bilabial /p b m/ segment against the widest
  they open in each open vowel /aa ae ah ao aw ay/ (medians over segments, and their ratio);
- landmark jitter: the RMS second difference in time of the 34 points, px, over all frames and over the
  leading and trailing silences (where the face is at rest).
"""
from __future__ import annotations

import json
import re
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from synthesis.corpus import Corpus, read_lab

BILABIALS = ("p", "b", "m")
OPEN_VOWELS = ("aa", "ae", "ah", "ao", "aw", "ay")


def word_boundaries(words) -> list[float]:
    """Start of every word and end of every word not followed at once by another, s (no sil/sp)."""
    out = []
    for i, (start, end) in enumerate(words):
        out.append(start)
        if i + 1 == len(words) or abs(words[i + 1][0] - end) > 1e-6:
            out.append(end)
    return out


def alignment_errors(corpus: Corpus, reference: Path) -> tuple[np.ndarray, int]:
    """(|boundary error| s of every word boundary, utterances compared) against reference alignments."""
    from synthesis.corpus.importer.recordings import TRANSCRIPT_EXTS
    from synthesis.corpus.importer.transcripts import read_transcript

    refs = {p.stem: p for p in sorted(reference.rglob("*")) if p.suffix.lower() in TRANSCRIPT_EXTS[1:]}
    errors, n = [], 0
    for utt in corpus.ids():
        if utt not in refs or not corpus.path(utt, "words.lab").is_file():
            continue
        ref = read_transcript(refs[utt])
        ours = [(w.start, w.end) for w in read_lab(corpus.path(utt, "words.lab")) if w.label not in ("sil", "sp")]
        if ref.times is None or len(ref.times) != len(ours):
            continue
        a, b = word_boundaries(ref.times), word_boundaries(ours)
        if len(a) != len(b):  # a pause in one alignment and not in the other: compare word starts and ends
            a = [t for s, e in ref.times for t in (s, e)]
            b = [t for s, e in ours for t in (s, e)]
        errors += list(np.abs(np.subtract(a, b)))
        n += 1
    return np.array(errors), n


def inner_lip_opening(lm: np.ndarray, names: list[str]) -> np.ndarray:
    """(frames,) px: the vertical distance between the middle inner-lip points."""
    up, lo = names.index("inner_lip_upper_1"), names.index("inner_lip_lower_1")
    return lm[:, lo, 1] - lm[:, up, 1]


def segment_extremes(corpus: Corpus, ids: list[str]) -> tuple[list[float], list[float]]:
    """(closest opening px in each bilabial segment, widest in each open-vowel segment)."""
    names = list(corpus.meta["landmark_names"])
    closest, widest = [], []
    for utt in ids:
        opening = inner_lip_opening(corpus.landmarks(utt), names)
        t = np.arange(len(opening)) / corpus.fps  # frame k shows time k / fps
        for p in corpus.phones(utt):
            if p.label not in BILABIALS + OPEN_VOWELS:
                continue
            inside = np.flatnonzero((t >= p.start) & (t < p.end))
            if not len(inside):  # shorter than a frame: the frame nearest its middle
                inside = [int(np.clip(round((p.start + p.end) / 2 * corpus.fps), 0, len(t) - 1))]
            seg = opening[inside]
            (closest if p.label in BILABIALS else widest).append(float(seg.min() if p.label in BILABIALS else seg.max()))
    return closest, widest


def jitter(corpus: Corpus, ids: list[str]) -> tuple[float, float]:
    """(RMS second difference px over all frames, over the frames of leading/trailing sil)."""
    all_d2, rest_d2 = [], []
    for utt in ids:
        lm = corpus.landmarks(utt).astype(np.float64)
        d2 = lm[2:] - 2 * lm[1:-1] + lm[:-2]  # (frames - 2, points, 2)
        all_d2.append(d2.reshape(len(d2), -1))
        phones = corpus.phones(utt)
        t = (np.arange(1, len(lm) - 1)) / corpus.fps
        rest = np.zeros(len(t), bool)
        for p in (phones[0], phones[-1]):
            if p.label == "sil":
                rest |= (t >= p.start + 0.1) & (t < p.end - 0.1)  # away from the speech's edges
        rest_d2.append(d2[rest].reshape(int(rest.sum()), -1))
    rms = lambda parts: float(np.sqrt(np.mean(np.concatenate(parts) ** 2))) if parts else float("nan")
    return rms(all_d2), rms(rest_d2)


def refusal_kinds(refused: list[str]) -> Counter:
    """How many refusals of each kind: the reason with the file, numbers and quoted words taken out."""
    kinds = Counter()
    for line in refused:
        reason = line.split(": ", 1)[1] if ": " in line else line
        kinds[re.sub(r"'[^']*'|\d+(\.\d+)?", "_", reason.split(" (")[0])] += 1
    return kinds


def cmd_report(args) -> int:
    c = Corpus(args.corpus)
    ids = c.ids()
    report_path = c.root / "import_report.json"
    if report_path.is_file():
        rep = json.loads(report_path.read_text())
        print(f"{c.root}: {rep['imported']} recordings imported, {len(rep['refused'])} refused")
        for kind, n in refusal_kinds(rep["refused"]).most_common():
            print(f"  refused {n:4d}: {kind}")
        if rep.get("notes"):
            print(f"  {len(rep['notes'])} imported with notes (gaps interpolated, streams shifted, ...)")
    print(f"corpus {c.root}: {len(ids)} utterances (train {len(c.ids('train'))}, val {len(c.ids('val'))}, "
          f"test {len(c.ids('test'))}) at {c.meta['fps']} fps")
    if args.reference:
        err, n = alignment_errors(c, Path(args.reference))
        if n:
            print(f"word boundaries against {args.reference} ({n} utterances, {len(err)} boundaries): median "
                  f"{np.median(err) * 1000:.1f} ms, 90th percentile {np.percentile(err, 90) * 1000:.1f} ms, "
                  f"mean {err.mean() * 1000:.1f} ms, within 20 ms {np.mean(err <= 0.02) * 100:.0f} %")
        else:
            print(f"word boundaries: no utterance of {c.root} has a word alignment under {args.reference}",
                  file=sys.stderr)
    closest, widest = segment_extremes(c, ids)
    if closest and widest:
        b, o = np.median(closest), np.median(widest)
        print(f"inner-lip opening: closest in each /p b m/ median {b:.2f} px ({len(closest)} segments), widest in "
              f"each /aa ae ah ao aw ay/ median {o:.2f} px ({len(widest)} segments): ratio {b / o:.3f}")
    all_j, rest_j = jitter(c, ids)
    print(f"landmark jitter (RMS second difference in time): {all_j:.3f} px over all frames, {rest_j:.3f} px over "
          "the leading and trailing silences")
    return 0
