"""The lip-sync judge (issue 22): windows, normalisation, offsets and their sign, refusals, the file, the CLI.

The judges here are trained on the tiny demo-talker corpus (4 training sentences, 1 validation, 1 test):
enough to read a held-out sentence's shifted sound within a frame.
"""
import json

import numpy as np
import pytest
import torch

from synthesis.corpus import Corpus
from synthesis.judge import (
    Judge,
    JudgeError,
    SyncScore,
    TrainConfig,
    delay_audio,
    train_judge,
)
from synthesis.judge.features import normalise_lips, window_layout
from synthesis.media import read_video_frames, write_mp4

FRAME_MS = 1000 / 30  # the demo talker's frames


@pytest.fixture(scope="module")
def corpus(tiny_features):
    return Corpus(tiny_features)


@pytest.fixture(scope="module")
def judge(corpus):
    torch.manual_seed(0)
    return train_judge(corpus, train_config=TrainConfig(epochs=40, landmarks="corpus"), progress=False)


@pytest.fixture(scope="module")
def judge_file(judge, tmp_path_factory):
    path = tmp_path_factory.mktemp("judge") / "judge.pt"
    judge.save(path)
    return path


@pytest.fixture(scope="module")
def tracked_judge_file(corpus, tmp_path_factory):
    """A judge trained on the demo talker's landmarks.npy and on the lips the importer's tracker finds in its
    videos (the default for a corpus not imported): it reads both, and videos as offset_video sees them."""
    path = tmp_path_factory.mktemp("tracked_judge") / "judge.pt"
    train_judge(corpus, train_config=TrainConfig(epochs=40), progress=False).save(path)
    return path


def held_out(corpus):
    return corpus.ids("val")[0]


def test_five_frame_windows_at_25_fps_take_the_20_mfcc_frames_centred_on_them():
    from fractions import Fraction

    # 3 s: 75 video frames, 300 MFCC frames. Window j covers frames j..j+4, centred at (j + 2) / 25 s =
    # MFCC frame 4j + 8; its 20 MFCC frames start at 4j - 2: audio windows exist for j = 1 .. 70.
    lay = window_layout(75, 300, visual_window=5, audio_window=20, fps=Fraction(25), mfcc_rate=Fraction(100),
                        reach=15)
    assert (lay.n_visual, lay.audio_lo, lay.audio_hi) == (71, 1, 71)
    assert lay.audio_start[0] == 2 and lay.audio_start[-1] == 278 and np.all(np.diff(lay.audio_start) == 4)
    # only overlapping windows: in sync k = 1..70; sound 15 frames later k = 0..55; earlier k = 16..70
    assert len(lay.pairs(0)) == 70 and lay.pairs(15).tolist() == list(range(56))
    assert lay.pairs(-15).tolist() == list(range(16, 71))


def test_lip_shapes_are_the_same_whatever_the_head_position_size_and_roll(corpus):
    names = corpus.meta["landmark_names"]
    lm = corpus.landmarks(held_out(corpus)).astype(np.float64)
    lips = [n for n in names if "lip" in n]
    rng = np.random.default_rng(0)
    angle = rng.uniform(-0.2, 0.2, len(lm))[:, None]  # a head that rolls and moves frame by frame
    rot = np.stack([np.concatenate([np.cos(angle), -np.sin(angle)], 1),
                    np.concatenate([np.sin(angle), np.cos(angle)], 1)], 1)
    moved = 1.7 * np.einsum("fij,fpj->fpi", rot, lm) + rng.uniform(-50, 50, (len(lm), 1, 2))
    a, b = normalise_lips(lm, names, lips), normalise_lips(moved, names, lips)
    assert a.shape == (len(lm), 40)
    np.testing.assert_allclose(a, b, atol=1e-4)
    assert np.abs(a).max() > 0.01  # the lips do move


def test_delay_audio_pads_silence_at_the_start_and_keeps_the_length():
    x = np.arange(1, 11, dtype=np.float32)
    assert delay_audio(x, 1000, 3).tolist() == [0, 0, 0, 1, 2, 3, 4, 5, 6, 7]
    assert delay_audio(x, 1000, -3).tolist() == [4, 5, 6, 7, 8, 9, 10, 0, 0, 0]


def test_a_sound_made_late_reads_as_a_positive_offset_and_early_as_negative(corpus, judge):
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    n = int(0.2 * rate)
    late = np.concatenate([np.zeros(n, audio.dtype), audio[:-n]])  # silence padded at the start, end trimmed
    early = np.concatenate([audio[n:], np.zeros(n, audio.dtype)])
    assert judge.offset(lm, late, rate, corpus.fps).offset_ms > 0
    assert judge.offset(lm, early, rate, corpus.fps).offset_ms < 0


