"""Paper Eq. 1 windows and Eq. 4 overlap-averaging, against indices worked out by hand."""
import numpy as np
import pytest

from swdnn.windows import (Recording, WindowError, audio_centres, audio_window_indices, audio_window_ms,
                           overlap_average, speech_frames, visual_window_indices, visual_window_ms, windowed)


def test_the_paper_durations_of_the_default_windows():
    assert audio_window_ms(32) == 340 and audio_window_ms(8) == 100 and audio_window_ms(40) == 420
    assert visual_window_ms(3, 30) == pytest.approx(100) and visual_window_ms(9, 30) == pytest.approx(300)


def test_audio_centres_round_100_times_the_frame_time():
    # t_k = k/30 s: 0, 33.3, 66.7, 100, 133.3 ms -> c = 0, 3, 7, 10, 13
    assert audio_centres(5, fps=30).tolist() == [0, 3, 7, 10, 13]
    # 24 fps: k=3 is 12.5 MFCC frames: halves round up
    assert audio_centres(4, fps=24).tolist() == [0, 4, 8, 13]
    assert audio_centres(5, fps=30, first=3).tolist() == [10, 13]  # a stream's next frames


def test_audio_window_is_c_minus_half_to_c_plus_half_minus_one_with_edges_repeated():
    idx = audio_window_indices(5, 20, audio_window=4, fps=30)
    assert idx[1].tolist() == [1, 2, 3, 4]  # c=3: 3-2 .. 3+2-1
    assert idx[2].tolist() == [5, 6, 7, 8]  # c=7
    assert idx[0].tolist() == [0, 0, 0, 1]  # c=0: -2, -1 repeat frame 0
    end = audio_window_indices(5, 14, audio_window=4, fps=30)
    assert end[4].tolist() == [11, 12, 13, 13]  # c=13: 11 .. 14, 14 past the end repeats 13


def test_visual_window_is_centred_with_edges_repeated():
    idx = visual_window_indices(4, visual_window=3)
    assert idx.tolist() == [[0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 3]]
    assert visual_window_indices(3, visual_window=1).tolist() == [[0], [1], [2]]
    with pytest.raises(WindowError, match="visual_window=4 must be odd"):
        visual_window_indices(4, visual_window=4)


def test_speech_frames_are_those_whose_time_lies_in_the_speech_span():
    # 30 fps: t_k = 0, 33.3, 66.7, 100, ... ms; speech 0.1 .. 0.2 s -> frames 3, 4, 5 (t = 0.2 is out)
    assert speech_frames(0.1, 0.2, n_frames=30, fps=30).tolist() == [3, 4, 5]
    assert speech_frames(0.11, 0.21, n_frames=30, fps=30).tolist() == [4, 5, 6]
    assert speech_frames(0.0, 5.0, n_frames=4, fps=30).tolist() == [0, 1, 2, 3]
    with pytest.raises(WindowError, match="empty"):
        speech_frames(0.2, 0.2, n_frames=30, fps=30)


def test_overlap_average_is_the_mean_of_the_covering_windows():
    # 3 frames, window 3, 1 dim: window k predicts value 10*k + position
    w = np.array([[[0.], [1.], [2.]], [[10.], [11.], [12.]], [[20.], [21.], [22.]]])
    out = overlap_average(w)
    # frame 0: windows 0 (pos 1) and 1 (pos 0) -> (1 + 10)/2; frame 1: (2 + 11 + 20)/3; frame 2: (12 + 21)/2
    assert out[:, 0].tolist() == pytest.approx([5.5, 11.0, 16.5])
    one = np.arange(6.).reshape(3, 1, 2)
    assert np.array_equal(overlap_average(one), one[:, 0])
    with pytest.raises(WindowError, match="must be"):
        overlap_average(np.zeros((3, 2)))


def test_a_visual_window_moved_ahead_covers_its_frame_and_the_next_ones_and_averages_accordingly():
    assert visual_window_indices(4, visual_window=3, visual_shift=1).tolist() == [[0, 1, 2], [1, 2, 3], [2, 3, 3], [3, 3, 3]]
    w = np.array([[[0.], [1.], [2.]], [[10.], [11.], [12.]], [[20.], [21.], [22.]]])
    # window k now covers frames k, k+1, k+2: frame 0 only window 0 (pos 0); frame 1: 1 and 10; frame 2: 2, 11, 20
    assert overlap_average(w, 1)[:, 0].tolist() == pytest.approx([0.0, 5.5, 11.0])
    with pytest.raises(WindowError, match="visual_shift=2 must be between 0 and 1 for a 3-frame window"):
        overlap_average(w, 2)


def test_windowed_samples_are_the_speech_frames_with_windows_into_the_silence():
    rng = np.random.default_rng(0)
    a = Recording(mfcc=rng.normal(size=(34, 2)), n_frames=10, visual=rng.normal(size=(10, 3)),
                  speech=np.arange(3, 7))
    b = Recording(mfcc=rng.normal(size=(20, 2)), n_frames=6, visual=rng.normal(size=(6, 3)))
    data = windowed([a, b], audio_window=4, visual_window=3, fps=30)
    assert len(data) == 4 + 6
    x, y = data.inputs(np.array([0])), data.targets(np.array([0]))
    # sample 0 is frame 3 of a: c=10, MFCC 8..11; visual frames 2, 3, 4
    assert np.allclose(x, a.mfcc[8:12].reshape(1, -1)) and np.allclose(y, a.visual[2:5].reshape(1, -1))
    # the first sample of b indexes into b's frames, edge repeated
    assert np.allclose(data.inputs(np.array([4])), b.mfcc[[0, 0, 0, 1]].reshape(1, -1))
    assert np.allclose(data.targets(np.array([4])), b.visual[[0, 0, 1]].reshape(1, -1))
    every = windowed([a], audio_window=4, visual_window=3, fps=30, speech_only=False)
    assert len(every) == 10 and every.speech.tolist() == [False] * 3 + [True] * 4 + [False] * 3
    with pytest.raises(WindowError, match="audio_window=0"):
        windowed([a], audio_window=0, visual_window=3, fps=30)
