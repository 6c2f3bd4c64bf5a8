"""The A/V sync estimate of study bundles: lags known in advance are found; the thresholds are ITU-R
BT.1359's; a shifted sound keeps its length."""
from __future__ import annotations

import numpy as np
import pytest

from synthesis.bundle import estimate_lag, shift_sound, sync_verdict


def talking(lag_s: float, *, seconds=3.0, fps=30, rate=16000, seed=0):
    """Lip opening per frame, and a sound whose loudness follows the opening ``lag_s`` later."""
    rng = np.random.default_rng(seed)
    t_frames = np.arange(int(seconds * fps)) / fps
    knots = np.arange(0, seconds + 0.2, 0.12)  # syllable-rate openings
    opening = np.clip(np.interp(t_frames, knots, rng.uniform(-0.3, 1, len(knots))), 0, None) * 20  # px
    t = np.arange(int(seconds * rate)) / rate
    loudness = np.interp(t - lag_s, t_frames, opening, left=0, right=0) + 0.05
    return (0.05 * loudness * rng.standard_normal(len(t))).astype(np.float32), rate, opening, fps


@pytest.mark.parametrize("lag_ms", [-100, -30, 0, 60, 200, 500])
def test_it_finds_a_known_lag(lag_ms):
    audio, rate, opening, fps = talking(lag_ms / 1000)
    found, r = estimate_lag(audio, rate, opening, fps)
    assert found == pytest.approx(lag_ms, abs=10) and r > 0.5


def test_a_still_face_or_silence_has_no_estimate():
    audio, rate, opening, fps = talking(0)
    assert np.isnan(estimate_lag(audio, rate, np.full_like(opening, 3.0), fps)[0])
    assert np.isnan(estimate_lag(np.zeros_like(audio), rate, opening, fps)[0])


def test_the_thresholds_are_45_ms_early_and_125_ms_late():
    assert [sync_verdict(x) for x in (-46, -45, 0, 125, 126, float("nan"))] == \
        ["sound early", "ok", "ok", "ok", "sound late", "unknown"]


def test_a_shifted_sound_starts_late_and_ends_with_the_picture():
    audio = np.arange(1, 11, dtype=np.float32)
    assert shift_sound(audio, 10, 0.3).tolist() == [0, 0, 0, 1, 2, 3, 4, 5, 6, 7]


def test_a_mouth_moving_later_than_the_truth_has_a_positive_motion_lag():
    from synthesis.bundle import motion_lag

    _, _, opening, fps = talking(0)
    later = np.concatenate([np.full(6, opening[0]), opening[:-6]])  # 6 frames = 200 ms late
    found, r = motion_lag(later, opening, fps)
    assert found == pytest.approx(200, abs=10) and r > 0.9
    assert motion_lag(opening, opening, fps) == pytest.approx((0.0, 1.0))


def test_the_lips_are_timed_on_the_truths_main_motions_not_a_drift_the_model_misses():
    """A truth whose largest lip motion is a slow drift the model follows only loosely (as the demo's first
    lip component): timed on that motion alone the clip would be left untimed; on the truth's two main
    motions it is timed, 100 ms late."""
    from synthesis.bundle import MIN_MOTION_CORRELATION, motion_lag

    fps, n = 30, 120
    t = np.arange(n) / fps
    rng = np.random.default_rng(0)
    speech = np.stack([np.sin(2 * np.pi * 3.1 * t) + 0.5 * np.sin(2 * np.pi * 5.3 * t),
                       np.cos(2 * np.pi * 4.2 * t)], 1)
    drift = 6 * np.cumsum(rng.normal(size=n)) / np.sqrt(n)
    truth = np.column_stack([drift, 2 * speech])  # the drift has the most variance
    late = np.concatenate([np.repeat(speech[:1], 3, 0), speech[:-3]])  # 3 frames = 100 ms late
    model = np.column_stack([0.4 * drift + rng.normal(scale=2.5, size=n), 2 * late])
    assert motion_lag(model[:, 0], truth[:, 0], fps)[1] < MIN_MOTION_CORRELATION
    found, r = motion_lag(model, truth, fps)
    assert found == pytest.approx(100, abs=10) and r > MIN_MOTION_CORRELATION + 0.1


def test_motion_lag_edge_cases():
    """A still clip against a moving truth is untimed; a clip still in one of the truth's motions counts
    that motion as unmatched, not as absent; empty or one-frame clips are untimed."""
    from synthesis.bundle import motion_lag

    fps, t = 30, np.arange(90) / 30
    truth = np.column_stack([2 * np.sin(2 * np.pi * 2 * t), np.cos(2 * np.pi * 3.3 * t)])  # two distinct motions
    assert np.isnan(motion_lag(np.repeat(truth[:1], 90, 0), truth, fps)[0])
    one_motion = np.column_stack([truth[:, 0], np.zeros(90)])
    assert motion_lag(one_motion, truth, fps)[1] == pytest.approx(0.5, abs=0.05)
    assert np.isnan(motion_lag(truth[:0], truth, fps)[0]) and np.isnan(motion_lag(truth[:1], truth[:1], fps)[0])
    assert motion_lag(truth[:, 0], truth[:, 0], fps) == pytest.approx((0.0, 1.0))