@pytest.mark.parametrize("shift_ms", [-200, -100, 0, 100, 200])
def test_a_held_out_sentences_shifted_sound_is_read_within_a_frame(corpus, judge, shift_ms):
    for utt in corpus.ids("val") + corpus.ids("test"):
        lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
        score = judge.offset(lm, delay_audio(audio, rate, shift_ms), rate, corpus.fps, where=utt)
        assert abs(score.offset_ms - shift_ms) <= FRAME_MS + 1e-6, (utt, score)
        assert score.offset_ms == pytest.approx(score.offset_frames * FRAME_MS)
        assert len(score.distances) == 31 and score.distance == pytest.approx(min(score.distances))
        assert score.confidence == pytest.approx(np.median(score.distances) - min(score.distances))


def test_landmarks_in_another_order_are_read_by_their_names(corpus, judge):
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    names = corpus.meta["landmark_names"]
    order = np.random.default_rng(1).permutation(len(names))
    a = judge.offset(lm, audio, rate, corpus.fps)
    b = judge.offset(lm[:, order], audio, rate, corpus.fps, landmark_names=[names[i] for i in order])
    assert a == b


def test_landmarks_at_another_frame_rate_are_resampled_to_the_judges(corpus, judge):
    from synthesis.judge.features import resample_landmarks

    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    lm60 = resample_landmarks(lm, 30, 60)
    assert len(lm60) == 2 * len(lm)
    np.testing.assert_allclose(lm60[::2], lm, atol=1e-4)
    shifted = delay_audio(audio, rate, 200)
    assert judge.offset(lm60, shifted, rate, 60).offset_ms == judge.offset(lm, shifted, rate, 30).offset_ms


def test_lips_are_tracked_too_unless_the_corpus_says_its_landmarks_are_the_trackers(corpus):
    from synthesis.judge.training import landmark_source

    assert landmark_source(corpus) == "both"  # the demo talker: the renderer's points
    imported = Corpus(corpus.root)
    imported.meta = {**corpus.meta, "build": {"landmarks": "dlib 68-point iBUG predictor ..."}}
    assert landmark_source(imported) == "corpus" and landmark_source(imported, "tracked") == "tracked"
    with pytest.raises(ValueError, match="landmarks='pixels' must be one of"):
        landmark_source(corpus, "pixels")


def test_the_judge_file_carries_everything_offset_needs(corpus, judge_file):
    from synthesis.features.aam import aam_hash

    state = torch.load(judge_file, map_location="cpu", weights_only=True)
    assert state["kind"] == "judge" and state["format"] == 1
    assert state["aam_hash"] == aam_hash(corpus.aam_path) != ""
    assert state["fps"] == 30 and state["landmark_names"] == corpus.meta["landmark_names"]
    assert state["config"]["visual_window"] == 5 and state["config"]["audio_window"] == 17  # 5 / 30 s at 100 Hz
    assert state["frontend"]["log_floor"] == 1e-4 and state["frontend"]["n_ceps"] == 13
    norm = state["normalisation"]
    assert len(norm["lips"]) == 20 and all("lip" in n for n in norm["lips"])
    assert "median mouth width" in norm["method"]
    assert len(norm["lip_std"]) == 40 and len(norm["mfcc_mean"]) == 13
    assert state["train_clips"] == 4 and state["val_clips"] == 1 and state["n_parameters"] > 0
    assert state["train_config"]["landmarks"] == "corpus"


def test_a_saved_judge_loads_and_scores_identically(corpus, judge, judge_file):
    loaded = Judge.load(judge_file)
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    args = (lm, delay_audio(audio, rate, 100), rate, corpus.fps)
    assert loaded.offset(*args) == judge.offset(*args)
    assert loaded.aam_hash == judge.aam_hash and loaded.n_parameters == judge.n_parameters


def test_a_file_that_is_not_a_judge_is_refused_by_name(tmp_path):
    other = tmp_path / "swdnn.pt"
    torch.save({"kind": "swdnn", "format": 1}, other)
    with pytest.raises(JudgeError, match=r"swdnn.pt: not a judge file \(kind 'swdnn', expected 'judge'\)"):
        Judge.load(other)
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    with pytest.raises(JudgeError, match=r"notes.pt: not a judge file"):
        Judge.load(text)
    with pytest.raises(JudgeError, match=r"missing.pt: no such judge file"):
        Judge.load(tmp_path / "missing.pt")


def test_a_clip_too_short_is_refused_by_name(corpus, judge):
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    need = judge.min_frames
    assert 5 + 15 < need <= 5 + 30
    with pytest.raises(JudgeError, match=rf"^{utt}: too short: {need - 1} frames .* needs {need} "):
        judge.offset(lm[:need - 1], audio[:int((need - 1) / 30 * rate)], rate, 30, where=utt)
    judge.offset(lm[:need], audio[:int(need / 30 * rate) + 1], rate, 30, where=utt)  # just long enough


def test_a_silent_clip_is_refused_by_name(corpus, judge):
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    with pytest.raises(JudgeError, match=rf"^{utt}: silent: the loudest 20 ms of sound is digital silence"):
        judge.offset(lm, np.zeros_like(audio), rate, corpus.fps, where=utt)
    with pytest.raises(JudgeError, match=r"silent: the loudest 20 ms of sound is -80 dBFS \(below -60 dBFS\)"):
        judge.offset(lm, np.full_like(audio, 1e-4), rate, corpus.fps, where=utt)


