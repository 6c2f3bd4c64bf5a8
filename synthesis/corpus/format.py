"""The corpus on disk: reading it, and the HTK label files inside it.

Layout (see docs/corpus.md)::

    CORPUS/corpus.json          name, fps, audio_rate, landmark_names, split {train, val, test}, build
    CORPUS/<utt>/audio.wav      the utterance's audio
    CORPUS/<utt>/video.mp4      the talking face, H.264 + AAC
    CORPUS/<utt>/landmarks.npy  (frames, points, 2) float32, pixels
    CORPUS/<utt>/phones.lab     HTK labels: start end label, 100 ns units
    CORPUS/<utt>/words.lab      optional: the word alignment, same format (lowercase words, sil, sp)
    CORPUS/<utt>/text.txt       the sentence
    CORPUS/<utt>/articulators.npz   demo talker only: named tract trajectories at video rate
    CORPUS/<utt>/mfcc.npy       features: (frames at 100 Hz, 40) cepstra c0..c39
    CORPUS/<utt>/visual.npy     features: (video frames, dims) AAM parameters
    CORPUS/aam.npz              features: the Active Appearance Model
"""
from __future__ import annotations

import json
import random
import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

SPLITS = ("train", "val", "test")
#: The phone set of the corpus labels: lowercase ARPAbet without stress digits, plus silences.
VOWELS = ("aa", "ae", "ah", "ao", "aw", "ay", "eh", "er", "ey", "ih", "iy", "ow", "oy", "uh", "uw")
CONSONANTS = ("b", "ch", "d", "dh", "f", "g", "hh", "jh", "k", "l", "m", "n", "ng", "p", "r", "s", "sh",
              "t", "th", "v", "w", "y", "z", "zh")
SILENCES = ("sil", "sp")
PHONE_SET = frozenset(VOWELS + CONSONANTS + SILENCES)
HTK_UNITS_PER_S = 10_000_000  # HTK label times are in 100 ns units


class CorpusError(ValueError):
    """A corpus that breaks the format; the message names the file and the reason."""


@dataclass(frozen=True)
class Phone:
    start: float  # seconds
    end: float  # seconds
    label: str

    @property
    def duration(self) -> float:
        return self.end - self.start


def read_lab(path: str | os.PathLike) -> list[Phone]:
    """Read an HTK label file (``start end label`` per line, times in 100 ns units)."""
    phones = []
    for lineno, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) < 3:
            raise CorpusError(f"{path}:{lineno}: expected 'start end label', got {line!r}")
        try:
            start, end = int(parts[0]), int(parts[1])
        except ValueError:
            raise CorpusError(f"{path}:{lineno}: times must be integers in 100 ns units, got {line!r}") from None
        phones.append(Phone(start / HTK_UNITS_PER_S, end / HTK_UNITS_PER_S, parts[2]))
    return phones


def write_lab(path: str | os.PathLike, phones: list[Phone]) -> None:
    lines = [f"{round(p.start * HTK_UNITS_PER_S)} {round(p.end * HTK_UNITS_PER_S)} {p.label}" for p in phones]
    Path(path).write_text("\n".join(lines) + "\n")


def parse_fps(value) -> Fraction:
    """The exact video rate of corpus.json's ``fps``: a number (25, 29.97) or a ratio string ("30000/1001")."""
    try:
        fps = Fraction(value) if not isinstance(value, float) else Fraction(value).limit_denominator(1001)
    except (TypeError, ValueError, ZeroDivisionError):
        raise CorpusError(f"fps={value!r} must be a positive number or a ratio such as '30000/1001'") from None
    if isinstance(value, bool) or fps <= 0:
        raise CorpusError(f"fps={value!r} must be a positive number or a ratio such as '30000/1001'")
    return fps


def fps_to_json(fps: Fraction):
    """corpus.json's form of a video rate: an int when whole (25), else the exact ratio ("30000/1001")."""
    fps = Fraction(fps)
    return int(fps) if fps.denominator == 1 else f"{fps.numerator}/{fps.denominator}"


def speech_span(phones: list[Phone]) -> tuple[float, float]:
    """(start, end) in seconds from the start of the first to the end of the last non-``sil`` phone."""
    speech = [p for p in phones if p.label != "sil"]
    if not speech:
        raise CorpusError("no speech phones (everything is 'sil')")
    return speech[0].start, speech[-1].end


REST_GUARD_S = 0.1  # s: frames this close to the speech are left out of the rest (the lips may be moving already)


