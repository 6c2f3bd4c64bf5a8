"""Transcripts of a recording: the sentence, or a word alignment whose words (and optionally times) are used.

Formats, found by extension:

- ``<stem>.txt``: the sentence, as text;
- ``<stem>.align``: GRID's word alignment, ``start end word`` per line, times in 1/25,000 s;
- ``<stem>.TextGrid``: a Praat TextGrid (long or short text format); the tier named ``words`` (or
  ``word``), else the first interval tier;
- ``<stem>.lab``: an HTK word label file, ``start end word`` per line, times in 100 ns units.

Silence marks (``sil``, ``sp``, ``<sil>``, empty intervals) are not words. With no transcript, a file name
that fits GRID's grammar (``bbaf2n``: "bin blue at f two now") gives the sentence.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

GRID_UNITS_PER_S = 25_000  # .align times: a thousandth of a 25 fps frame
HTK_UNITS_PER_S = 10_000_000
SILENCE_MARKS = frozenset({"", "sil", "sp", "<sil>", "<s>", "</s>", "sp1", "pau", "#", "silence", "<p:>"})

GRID_GRAMMAR = (
    {"b": "bin", "l": "lay", "p": "place", "s": "set"},
    {"b": "blue", "g": "green", "r": "red", "w": "white"},
    {"a": "at", "b": "by", "i": "in", "w": "with"},
    {c: c for c in "abcdefghijklmnopqrstuvxyz"},  # letters, without w
    {"z": "zero", "1": "one", "2": "two", "3": "three", "4": "four", "5": "five", "6": "six", "7": "seven",
     "8": "eight", "9": "nine"},
    {"a": "again", "n": "now", "p": "please", "s": "soon"},
)


class TranscriptError(ValueError):
    """A transcript that cannot be read; the message is ``FILE: reason``."""


@dataclass(frozen=True)
class Transcript:
    words: list[str]  # lowercase, without pronunciation-variant marks
    times: list[tuple[float, float]] | None = None  # (start, end) s of each word, when the file gives them
    text: str = ""  # the sentence as written (text.txt of the corpus)


def normalise_word(word: str) -> str:
    """Lowercase, without a variant mark (``read(2)`` -> ``read``) or punctuation around it."""
    word = re.sub(r"\(\d+\)$", "", word.strip().lower())
    return word.strip(".,;:!?\"()[]{}")


def grid_sentence(stem: str) -> list[str] | None:
    """The six words a GRID file name spells (``bbaf2n`` -> bin blue at f two now), or None if it is not one."""
    if len(stem) != 6:
        return None
    words = [slot.get(c) for slot, c in zip(GRID_GRAMMAR, stem.lower())]
    return None if None in words else words


def read_transcript(path: str | Path) -> Transcript:
    path = Path(path)
    try:
        raw = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise TranscriptError(f"{path}: unreadable transcript ({exc})") from exc
    ext = path.suffix.lower()
    if ext == ".txt":
        words = [w for w in (normalise_word(w) for w in re.split(r"[\s\-]+", raw)) if w]
        t = Transcript(words, None, " ".join(raw.split()))
    elif ext == ".align":
        t = _timed(path, raw, GRID_UNITS_PER_S)
    elif ext == ".lab":
        t = _timed(path, raw, HTK_UNITS_PER_S)
    elif ext == ".textgrid":
        t = _textgrid(path, raw)
    else:
        raise TranscriptError(f"{path}: not a transcript format (.txt, .align, .TextGrid, .lab)")
    if not t.words:
        raise TranscriptError(f"{path}: no words in the transcript")
    return t


def _timed(path: Path, raw: str, units_per_s: int) -> Transcript:
    intervals = []
    for n, line in enumerate(raw.splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        try:
            start, end = float(parts[0]) / units_per_s, float(parts[1]) / units_per_s
            label = parts[2]
        except (IndexError, ValueError):
            raise TranscriptError(f"{path}:{n}: expected 'start end word', got {line!r}") from None
        intervals.append((start, end, label))
    return _from_intervals(path, intervals)


def _textgrid(path: Path, raw: str) -> Transcript:
    """The word tier of a Praat TextGrid, long or short text format (both are the same token sequence)."""
    raw = re.sub(r"\[\s*\d+\s*\]", "", raw)  # the long format's item [1]: and intervals [1]:
    tokens = [m.group(1).replace('""', '"') if m.group(1) is not None else m.group(2)
              for m in re.finditer(r'"((?:[^"]|"")*)"|(<exists>|[-+]?\d[\d.eE+-]*)', raw)]
    if tokens[:2] != ["ooTextFile", "TextGrid"] or "<exists>" not in tokens:
        raise TranscriptError(f"{path}: not a Praat TextGrid (it must start with File type = \"ooTextFile\")")
    tiers, i = [], tokens.index("<exists>") + 2  # then per tier: class, name, xmin, xmax, count, items
    try:
        while i < len(tokens):
            cls, name, n = tokens[i], tokens[i + 1], int(tokens[i + 4])
            per = 3 if cls == "IntervalTier" else 2
            body, i = tokens[i + 5: i + 5 + per * n], i + 5 + per * n
            if cls == "IntervalTier":
                tiers.append((name, [(float(body[k]), float(body[k + 1]), body[k + 2]) for k in range(0, 3 * n, 3)]))
    except (IndexError, ValueError):
        raise TranscriptError(f"{path}: a TextGrid that does not parse") from None
    if not tiers:
        raise TranscriptError(f"{path}: a TextGrid without an interval tier")
    named = [t for t in tiers if t[0].strip().lower() in ("words", "word")]
    return _from_intervals(path, (named or tiers)[0][1])


def _from_intervals(path: Path, intervals) -> Transcript:
    words, times = [], []
    last = -1.0
    for start, end, label in intervals:
        if end <= start or start < last - 1e-6:
            raise TranscriptError(f"{path}: the interval {start:.3f}-{end:.3f} s of {label!r} is empty or overlaps the one before")
        last = end
        if label.strip().lower() in SILENCE_MARKS:
            continue
        for w in label.split():  # an interval may hold a phrase: its words share its times
            words.append(normalise_word(w))
            times.append((start, end))
    if len(set(times)) != len(times):
        times = None  # phrases: the words are known but not each word's times
    return Transcript(words, times, " ".join(words))
