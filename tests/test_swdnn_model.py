"""The SW-DNN behind the model interface: prediction from audio, the model file, streaming from audio."""
import numpy as np
import pytest
import torch

from swdnn.network import SWDNN, Normaliser, SWDNNConfig
from synthesis.features.mfcc import FrontEnd, mfcc
from synthesis.media import frame_count, write_wav
from synthesis.models.swdnn import StreamingMFCC, SWDNNError, SWDNNModel


def speechy(seconds, rate, channels=1, seed=0):
    """Noise and a gliding tone under a syllable-rate envelope: MFCCs that change frame to frame."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    env = 0.5 + 0.5 * np.sin(2 * np.pi * 4 * t)
    x = env * (0.3 * np.sin(2 * np.pi * (200 + 300 * t) * t) + 0.05 * rng.normal(size=len(t)))
    x = x.astype(np.float32)
    return np.stack([x, 0.8 * x], axis=1) if channels == 2 else x


def untrained_model(**kw):
    """A randomly initialised SW-DNN with z-scoring fitted to the test audio's MFCCs."""
    cfg = SWDNNConfig(**{**dict(audio_window=16, visual_window=3, n_mfcc=13, visual_dims=4, hidden=32, layers=2), **kw})
    torch.manual_seed(0)
    model = SWDNNModel(cfg, frontend=FrontEnd())
    model.net_ = SWDNN(cfg).eval()
    with torch.no_grad():  # non-trivial batch-norm statistics
        for m in model.net_.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.uniform_(-0.1, 0.1)
                m.running_var.uniform_(0.5, 1.5)
    mf = mfcc(speechy(2, 16000), 16000)[:, :cfg.n_mfcc]
    model.normaliser_ = Normaliser(mf.mean(0), mf.std(0), np.arange(4, dtype=np.float32), np.full(4, 2, np.float32))
    model.history_, model.best_epoch_, model.best_val_mse_ = [], 0, float("nan")
    model.aam_hash = "abc123"
    return model


def test_predict_gives_frame_count_frames_for_any_rate_mono_or_stereo():
    model = untrained_model()
    for rate, channels in [(16000, 1), (44100, 2), (8000, 1)]:
        audio = speechy(1.234, rate, channels)
        out = model.predict(audio, rate)
        assert out.shape == (frame_count(len(audio) / rate, 30), 4) and out.dtype == np.float32


def test_too_short_or_many_channel_audio_is_refused():
    model = untrained_model()
    with pytest.raises(SWDNNError, match=r"audio of 0.010 s is too short.*0.033 s at 30 fps"):
        model.predict(np.zeros(160, np.float32), 16000)
    with pytest.raises(SWDNNError, match="mono or stereo, got 6 channels"):
        model.predict(np.zeros((16000, 6), np.float32), 16000)


def test_a_saved_model_loads_with_weights_only_and_predicts_the_same(tmp_path):
    from synthesis.models import load_model

    model = untrained_model()
    path = tmp_path / "m.pt"
    model.save(path)
    state = torch.load(path, weights_only=True)
    assert state["kind"] == "swdnn" and state["aam_hash"] == "abc123"
    assert set(state) >= {"config", "frontend", "normaliser", "state", "fps"}
    again = load_model(path)
    assert isinstance(again, SWDNNModel) and again.config == model.config and again.frontend == model.frontend
    audio = speechy(1.0, 22050)
    assert np.array_equal(again.predict(audio, 22050), model.predict(audio, 22050))


@pytest.mark.parametrize("rate,channels", [(16000, 1), (44100, 2), (22050, 1), (8000, 1)])
def test_streaming_mfcc_equals_offline(rate, channels):
    audio = speechy(0.77, rate, channels)
    s = StreamingMFCC(rate, FrontEnd())
    chunk = rate // 100
    parts = [s.push(audio[i:i + chunk]) for i in range(0, len(audio), chunk)] + [s.finish()]
    streamed = np.concatenate(parts)
    offline = mfcc(audio, rate)
    assert streamed.shape == offline.shape
    assert np.abs(streamed - offline).max() < 1e-4  # float rounding only (cepstra are O(1) to O(10))


@pytest.mark.parametrize("rate,channels,chunk_ms", [(16000, 1, 10), (44100, 2, 10), (16000, 1, 37)])
def test_streamed_audio_gives_the_offline_frames_within_1e_4_z_scored(rate, channels, chunk_ms):
    model = untrained_model()
    audio = speechy(1.5, rate, channels, seed=1)
    offline = model.normaliser_.visual_z(model.predict(audio, rate))
    stream = model.stream(rate, z_scored=True)
    chunk = rate * chunk_ms // 1000
    parts = []
    for i in range(0, len(audio), chunk):
        parts.append(stream.push(audio[i:i + chunk]))
    during = sum(len(p) for p in parts)
    streamed = np.concatenate(parts + [stream.finish()])
    assert streamed.shape == offline.shape
    assert np.abs(streamed - offline).max() <= 1e-4
    assert during > len(offline) - 10  # all but the last few frames come out while the audio streams in
    assert stream.lookahead_ms() == pytest.approx(1000 / 30 + 70 + 5 + 10)


def test_predict_command_refuses_a_too_short_file_and_writes_nothing(tmp_path, capsys):
    from synthesis.cli import main

    model = untrained_model()
    model.save(tmp_path / "m.pt")
    write_wav(tmp_path / "short.wav", np.zeros(100, np.float32), 16000)
    out = tmp_path / "p.npy"
    assert main(["predict", str(tmp_path / "m.pt"), str(tmp_path / "short.wav"), "--out", str(out)]) == 2
    assert "too short" in capsys.readouterr().err and not out.exists()
    write_wav(tmp_path / "ok.wav", speechy(0.5, 16000), 16000)
    assert main(["predict", str(tmp_path / "m.pt"), str(tmp_path / "ok.wav"), "--out", str(out)]) == 0
    assert np.load(out).shape == (15, 4)


def test_the_end_to_end_timing_counts_the_frames_between_two_files_and_splits_them_by_stage():
    from synthesis.bench.swdnn import predict_file_ms_per_frame

    r = predict_file_ms_per_frame(untrained_model(), short_s=1.0, long_s=3.0)
    assert r["frames"] == frame_count(3.0, 30) - frame_count(1.0, 30)
    stages = ("read", "mfcc", "network", "rest gate")
    assert r["total"]["ms_wall"] == pytest.approx(sum(r[k]["ms_wall"] for k in stages))
    assert r["total"]["ms_cpu"] == pytest.approx(sum(r[k]["ms_cpu"] for k in stages))
    assert r["total"]["ms_wall"] > 0
