import numpy as np
import pytest

from synthesis import media


def _frames(n=30, size=64):
    fr = np.zeros((n, size, size, 3), np.uint8)
    for i in range(n):
        fr[i, :, (i * 2) % size] = 255
    return fr


def test_mp4_holds_h264_and_aac_starting_together(tmp_path):
    rate = 44100
    audio = (0.3 * np.sin(2 * np.pi * 440 * np.arange(rate) / rate)).astype(np.float32)
    n = media.write_mp4(tmp_path / "c.mp4", _frames(), fps=30, audio=audio, rate=rate)
    info = media.probe_mp4(tmp_path / "c.mp4")
    assert n == 30 and info.frames == 30
    assert (info.video_codec, info.pix_fmt, info.audio_codec) == ("h264", "yuv420p", "aac")
    assert abs(info.audio_start_s - info.video_start_s) <= 1 / 30


def test_a_failed_write_leaves_no_file(tmp_path):
    with pytest.raises(media.MediaError, match="must be even"):
        media.write_mp4(tmp_path / "c.mp4", _frames(size=63), fps=30)
    assert list(tmp_path.iterdir()) == []


def test_wav_round_trip_and_stereo_mixdown(tmp_path):
    stereo = np.stack([np.linspace(-0.5, 0.5, 1000), np.zeros(1000)], axis=1)
    media.write_wav(tmp_path / "a.wav", stereo, 16000)
    samples, rate = media.read_audio(tmp_path / "a.wav")
    assert rate == 16000 and samples.shape == (1000, 2)
    np.testing.assert_allclose(media.mono(samples), stereo.mean(axis=1), atol=1e-4)


def test_a_file_that_is_not_audio_is_refused_by_name(tmp_path):
    bad = tmp_path / "notes.wav"
    bad.write_text("hello")
    with pytest.raises(media.MediaError, match="notes.wav"):
        media.read_audio(bad)


def test_frame_count_rounds_to_the_nearest_frame():
    assert media.frame_count(1.0, 30) == 30
    assert media.frame_count(1.02, 30) == 31
    assert media.frame_count(0.98, 30) == 29


def test_files_written_atomically_are_ordinary_readable_files(tmp_path):
    import os
    import stat

    media.write_wav(tmp_path / "a.wav", np.zeros(100), 16000)
    mode = stat.S_IMODE(os.stat(tmp_path / "a.wav").st_mode)
    assert mode & stat.S_IRGRP and mode & stat.S_IROTH