def test_videos_that_cannot_be_judged_are_refused_by_name(tmp_path, corpus, judge):
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a video at all" * 100)
    with pytest.raises(JudgeError, match=r"garbage.mp4: not a playable video"):
        judge.offset_video(garbage)
    with pytest.raises(JudgeError, match=r"nothing.mp4: no such file"):
        judge.offset_video(tmp_path / "nothing.mp4")
    frames = read_video_frames(corpus.path(held_out(corpus), "video.mp4"))
    mute = tmp_path / "mute.mp4"
    write_mp4(mute, frames, fps=30)
    with pytest.raises(JudgeError, match=r"mute.mp4: no sound \(the file has no audio stream\)"):
        judge.offset_video(mute)
    silent = tmp_path / "silent.mp4"
    write_mp4(silent, frames, fps=30, audio=np.zeros(44100 * len(frames) // 30, np.float32), rate=44100)
    with pytest.raises(JudgeError, match=r"silent.mp4: silent"):
        judge.offset_video(silent)
    short = tmp_path / "short.mp4"
    write_mp4(short, frames[:10], fps=30, audio=0.3 * np.sin(np.arange(14700) * 0.05), rate=44100)
    with pytest.raises(JudgeError, match=r"short.mp4: too short: 10 frames"):
        judge.offset_video(short)


@pytest.mark.slow
def test_a_video_without_a_face_is_refused_by_name(tmp_path, judge):
    grey = tmp_path / "grey.mp4"
    write_mp4(grey, np.full((40, 64, 64, 3), 128, np.uint8), fps=30,
              audio=0.3 * np.sin(np.arange(58800) * 0.05).astype(np.float32), rate=44100)
    with pytest.raises(JudgeError, match=r"grey.mp4: no face found in any of the 40 frames"):
        judge.offset_video(grey)


@pytest.mark.slow
def test_a_judge_trained_on_both_lips_reads_the_renderers_points_too(corpus, tracked_judge_file):
    judge = Judge.load(tracked_judge_file)
    assert judge.train_config.landmarks == "both"
    utt = held_out(corpus)
    lm, (audio, rate) = corpus.landmarks(utt), corpus.audio(utt)
    for shift_ms in (-200, 200):
        score = judge.offset(lm, delay_audio(audio, rate, shift_ms), rate, corpus.fps)
        assert abs(score.offset_ms - shift_ms) <= FRAME_MS + 1e-6


@pytest.mark.slow
def test_judge_offset_json_reads_a_shifted_video_and_names_the_clip_it_cannot_read(
        tmp_path, corpus, tracked_judge_file, capsys):
    from synthesis.cli import main

    utt = held_out(corpus)
    audio, rate = corpus.audio(utt)
    frames = read_video_frames(corpus.path(utt, "video.mp4"))
    late = tmp_path / "late.mp4"
    write_mp4(late, frames, fps=30, audio=delay_audio(audio, rate, 200), rate=rate)
    broken = tmp_path / "broken.mp4"
    broken.write_bytes(b"\x00" * 1000)
    assert main(["judge", "offset", str(tracked_judge_file), str(late), str(broken), "--json"]) == 1
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert len(lines) == 1
    row = json.loads(lines[0])
    assert list(row) == ["clip", "offset_ms", "confidence", "distance"] and row["clip"] == str(late)
    assert abs(row["offset_ms"] - 200) <= FRAME_MS + 1e-6 and row["confidence"] > 0 and 0 < row["distance"] < 2
    errors = err.strip().splitlines()
    assert len(errors) == 1 and errors[0].startswith(f"{broken}: not a playable video")

    assert main(["judge", "offset", str(tracked_judge_file), str(late)]) == 0
    out, _ = capsys.readouterr()
    assert out.startswith(f"{late}: offset +") and "(sound late), LSE-C " in out


def test_judge_train_writes_a_judge_file_that_offset_reads(tmp_path, corpus, capsys):
    from synthesis.cli import main

    out = tmp_path / "j.pt"
    assert main(["judge", "train", str(corpus.root), "--out", str(out), "--epochs", "2", "--landmarks", "corpus"]) == 0
    assert "parameters" in capsys.readouterr().out
    judge = Judge.load(out)
    assert len(judge.history_) == 2
    utt = held_out(corpus)
    assert isinstance(judge.offset(corpus.landmarks(utt), *corpus.audio(utt), corpus.fps), SyncScore)


def test_a_judge_refuses_the_aam_of_another_corpus():
    from types import SimpleNamespace

    judge = Judge(aam_hash="0123456789abcdef")
    judge.check_aam(SimpleNamespace(hash="0123456789abcdef"), "mine")  # its own: accepted
    with pytest.raises(JudgeError, match=r"theirs: the judge was trained on another corpus \(AAM hash 0123456789ab, "
                                         r"this corpus's fedcba987654\)"):
        judge.check_aam(SimpleNamespace(hash="fedcba9876543210"), "theirs")
    Judge().check_aam(SimpleNamespace(hash="fedcba9876543210"), "no hash recorded")  # nothing to check against
