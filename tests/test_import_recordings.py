"""Recordings onto the corpus's time line: frame k shows time k / fps of the audio (issue 12).

Videos made here with PyAV: a frame's number is drawn into it as its brightness, so the test can tell
which input frame landed where.
"""
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpus.importer.recordings import (
    Recording,
    RecordingError,
    decode,
    find_recordings,
)


def _write(path: Path, pts_s: list[float], *, rate: Fraction, audio_start_s: float | None = 0.0,
           duration_s: float = 2.0, sr: int = 16000) -> None:
    """A 64x48 video whose frame i (shown at pts_s[i]) has brightness 4 * i, and a 440 Hz tone."""
    import av

    with av.open(str(path), "w") as out:
        vs = out.add_stream("libx264", rate=rate)
        vs.width, vs.height, vs.pix_fmt = 64, 48, "yuv420p"
        vs.time_base = vs.codec_context.time_base = Fraction(1, 90000)
        as_ = out.add_stream("aac", rate=sr) if audio_start_s is not None else None
        if as_ is not None:
            as_.layout = "mono"
            as_.time_base = Fraction(1, sr)
        for i, t in enumerate(pts_s):
            f = av.VideoFrame.from_ndarray(np.full((48, 64, 3), 4 * i, np.uint8), format="rgb24")
            f.pts, f.time_base = round(t * 90000), Fraction(1, 90000)
            for p in vs.encode(f):
                out.mux(p)
        for p in vs.encode():
            out.mux(p)
        if as_ is not None:
            n = int(duration_s * sr)
            tone = (0.3 * np.sin(2 * np.pi * 440 * np.arange(n) / sr)).astype(np.float32)
            start = round(audio_start_s * sr)
            for k in range(0, n, 1024):
                af = av.AudioFrame.from_ndarray(tone[None, k:k + 1024].copy(), format="flt", layout="mono")
                af.sample_rate, af.pts, af.time_base = sr, start + k, Fraction(1, sr)
                for p in as_.encode(af):
                    out.mux(p)
            for p in as_.encode():
                out.mux(p)


def _brightness(frames: np.ndarray) -> np.ndarray:
    return np.round(frames.reshape(len(frames), -1).mean(axis=1) / 4).astype(int)


def test_a_rational_frame_rate_is_kept_exactly(tmp_path):
    rate = Fraction(30000, 1001)
    _write(tmp_path / "ntsc.mp4", [i / rate for i in range(20)], rate=rate, duration_s=20 / float(rate))
    d = decode(Recording("ntsc", tmp_path / "ntsc.mp4"))
    assert d.fps == Fraction(30000, 1001) and len(d.frames) == 20
    assert list(_brightness(d.frames)) == list(range(20))


def test_sound_that_starts_after_the_picture_is_padded_to_frame_zero(tmp_path):
    _write(tmp_path / "late.mp4", [i / 25 for i in range(50)], rate=Fraction(25), audio_start_s=0.2)
    d = decode(Recording("late", tmp_path / "late.mp4"))
    onset = np.flatnonzero(np.abs(d.audio) > 0.05)[0] / d.rate  # the tone starts 0.2 s after frame 0
    assert onset == pytest.approx(0.2, abs=0.03)
    assert any("after the picture" in n for n in d.notes)
    assert len(d.frames) == 50 and len(d.audio) == pytest.approx(2.0 * d.rate, abs=d.rate / 25)


def test_variable_frame_rate_is_resampled_to_a_constant_rate(tmp_path):
    # 25 fps on average, but frames 10-19 come 20 ms apart and 20-24 80 ms apart (a phone's camera)
    times = [i * 0.04 for i in range(10)] + [0.4 + k * 0.02 for k in range(10)] + [0.6 + k * 0.08 for k in range(5)]
    times += [1.0 + k * 0.04 for k in range(25)]
    _write(tmp_path / "vfr.mp4", times, rate=Fraction(25))
    d = decode(Recording("vfr", tmp_path / "vfr.mp4"))
    assert d.fps == 25 and any("variable frame rate" in n for n in d.notes)
    shown = _brightness(d.frames)
    t = np.arange(len(shown)) / 25
    expected = np.searchsorted(times, t + 1e-6, side="right") - 1  # the input frame on screen at k / fps
    assert list(shown) == list(expected)


def test_a_separate_sound_file_of_the_same_stem_is_the_sound(tmp_path):
    from synthesis.media import write_wav

    _write(tmp_path / "take.mp4", [i / 25 for i in range(50)], rate=Fraction(25), audio_start_s=None)
    with pytest.raises(RecordingError, match=r"take\.mp4: no sound \(no audio stream"):
        decode(Recording("take", tmp_path / "take.mp4"))
    write_wav(tmp_path / "take.wav", 0.3 * np.sin(np.arange(32000) / 5), 16000)
    recs, refused = find_recordings(tmp_path)
    assert refused == [] and recs == [Recording("take", tmp_path / "take.mp4", tmp_path / "take.wav", None)]
    d = decode(recs[0])
    assert d.rate == 16000 and len(d.frames) == 50


def test_recordings_are_found_by_stem_and_duplicates_refused_by_name(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for p in ("a/one.mkv", "b/one.mp4", "a/two.mpg", "b/two.align", "three.mov", "three.txt", "three.TextGrid"):
        (tmp_path / p).write_bytes(b"")
    recs, refused = find_recordings(tmp_path)
    assert recs == [Recording("two", tmp_path / "a/two.mpg", None, tmp_path / "b/two.align")]
    reasons = {p.relative_to(tmp_path).as_posix(): why for p, why in refused}
    assert set(reasons) == {"a/one.mkv", "b/one.mp4", "three.mov"}
    assert reasons["a/one.mkv"].startswith("duplicate stem 'one': 2 recordings share it")
    assert reasons["three.mov"].startswith("2 transcript files of stem 'three'")
