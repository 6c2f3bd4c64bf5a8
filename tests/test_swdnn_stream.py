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
@pytest.mark.parametrize("windows", [(8, 3), (32, 3), (7, 5), (24, 1)])
def test_streamed_frames_equal_the_offline_frames(chunk, windows):
    net, norm = net_and_norm(audio_window=windows[0], visual_window=windows[1])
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


def test_raw_units_and_misuse():
    net, norm = net_and_norm()
    mfcc = np.random.default_rng(3).normal(size=(60, 3)).astype(np.float32)
    s = StreamingPredictor(net, norm)
    raw = np.concatenate([s.push(mfcc), s.finish(18)])
    z = predict_z(net, norm.mfcc_z(mfcc), 18)
    assert np.allclose(raw, norm.visual_raw(z), atol=1e-4)
    with pytest.raises(RuntimeError, match="push after finish"):
        s.push(mfcc)
    with pytest.raises(ValueError, match="no MFCC frames"):
        StreamingPredictor(net, norm).finish(3)


def test_feed_and_take_equal_push_and_the_history_kept_stays_bounded():
    from swdnn.network import predict_windows

    net, norm = net_and_norm(audio_window=32, visual_window=3)
    mfcc = np.random.default_rng(4).normal(size=(3000, 3)).astype(np.float32)  # 30 s at 100 Hz
    pushed, split = StreamingPredictor(net, norm), StreamingPredictor(net, norm)
    kept = []
    for i in range(0, len(mfcc), 7):
        a = pushed.push(mfcc[i:i + 7])
        b = split.take(predict_windows(net, split.feed(mfcc[i:i + 7])))  # as a server batching streams does
        assert np.array_equal(a, b)
        kept.append(len(split._mfcc) + len(split._total))
    assert max(kept) < 60  # about one audio window, not the 3000 frames so far
    with pytest.raises(RuntimeError, match="feed twice"):
        split.feed(mfcc[:5])
        split.feed(mfcc[:5])
