"""Streaming prediction equals offline prediction, whatever the chunking."""
import numpy as np
import pytest

from swdnn.network import SWDNN, Normaliser, SWDNNConfig, predict_z
from swdnn.stream import StreamingPredictor, lookahead_ms


def net_and_norm(**kw):
    cfg = SWDNNConfig(**{**dict(audio_window=8, n_mfcc=3, visual_window=3, visual_dims=2, hidden=16, layers=2), **kw})
    import torch
    torch.manual_seed(0)
    net = SWDNN(cfg).eval()
    rng = np.random.default_rng(1)
    norm = Normaliser(rng.normal(size=3).astype(np.float32), np.full(3, 2, np.float32),
                      np.array([1., -1.], np.float32), np.array([0.5, 3.], np.float32))
    return net, norm


@pytest.mark.parametrize("chunk", [1, 3, 17])
@pytest.mark.parametrize("windows", [(8, 3, 0, 0), (32, 3, 0, 0), (7, 5, 0, 0), (24, 1, 0, 0), (32, 3, 14, 0),
                                     (8, 3, 9, 1), (7, 5, 3, 2)])
def test_streamed_frames_equal_the_offline_frames(chunk, windows):
    net, norm = net_and_norm(audio_window=windows[0], visual_window=windows[1], audio_shift=windows[2],
                             visual_shift=windows[3])
    n_mfcc_frames, n_frames = 123, 37  # 1.23 s at 100 Hz and at 30 fps
    mfcc = np.random.default_rng(2).normal(size=(n_mfcc_frames, 3)).astype(np.float32)
    offline = predict_z(net, norm.mfcc_z(mfcc), n_frames)
    stream = StreamingPredictor(net, norm, z_scored=True)
    pieces, emitted_at = [], []
    for i in range(0, n_mfcc_frames, chunk):
        out = stream.push(mfcc[i:i + chunk])
        pieces.append(out)
        emitted_at += [i + chunk] * len(out)
    pieces.append(stream.finish(n_frames))
    streamed = np.concatenate(pieces)
    assert streamed.shape == offline.shape
    assert np.abs(streamed - offline).max() <= 1e-4
    # frames come out during the stream, not all at the end
    assert len(emitted_at) > n_frames // 2


def test_a_frame_is_emitted_as_soon_as_its_audio_windows_are_complete():
    net, norm = net_and_norm(audio_window=8, visual_window=3)
    stream = StreamingPredictor(net, norm)
    mfcc = np.zeros((200, 3), np.float32)
    got = 0
    for i in range(200):
        got += len(stream.push(mfcc[i:i + 1]))
        # frame j needs frame j+1's window: MFCC frames up to c_{j+1} + 3
        complete = [j for j in range(60) if np.floor(100 * (j + 1) / 30 + 0.5) + 3 <= i]
        assert got == len(complete), i
    assert lookahead_ms(audio_window=8, visual_window=3, fps=30) == pytest.approx(1000 / 30 + 30 + 5)


@pytest.mark.parametrize("target, visual_window, moves_visual", [
    (198, 3, False), (120, 3, False), (66, 3, False), (60, 3, True), (40, 3, True), (40, 1, False)])
def test_a_shorter_look_ahead_shifts_the_windows_and_frames_come_out_that_much_sooner(target, visual_window,
                                                                                       moves_visual):
    from swdnn.stream import shifts_for

    kw = dict(audio_window=32, visual_window=visual_window, fps=30)
    shift, vshift = shifts_for(target, **kw, analysis_ms=10)
    assert (vshift > 0) == moves_visual  # the visual window stays centred while that can meet the target
    look = lookahead_ms(**kw, audio_shift=shift, visual_shift=vshift) + 10
    # the smallest shift that meets the target in whole ms: one frame less would miss it
    assert round(look) <= target
    assert shift == 0 or round(lookahead_ms(**kw, audio_shift=shift - 1, visual_shift=vshift) + 10) > target
    assert shifts_for(target + 1000, **kw) == (0, 0)  # the centred windows already meet a longer one
    assert shifts_for(198, **{**kw, "visual_window": 3}, analysis_ms=10) == (0, 0)  # the paper's 198.3 ms is "198"
    net, norm = net_and_norm(audio_window=32, visual_window=visual_window, audio_shift=shift, visual_shift=vshift)
    stream = StreamingPredictor(net, norm)
    waits = []  # per frame: the time of the last MFCC frame pushed before it came out, less its own time
    mfcc = np.random.default_rng(4).normal(size=(300, 3)).astype(np.float32)
    pieces = []
    for i in range(300):
        pieces.append(stream.push(mfcc[i:i + 1]))
        waits += [10.0 * i - 1000 * (len(waits) + n) / 30 for n in range(len(pieces[-1]))]
    assert max(waits[5:]) <= look - 10 + 1e-9  # the windows' share; the analysis window comes on top
    assert max(waits[5:]) > look - 10 - 10  # and not a frame (10 ms hop) sooner than the figure says
    # and the frames are still those of offline prediction
    offline = predict_z(net, norm.mfcc_z(mfcc), 90)
    streamed = np.concatenate(pieces + [stream.finish(90)])
    assert np.abs(norm.visual_z(streamed) - offline).max() <= 1e-4


def test_a_look_ahead_below_any_frames_floor_is_refused():
    from swdnn.stream import shifts_for

    with pytest.raises(ValueError, match=r"a look-ahead of 20 ms is below the 31.7 ms that any video frame at 30 fps "
                                         r"needs"):
        shifts_for(20, audio_window=32, visual_window=3, fps=30, analysis_ms=10)
