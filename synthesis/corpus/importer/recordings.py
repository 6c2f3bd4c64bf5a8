"""Finding a talker's recordings in a folder, and decoding one onto the corpus's time line.

A recording is a video file; its transcript and any separate sound file are found by the file stem
(``bbaf2n.mpg`` + ``bbaf2n.align``; ``take1.mp4`` + ``take1.wav`` + ``take1.txt``), anywhere under the
source folder. The stem is the utterance id.

Decoding puts sound and picture on one time line, the corpus's: video frame k shows time k / fps of the
audio (sample 0 of ``audio.wav`` is the instant of the first frame). The streams are aligned by their start
times, so a camera whose sound starts 40 ms after its picture gets 40 ms of silence in front. A video of
variable frame rate (phones, browsers) is resampled to a constant rate: each output frame k is the input
frame on screen at time k / fps.
"""
from __future__ import annotations

import os
from collections import defaultdict
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

VIDEO_EXTS = (".mpg", ".mpeg", ".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi")
AUDIO_EXTS = (".wav", ".flac", ".mp3", ".m4a", ".aac", ".ogg", ".opus", ".mp2")
TRANSCRIPT_EXTS = (".txt", ".align", ".textgrid", ".lab")
#: frame intervals further than this from 1 / fps make a video variable-rate (share of a frame)
VFR_TOLERANCE = 0.25
SILENT_RMS = 1e-4  # an audio track whose RMS is below this (about -80 dB re full scale) holds no sound


class RecordingError(ValueError):
    """A recording that cannot be imported; the message is ``FILE: reason``."""


@dataclass(frozen=True)
class Recording:
    stem: str  # the utterance id
    video: Path
    audio: Path | None = None  # a separate sound file of the same stem
    transcript: Path | None = None


@dataclass
class Decoded:
    frames: np.ndarray  # (n, h, w, 3) uint8 RGB, at constant rate ``fps``
    fps: Fraction  # exact video rate
    audio: np.ndarray  # (samples,) float32 mono; sample 0 is the instant of frame 0
    rate: int  # Hz
    notes: list[str] = field(default_factory=list)  # what was done to the recording (VFR resampled, ...)


def find_recordings(src: str | os.PathLike, *, exclude: Path | None = None) -> tuple[list[Recording], list[tuple[Path, str]]]:
    """Recordings under ``src`` (recursively), sorted by stem, and the refused ``(file, reason)`` pairs.

    Two videos with one stem are refused by name (their utterance id would be ambiguous), as are two
    transcripts or two sound files of one stem. ``exclude``: a folder not to search (the output corpus).
    """
    src = Path(src)
    by_kind: dict[str, dict[str, list[Path]]] = {k: defaultdict(list) for k in ("video", "audio", "transcript")}
    exclude = exclude.resolve() if exclude is not None else None
    for path in sorted(src.rglob("*")):
        if not path.is_file() or path.name.startswith("."):
            continue
        if exclude is not None and exclude in path.resolve().parents:
            continue
        ext = path.suffix.lower()
        kind = ("video" if ext in VIDEO_EXTS else "audio" if ext in AUDIO_EXTS
                else "transcript" if ext in TRANSCRIPT_EXTS else None)
        if kind:
            by_kind[kind][path.stem].append(path)
    recordings, refused = [], []
    for stem in sorted(by_kind["video"]):
        videos = by_kind["video"][stem]
        if len(videos) > 1:
            for v in videos:
                refused.append((v, f"duplicate stem {stem!r}: {len(videos)} recordings share it "
                                   f"({', '.join(str(x) for x in videos)}); rename one"))
            continue
        extra = {}
        for kind in ("audio", "transcript"):
            found = by_kind[kind].get(stem, [])
            if len(found) > 1:
                refused.append((videos[0], f"{len(found)} {kind} files of stem {stem!r} "
                                           f"({', '.join(str(x) for x in found)}); keep one"))
                break
            extra[kind] = found[0] if found else None
        else:
            recordings.append(Recording(stem, videos[0], extra["audio"], extra["transcript"]))
    return recordings, refused


