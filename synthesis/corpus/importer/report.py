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
from pathlib import Path

import numpy as np

from synthesis.corpus import SILENCES, Corpus, read_lab

BILABIALS = ("p", "b", "m")
START, INSIDE, END = 0, 1, 2  # where a word boundary is in its sentence
OPEN_VOWELS = ("aa", "ae", "ah", "ao", "aw", "ay")


def word_boundaries(words) -> list[float]:
    """Start of every word and end of every word not followed at once by another, s (no sil/sp)."""
    out = []
    for i, (start, end) in enumerate(words):
        out.append(start)
        if i + 1 == len(words) or abs(words[i + 1][0] - end) > 1e-6:
            out.append(end)
    return out


def alignment_errors(corpus: Corpus, reference: Path) -> tuple[np.ndarray, np.ndarray, int]:
    """(signed error s of every word boundary, ours minus the reference's; where each is: ``START`` the
    first word's start, ``END`` the last word's end (where speech meets silence), ``INSIDE`` the rest;
    utterances compared) against reference alignments."""
    from synthesis.corpus.importer.recordings import TRANSCRIPT_EXTS
    from synthesis.corpus.importer.transcripts import read_transcript

    refs = {p.stem: p for p in sorted(reference.rglob("*")) if p.suffix.lower() in TRANSCRIPT_EXTS[1:]}
    errors, where, n = [], [], 0
    for utt in corpus.ids():
        if utt not in refs or not corpus.path(utt, "words.lab").is_file():
            continue
        ref = read_transcript(refs[utt])
        ours = [(w.start, w.end) for w in read_lab(corpus.path(utt, "words.lab")) if w.label not in SILENCES]
        if ref.times is None or len(ref.times) != len(ours):
            continue
        a, b = word_boundaries(ref.times), word_boundaries(ours)
        if len(a) != len(b):  # a pause in one alignment and not in the other: compare word starts and ends
            a = [t for s, e in ref.times for t in (s, e)]
            b = [t for s, e in ours for t in (s, e)]
        errors += list(np.subtract(b, a))
        where += [START] + [INSIDE] * (len(a) - 2) + [END]
        n += 1
    return np.array(errors), np.array(where, int), n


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


def segment_frames(corpus: Corpus, ids: list[str], labels: tuple[str, ...], pick) -> list[tuple[str, str, int, float]]:
    """[(utt, label, frame, opening px)] of every segment of ``labels``: the frame ``pick`` (np.argmin or
    np.argmax) chooses by inner-lip opening among the frames inside the segment."""
    names = list(corpus.meta["landmark_names"])
    out = []
    for utt in ids:
        opening = inner_lip_opening(corpus.landmarks(utt), names)
        t = np.arange(len(opening)) / corpus.fps
        for p in corpus.phones(utt):
            if p.label in labels:
                inside = np.flatnonzero((t >= p.start) & (t < p.end))
                if not len(inside):
                    inside = np.array([int(np.clip(round((p.start + p.end) / 2 * corpus.fps), 0, len(t) - 1))])
                k = int(inside[pick(opening[inside])])
                out.append((utt, p.label, k, float(opening[k])))
    return out


