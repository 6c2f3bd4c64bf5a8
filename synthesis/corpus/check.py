"""``python -m synthesis corpus check DIR``: every way a folder breaks the corpus format, with file and reason.

What is checked (see :mod:`synthesis.corpus` and docs/corpus.md):

- ``corpus.json``: present, valid JSON, with ``fps``, ``audio_rate``, ``landmark_names`` and a ``split``
  of ``train``/``val``/``test`` lists; no utterance id twice; every id names an utterance folder;
- per utterance: every file present (``articulators.npz`` only for demo-talker builds); the audio
  readable; the video a readable H.264 MP4; ``landmarks.npy`` of shape (frames, landmarks, 2);
- landmark frames, video frames and the audio duration agree within one frame
  (:func:`synthesis.media.frame_count` of the audio duration is the reference);
- ``phones.lab``: readable, labels in the phone set, no overlaps, no gaps, covering the audio from 0 to
  its end (within one frame); ``words.lab`` where present likewise, with lowercase words.
"""
from __future__ import annotations

import json
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synthesis.corpus import PHONE_SET, SPLITS, CorpusError, parse_fps, read_lab
from synthesis.media import MediaError, frame_count, probe_mp4, read_audio

REQUIRED_FILES = ("audio.wav", "video.mp4", "landmarks.npy", "phones.lab", "text.txt")
DEMO_FILES = ("articulators.npz",)
LABEL_TOLERANCE_S = 1e-4  # HTK times are 100 ns integers: boundaries this close count as touching


@dataclass(frozen=True)
class Problem:
    path: Path
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: {self.reason}"


@dataclass(frozen=True)
class Summary:
    utterances: int
    split_sizes: dict[str, int]
    audio_s: float


def check_corpus(root, *, progress: bool = False) -> tuple[list[Problem], Summary | None]:
    """Check a corpus folder; returns (problems, summary). The summary is None when corpus.json is unusable."""
    root = Path(root)
    meta_path = root / "corpus.json"
    if not root.is_dir():
        return [Problem(root, "no such folder")], None
    if not meta_path.is_file():
        return [Problem(meta_path, "missing (every corpus has one: name, fps, audio_rate, landmark_names, split)")], None
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        return [Problem(meta_path, f"not valid JSON ({exc})")], None
    problems: list[Problem] = []
    if not isinstance(meta, dict):
        return [Problem(meta_path, "must hold a JSON object")], None
    for key in ("fps", "audio_rate", "landmark_names", "split"):
        if key not in meta:
            problems.append(Problem(meta_path, f"no {key!r} entry"))
    if problems:
        return problems, None
    try:
        fps = parse_fps(meta["fps"])
    except CorpusError as exc:
        return [Problem(meta_path, str(exc))], None
    n_points = len(meta["landmark_names"]) if isinstance(meta["landmark_names"], list) else None
    if n_points is None:
        problems.append(Problem(meta_path, "landmark_names must be a list of names"))
    split = meta["split"]
    if not isinstance(split, dict) or any(not isinstance(split.get(s, []), list) for s in SPLITS):
        return problems + [Problem(meta_path, "split must map train, val and test to lists of utterance ids")], None
    for name in split:
        if name not in SPLITS:
            problems.append(Problem(meta_path, f"split {name!r} is not one of {', '.join(SPLITS)}"))
    ids = [u for s in SPLITS for u in split.get(s, [])]
    for utt, n in sorted(Counter(ids).items()):
        if n > 1:
            where = [s for s in SPLITS if utt in split.get(s, [])]
            problems.append(Problem(meta_path, f"utterance id {utt!r} appears {n} times (in {', '.join(where)})"))
    demo = str(meta.get("build", {}).get("talker", "")).startswith("demo") if isinstance(meta.get("build"), dict) else False
    seen = set()
    total_s = 0.0
    todo = [u for u in ids if not (u in seen or seen.add(u))]
    if progress:
        from tqdm import tqdm

        todo = tqdm(todo, unit="utt", desc=f"checking {root.name}", file=sys.stderr)
    for utt in todo:
        if not isinstance(utt, str) or not utt or "/" in utt or utt.startswith("."):
            problems.append(Problem(meta_path, f"utterance id {utt!r} is not a folder name"))
            continue
        d = root / utt
        if not d.is_dir():
            problems.append(Problem(d, "named in the split of corpus.json but there is no such utterance folder"))
            continue
        found, dur = check_utterance(d, fps=float(fps), n_points=n_points, demo=demo)
        problems += found
        total_s += dur or 0.0
    summary = Summary(len(seen), {s: len(split.get(s, [])) for s in SPLITS}, total_s)
    return problems, summary