def decode(rec: Recording) -> Decoded:
    """Decode a recording's frames and sound onto one time line; :class:`RecordingError` if it cannot be."""
    import av

    from synthesis.media import mono

    path = rec.video
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise RecordingError(f"{path}: no video stream")
            v = c.streams.video[0]
            fps = _stream_rate(v)
            if fps is None:
                raise RecordingError(f"{path}: the video stream declares no frame rate and its timestamps give none")
            frames, times = [], []
            for f in c.decode(v):
                frames.append(f.to_ndarray(format="rgb24"))
                times.append(float(f.time) if f.time is not None else None)
            start = _start_s(v)
    except RecordingError:
        raise
    except Exception as exc:  # PyAV raises many classes; the user needs the file and the reason
        raise RecordingError(f"{path}: does not decode ({exc})") from exc
    if not frames:
        raise RecordingError(f"{path}: the video stream holds no frames")

    notes = []
    frames, fps, first_s, note = _constant_rate(np.stack(frames), times, fps, start)
    if note:
        notes.append(note)
    sound_path = rec.audio or path
    audio, rate, audio_start = _read_sound(sound_path, separate=rec.audio is not None)
    audio = mono(audio)
    if float(np.sqrt(np.mean(audio.astype(np.float64) ** 2))) < SILENT_RMS:
        raise RecordingError(f"{sound_path}: no sound (the audio track is silent)")
    # sample 0 of the corpus audio is the instant of frame 0
    shift = int(round((audio_start - first_s) * rate))
    if shift > 0:
        audio = np.concatenate([np.zeros(shift, np.float32), audio])
        notes.append(f"sound starts {shift / rate * 1000:.0f} ms after the picture: padded with silence")
    elif shift < 0:
        audio = audio[-shift:]
        notes.append(f"sound starts {-shift / rate * 1000:.0f} ms before the picture: trimmed")
    frames, audio = _same_length(frames, fps, audio, rate, path)
    return Decoded(frames, fps, audio, rate, notes)


def _stream_rate(v) -> Fraction | None:
    for rate in (v.average_rate, v.guessed_rate, v.base_rate):
        if rate:
            rate = Fraction(rate)
            # 29.97 stored as 2997/100 or 30000/1001 is the same NTSC rate: keep the exact ratio
            return rate.limit_denominator(1001)
    return None


def _start_s(stream) -> float:
    return float(stream.start_time * stream.time_base) if stream.start_time is not None else 0.0


def _constant_rate(frames: np.ndarray, times: list, fps: Fraction, start: float):
    """(frames at constant rate, fps, time of frame 0 s, note or None) from decoded frames and their times."""
    t = np.array([np.nan if x is None else x for x in times], np.float64)
    if len(t) < 2 or np.isnan(t).any() or not (np.diff(t) > 0).all():
        # no usable timestamps (some muxers write none, or one for all): the frames are at the declared rate
        return frames, fps, start, None
    step = np.diff(t)
    if np.abs(step * float(fps) - 1).max() <= VFR_TOLERANCE:
        return frames, fps, float(t[0]), None
    # variable frame rate: frame k is the input frame on screen at t0 + k / fps
    rate = Fraction(len(t) - 1, 1) / Fraction(t[-1] - t[0]).limit_denominator(1_000_000)
    fps = fps if abs(float(fps) - float(rate)) / float(rate) < 0.05 else Fraction(round(float(rate) * 1000), 1000)
    n = int(np.floor((t[-1] - t[0]) * float(fps))) + 1
    idx = np.searchsorted(t, t[0] + np.arange(n) / float(fps) + 1e-6, side="right") - 1
    note = (f"variable frame rate ({1 / step.max():.1f} to {1 / step.min():.1f} fps): resampled to a constant "
            f"{float(fps):g} fps")
    return frames[idx], fps, float(t[0]), note


def _read_sound(path: Path, *, separate: bool) -> tuple[np.ndarray, int, float]:
    """(samples, rate, start time s) of the first audio stream of ``path``."""
    import av

    from synthesis.media import _to_float32

    try:
        with av.open(str(path)) as c:
            if not c.streams.audio:
                raise RecordingError(f"{path}: no sound (no audio stream, and no separate sound file of stem "
                                     f"{path.stem!r})" if not separate else f"{path}: no audio stream")
            a = c.streams.audio[0]
            start, chunks, first = _start_s(a), [], None
            for frame in c.decode(a):
                if first is None and frame.time is not None:
                    first = float(frame.time)
                x = frame.to_ndarray()
                x = x.T if frame.format.is_planar else x.reshape(-1, len(frame.layout.channels))
                chunks.append(_to_float32(x))
            rate = a.codec_context.sample_rate
    except RecordingError:
        raise
    except Exception as exc:
        raise RecordingError(f"{path}: the sound does not decode ({exc})") from exc
    if not chunks or sum(len(x) for x in chunks) == 0:
        raise RecordingError(f"{path}: no sound (the audio stream is empty)")
    return np.concatenate(chunks), int(rate), first if first is not None else start


def _same_length(frames, fps: Fraction, audio, rate: int, path: Path):
    """Cut the longer stream so that the frames are exactly ``frame_count`` of the audio's duration."""
    from synthesis.media import frame_count

    n = frame_count(len(audio) / rate, fps)
    if n < 1:
        raise RecordingError(f"{path}: no sound (the audio lasts {len(audio) / rate:.3f} s, less than a frame)")
    if n < len(frames):
        frames = frames[:n]
    elif n > len(frames):
        audio = audio[: int(round(len(frames) / fps * rate))]
    return frames, audio