def mouth_sheet(corpus: Corpus, picks: list[tuple[str, str, int, float]], path: Path, *, scale: int = 6) -> None:
    """A PNG of mouth crops (upscaled ``scale`` times, nearest neighbour: the pixels as they are) with the
    outer lip in green and the inner lip in red, captioned ``utt label frame opening``."""
    import cv2

    from synthesis.media import read_video_frames

    tiles = []
    for utt, label, k, opening in picks:
        frame = read_video_frames(corpus.path(utt, "video.mp4"))[k]
        lm = corpus.landmarks(utt)[k]
        cx, cy = lm[:12].mean(axis=0)
        x0, y0 = int(cx) - 32, int(cy) - 20
        crop = np.ascontiguousarray(frame[max(0, y0): y0 + 40, max(0, x0): x0 + 64][:, :, ::-1])
        crop = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        for i, (x, y) in enumerate(lm[:20]):
            centre = (int(round((x - x0 + 0.5) * scale)), int(round((y - y0 + 0.5) * scale)))
            cv2.circle(crop, centre, 3, (0, 200, 0) if i < 12 else (0, 0, 255), -1, cv2.LINE_AA)
        cv2.putText(crop, f"{utt} /{label}/ frame {k}: {opening:.1f} px", (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.42,
                    (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(crop)
    rows = [np.concatenate(tiles[i: i + 4], axis=1) for i in range(0, len(tiles) - len(tiles) % 4 or 4, 4)]
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
    cv2.imwrite(str(path), np.concatenate(rows, axis=0))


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


def refusal_kinds(refused: list[str]) -> dict[str, list[str]]:
    """The refusals by kind (the reason with the file, numbers and quoted words taken out), most first."""
    kinds: dict[str, list[str]] = {}
    for line in refused:
        reason = line.split(": ", 1)[1] if ": " in line else line
        kinds.setdefault(re.sub(r"'[^']*'|\d+(\.\d+)?", "_", reason.split(" (")[0]), []).append(line)
    return dict(sorted(kinds.items(), key=lambda kv: -len(kv[1])))


def cmd_report(args) -> int:
    c = Corpus(args.corpus)
    ids = c.ids()
    report_path = c.root / "import_report.json"
    if report_path.is_file():
        rep = json.loads(report_path.read_text())
        print(f"{c.root}: {rep['imported']} recordings imported, {len(rep['refused'])} refused")
        for kind, lines in refusal_kinds(rep["refused"]).items():
            print(f"  refused {len(lines):4d}: {kind}; the first: {lines[0]}")
        if rep.get("notes"):
            print(f"  {len(rep['notes'])} imported with notes (gaps interpolated, streams shifted, ...)")
    print(f"corpus {c.root}: {len(ids)} utterances (train {len(c.ids('train'))}, val {len(c.ids('val'))}, "
          f"test {len(c.ids('test'))}) at {c.meta['fps']} fps")
    if args.reference:
        signed, where, n = alignment_errors(c, Path(args.reference))
        err = np.round(np.abs(signed) * 1000, 1)  # ms, to the tenth: no float noise at a 50 ms threshold
        if n:
            print(f"word boundaries against {args.reference} ({n} utterances):")
            for what, keep in (("all", where >= 0), ("inside the sentence", where == INSIDE),
                               ("at its two ends", where != INSIDE), ("first word's start", where == START),
                               ("last word's end", where == END)):
                e, s = err[keep], signed[keep] * 1000
                print(f"  {what:20s} {len(e):5d} boundaries: median {np.median(e):5.1f} ms, 90th percentile "
                      f"{np.percentile(e, 90):5.1f} ms, mean {e.mean():5.1f} ms, within 20 ms "
                      f"{np.mean(e <= 20) * 100:3.0f} %, over 50 ms {np.mean(e > 50) * 100:3.0f} %, median signed "
                      f"{np.median(s):+5.1f} ms (ours later +)")
        else:
            print(f"word boundaries: no utterance of {c.root} has a word alignment under {args.reference}",
                  file=sys.stderr)
    closest, widest = segment_extremes(c, ids)
    if closest and widest:
        b, o = np.median(closest), np.median(widest)
        print(f"inner-lip opening: closest in each /p b m/ median {b:.2f} px ({len(closest)} segments), widest in "
              f"each /aa ae ah ao aw ay/ median {o:.2f} px ({len(widest)} segments): ratio {b / o:.3f}")
    if args.figures:
        out = Path(args.figures)
        out.mkdir(parents=True, exist_ok=True)
        rng = np.random.default_rng(0)
        for name, labels, pick in (("bilabials", BILABIALS, np.argmin), ("open-vowels", OPEN_VOWELS, np.argmax)):
            segs = segment_frames(c, ids, labels, pick)
            segs.sort(key=lambda s: s[3])
            # the median segment and its neighbours, then a random sample: what is typical, not the extremes
            mid = len(segs) // 2
            chosen = segs[max(0, mid - 2): mid + 2] + [segs[i] for i in sorted(rng.choice(len(segs), 4, replace=False))]
            mouth_sheet(c, chosen, out / f"real-talker-{name}.png")
            print(f"{out / f'real-talker-{name}.png'}: the {name} around the median and four at random")
    all_j, rest_j = jitter(c, ids)
    print(f"landmark jitter (RMS second difference in time): {all_j:.3f} px over all frames, {rest_j:.3f} px over "
          "the leading and trailing silences")
    return 0