def check_utterance(d: Path, *, fps: float, n_points: int | None, demo: bool) -> tuple[list[Problem], float | None]:
    """Problems of one utterance folder, and its audio duration (s) when the audio is readable."""
    problems = []
    for f in REQUIRED_FILES + (DEMO_FILES if demo else ()):
        if not (d / f).is_file():
            problems.append(Problem(d / f, "missing"))
    duration = None
    if (d / "audio.wav").is_file():
        try:
            samples, rate = read_audio(d / "audio.wav")
            duration = len(samples) / rate
        except MediaError as exc:
            problems.append(Problem(d / "audio.wav", f"unreadable audio ({_reason(exc)})"))
    expected = frame_count(duration, fps) if duration is not None else None

    if (d / "video.mp4").is_file():
        try:
            info = probe_mp4(d / "video.mp4")
            if info.video_codec != "h264":
                problems.append(Problem(d / "video.mp4", f"video codec is {info.video_codec}, expected h264"))
            if expected is not None and abs(info.frames - expected) > 1:
                problems.append(Problem(d / "video.mp4", f"{info.frames} video frames, but the audio "
                                        f"({duration:.3f} s at {fps:g} fps) needs {expected} (off by more than one frame)"))
        except MediaError as exc:
            problems.append(Problem(d / "video.mp4", f"unreadable video ({_reason(exc)})"))

    if (d / "landmarks.npy").is_file():
        try:
            lm = np.load(d / "landmarks.npy", allow_pickle=False)
        except Exception as exc:  # numpy raises ValueError, OSError, EOFError, ... on damaged files
            problems.append(Problem(d / "landmarks.npy", f"unreadable ({exc})"))
        else:
            if lm.ndim != 3 or lm.shape[2] != 2 or (n_points is not None and lm.shape[1] != n_points):
                want = f"(frames, {n_points if n_points is not None else 'points'}, 2)"
                problems.append(Problem(d / "landmarks.npy", f"shape {lm.shape}, expected {want}"))
            elif not np.isfinite(lm).all():
                problems.append(Problem(d / "landmarks.npy", "holds NaN or infinite values"))
            elif expected is not None and abs(len(lm) - expected) > 1:
                problems.append(Problem(d / "landmarks.npy", f"{len(lm)} landmark frames, but the audio "
                                        f"({duration:.3f} s at {fps:g} fps) needs {expected} (off by more than one frame)"))

    if (d / "phones.lab").is_file():
        problems += check_labels(d / "phones.lab", duration, tolerance_s=1.0 / fps)
    if (d / "words.lab").is_file():
        problems += check_labels(d / "words.lab", duration, tolerance_s=1.0 / fps, words=True)
    return problems, duration


def check_labels(path: Path, duration: float | None, *, tolerance_s: float, words: bool = False) -> list[Problem]:
    """Problems of an HTK label file: unreadable, unknown labels, overlaps, gaps, not covering the audio.

    ``words``: a word alignment (``words.lab``), whose labels are lowercase words, ``sil`` and ``sp``.
    """
    try:
        phones = read_lab(path)
    except (CorpusError, UnicodeDecodeError) as exc:
        return [Problem(path, f"unreadable labels ({_reason(exc)})")]
    if not phones:
        return [Problem(path, "no labels")]
    problems = []
    if words:
        upper = sorted({p.label for p in phones if p.label != p.label.lower()})
        if upper:
            problems.append(Problem(path, f"words must be lowercase, got {', '.join(upper)}"))
    unknown = [] if words else sorted({p.label for p in phones if p.label not in PHONE_SET})
    if unknown:
        problems.append(Problem(path, f"labels not in the phone set (lowercase ARPAbet without stress digits, sil, "
                                      f"sp): {', '.join(unknown)}"))
    for i, p in enumerate(phones):
        if p.end <= p.start:
            problems.append(Problem(path, f"line {i + 1}: {p.label!r} ends at {p.end:.4f} s, not after its start {p.start:.4f} s"))
        if i:
            prev = phones[i - 1]
            if p.start < prev.end - LABEL_TOLERANCE_S:
                problems.append(Problem(path, f"line {i + 1}: {p.label!r} starts at {p.start:.4f} s, before "
                                              f"{prev.label!r} ends at {prev.end:.4f} s (labels overlap)"))
            elif p.start > prev.end + LABEL_TOLERANCE_S:
                problems.append(Problem(path, f"line {i + 1}: gap from {prev.end:.4f} s to {p.start:.4f} s "
                                              f"between {prev.label!r} and {p.label!r}"))
    if phones[0].start > LABEL_TOLERANCE_S:
        problems.append(Problem(path, f"the labels start at {phones[0].start:.4f} s, not at 0 (they must cover the audio)"))
    if duration is not None and abs(phones[-1].end - duration) > tolerance_s:
        problems.append(Problem(path, f"the labels end at {phones[-1].end:.4f} s but the audio lasts {duration:.4f} s "
                                      f"(they must cover the audio, within one frame)"))
    return problems


def _hms(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _reason(exc: Exception) -> str:
    """The reason part of an error whose message starts with the file name."""
    msg = str(exc)
    return msg.split(": ", 1)[1] if ": " in msg and msg.split(": ", 1)[0].endswith((".wav", ".mp4", ".lab")) else msg


def cmd_check(args) -> int:
    problems, summary = check_corpus(args.corpus, progress=sys.stderr.isatty())
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} problem{'s' * (len(problems) != 1)} in {args.corpus}", file=sys.stderr)
        return 1
    s = summary
    print(f"{args.corpus}: {s.utterances} utterances (train {s.split_sizes['train']}, val {s.split_sizes['val']}, "
          f"test {s.split_sizes['test']}), {_hms(s.audio_s)} of audio: no problems")
    return 0
