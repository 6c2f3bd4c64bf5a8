"""Face landmarks of recordings: the iBUG-to-corpus mapping, gaps, and a temporal filter that keeps closures."""
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpus.importer.landmarks import (
    IBUG_INDEX,
    INNER_PAIRS,
    FaceError,
    landmark_names,
    smooth,
)

GRID = Path(__file__).parent / "fixtures" / "grid"


def test_the_34_points_are_the_demo_talkers_in_its_order():
    names = landmark_names()
    assert len(IBUG_INDEX) == len(names) == 34 == len(set(IBUG_INDEX))
    ibug = dict(zip(names, IBUG_INDEX))
    assert (ibug["outer_lip_left_corner"], ibug["outer_lip_right_corner"]) == (48, 54)
    assert (ibug["inner_lip_left_corner"], ibug["inner_lip_upper_1"], ibug["inner_lip_lower_1"]) == (60, 62, 66)
    assert (ibug["jaw_00"], ibug["jaw_05"], ibug["jaw_10"]) == (3, 8, 13)  # left to right through the chin
    assert (ibug["nostril_left"], ibug["subnasale"], ibug["nostril_right"]) == (31, 33, 35)
    for up, lo in INNER_PAIRS:  # facing pairs: upper left-to-right against lower right-to-left
        assert IBUG_INDEX[up] + IBUG_INDEX[lo] == 128


def test_the_temporal_filter_steadies_jitter_but_keeps_a_one_frame_closure():
    rng = np.random.default_rng(0)
    lm = np.zeros((40, 34, 2)) + rng.normal(0, 0.3, (40, 34, 2))
    up, lo = INNER_PAIRS[1]
    lm[:, lo, 1] += 5.0  # lips 5 px apart ...
    lm[20, lo, 1] = lm[20, up, 1]  # ... closed in frame 20 alone
    out = smooth(lm)
    d2 = lambda x: np.sqrt(np.mean((x[2:] - 2 * x[1:-1] + x[:-2]) ** 2))
    assert d2(out[:, :12]) < 0.6 * d2(lm[:, :12])
    assert out[20, lo, 1] - out[20, up, 1] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(out[:, lo, 1] - out[:, up, 1]).max() <= 5.0 + 1.5


@pytest.fixture(scope="module")
def tracked():
    from synthesis.corpus.importer.landmarks import Tracker
    from synthesis.corpus.importer.recordings import Recording, decode

    return Tracker(), decode(Recording("bbaf2n", GRID / "bbaf2n.mkv")).frames


@pytest.mark.slow
def test_a_short_gap_without_a_face_is_interpolated(tracked):
    tracker, frames = tracked
    full, _ = tracker.track(frames, 25, where=Path("bbaf2n.mkv"))
    cut = frames.copy()
    cut[30:33] = 128  # three frames (0.12 s) with no face
    lm, notes = tracker.track(cut, 25, where=Path("bbaf2n.mkv"))
    assert notes == ["no face in frames 30-32: interpolated"]
    assert np.abs(lm[30:33] - full[30:33]).max() < 3.0  # px, filled in from the frames around
    assert np.abs(lm[:25] - full[:25]).max() < 0.5


@pytest.mark.slow
def test_a_long_gap_without_a_face_refuses_the_recording_naming_the_frames(tracked):
    tracker, frames = tracked
    cut = frames.copy()
    cut[20:40] = 128  # 0.8 s
    with pytest.raises(FaceError, match=r"bbaf2n\.mkv: no face in frames 20-39 \(0\.80 s\)"):
        tracker.track(cut, 25, where=Path("bbaf2n.mkv"))


def test_pressed_lips_are_closed_and_parted_lips_left_alone():
    from synthesis.corpus.importer.landmarks import OUTER_PAIRS, close_pressed_lips

    lip, skin, cavity = (170, 80, 85), (225, 180, 150), (40, 15, 20)
    frame = np.zeros((60, 80, 3), np.uint8) + np.array(skin, np.uint8)
    frame[20:40, 20:60] = lip
    lm = np.zeros((34, 2))
    for (up, lo), (o_up, o_lo) in zip(INNER_PAIRS, OUTER_PAIRS):
        x = 30.0 + 10 * INNER_PAIRS.index((up, lo))
        lm[up], lm[lo], lm[o_up], lm[o_lo] = (x, 28.5), (x, 31.5), (x, 21.0), (x, 39.0)
    parted = frame.copy()
    parted[29:31, 20:60] = cavity  # a 2 px dark gap between the lips
    out = close_pressed_lips(np.stack([frame, parted]), np.stack([lm, lm]))
    for up, lo in INNER_PAIRS:
        assert out[0, up, 1] == out[0, lo, 1] == 30.0  # nothing but lip between them: closed at the midpoint
        assert (out[1, up, 1], out[1, lo, 1]) == (28.5, 31.5)  # the cavity shows: dlib's points stay