def rest_frames(phones: list[Phone], n_frames: int, fps: float) -> np.ndarray:
    """(n_frames,) bool: the video frames at rest, whose time ``k / fps`` lies in the leading or trailing
    silence, at least ``REST_GUARD_S`` from the speech span (nearer where that leaves none; the first and last
    frames where the silences hold no frame at all). A sentence's reference face is taken from them."""
    start, end = speech_span(phones)
    t = np.arange(n_frames) / fps
    for guard in (REST_GUARD_S, 0.0):
        rest = (t < start - guard) | (t >= end + guard)
        if rest.any():
            return rest
    rest = np.zeros(n_frames, bool)
    rest[[0, -1]] = True
    return rest


def lip_opening(landmarks: np.ndarray, names: list[str]) -> np.ndarray:
    """(frames,) how far the lips are apart, in mouth widths: the distance between the centroids of the
    ``inner_lip_upper_*`` and the ``inner_lip_lower_*`` points over the distance between
    ``outer_lip_left_corner`` and ``outer_lip_right_corner``.

    Parameters
    ----------
    landmarks : np.ndarray [shape=(frames, points, 2)], px
    names : the points' names, in order (``corpus.json``'s ``landmark_names``)
    """
    lm = np.asarray(landmarks, np.float64)
    upper = [i for i, n in enumerate(names) if n.startswith("inner_lip_upper_")]
    lower = [i for i, n in enumerate(names) if n.startswith("inner_lip_lower_")]
    if not upper or not lower or "outer_lip_left_corner" not in names or "outer_lip_right_corner" not in names:
        raise CorpusError("the landmark names have no inner_lip_upper_*, inner_lip_lower_*, outer_lip_left_corner "
                          "and outer_lip_right_corner points to measure a lip opening by")
    gap = np.linalg.norm(lm[:, lower].mean(1) - lm[:, upper].mean(1), axis=-1)
    width = np.linalg.norm(lm[:, names.index("outer_lip_right_corner")] - lm[:, names.index("outer_lip_left_corner")], axis=-1)
    return gap / np.maximum(width, 1e-9)


class Corpus:
    """Read access to a corpus folder. Checking it is :func:`synthesis.corpus.check.check_corpus`."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        meta_path = self.root / "corpus.json"
        if not meta_path.is_file():
            raise CorpusError(f"{meta_path}: missing (is {self.root} a corpus?)")
        try:
            self.meta = json.loads(meta_path.read_text())
        except json.JSONDecodeError as exc:
            raise CorpusError(f"{meta_path}: not valid JSON ({exc})") from exc

    @property
    def frame_rate(self) -> Fraction:
        """The exact video rate (30000/1001 for NTSC video): use it where frame times must not drift."""
        return parse_fps(self.meta["fps"])

    @property
    def fps(self) -> int | float:
        """The video rate as a number for arithmetic: an int when whole (25, 30), else a float (29.97...)."""
        fps = self.frame_rate
        return int(fps) if fps.denominator == 1 else float(fps)

    @property
    def audio_rate(self) -> int:
        return int(self.meta["audio_rate"])

    @property
    def name(self) -> str:
        return str(self.meta.get("name", self.root.name))

    def ids(self, split: str | None = None) -> list[str]:
        """Utterance ids of one split, or of all splits (train, val, test order) when ``split`` is None."""
        s = self.meta["split"]
        if split is None:
            return [u for name in SPLITS for u in s.get(name, [])]
        if split not in SPLITS:
            raise CorpusError(f"split={split!r} must be one of {SPLITS}")
        return list(s.get(split, []))

    def path(self, utt: str, name: str) -> Path:
        return self.root / utt / name

    def phones(self, utt: str) -> list[Phone]:
        return read_lab(self.path(utt, "phones.lab"))

    def text(self, utt: str) -> str:
        return self.path(utt, "text.txt").read_text().strip()

    def audio(self, utt: str) -> tuple[np.ndarray, int]:
        from synthesis.media import read_audio

        return read_audio(self.path(utt, "audio.wav"))

    def landmarks(self, utt: str) -> np.ndarray:
        return np.load(self.path(utt, "landmarks.npy"))

    def mfcc(self, utt: str) -> np.ndarray:
        return np.load(self.path(utt, "mfcc.npy"))

    def visual(self, utt: str) -> np.ndarray:
        return np.load(self.path(utt, "visual.npy"))

    @property
    def aam_path(self) -> Path:
        return self.root / "aam.npz"


def choose_sentences(corpus: Corpus, n: int, seed: int) -> list[str]:
    """``n`` test utterances drawn at random with ``seed`` (all of them when the split is smaller), in split order."""
    test = corpus.ids("test")
    if not test:
        raise CorpusError(f"{corpus.root}: the test split is empty")
    if n < 1:
        raise CorpusError(f"--sentences={n} must be at least 1")
    chosen = set(random.Random(seed).sample(test, min(n, len(test))))
    return [u for u in test if u in chosen]
