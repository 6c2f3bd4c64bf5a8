"""The network: the paper's defaults, its shapes, and training that learns."""
import numpy as np
import pytest
import torch

from swdnn.network import SWDNN, Normaliser, SWDNNConfig, predict, predict_z
from swdnn.train import TrainConfig, TrainError, fit
from swdnn.windows import Recording


def test_the_defaults_are_the_papers():
    cfg = SWDNNConfig()
    assert (cfg.audio_window, cfg.n_mfcc, cfg.visual_window) == (32, 25, 3)
    assert (cfg.hidden, cfg.layers, cfg.dropout, cfg.batch_norm) == (2000, 3, 0.5, True)
    t = TrainConfig()
    assert (t.epochs, t.lr, t.momentum, t.batch_size) == (200, 1e-4, 0.9, 128)


def test_the_network_is_three_relu_layers_with_batch_norm_and_dropout_then_linear():
    net = SWDNN(SWDNNConfig(visual_dims=5))
    kinds = [type(m).__name__ for m in net.net]
    assert kinds == ["Linear", "BatchNorm1d", "ReLU", "Dropout"] * 3 + ["Linear"]
    assert net.net[0].in_features == 32 * 25 and net.net[0].out_features == 2000
    assert net.net[-1].out_features == 3 * 5
    assert all(m.p == 0.5 for m in net.net if isinstance(m, torch.nn.Dropout))
    out = net.eval()(torch.zeros(7, 800))
    assert out.shape == (7, 15)


def test_flops_per_prediction_counts_the_linear_layers():
    cfg = SWDNNConfig(visual_dims=47)
    assert cfg.flops_per_prediction() == 2 * (800 * 2000 + 2 * 2000 * 2000 + 2000 * 141)


def test_bad_sizes_are_refused_with_the_value():
    with pytest.raises(ValueError, match="visual_window=2"):
        SWDNNConfig(visual_window=2)
    with pytest.raises(ValueError, match="dropout=1.0"):
        SWDNNConfig(dropout=1.0)
    with pytest.raises(TrainError, match="lr=0"):
        TrainConfig(lr=0)


def test_predict_gives_one_frame_per_video_frame_in_raw_units():
    cfg = SWDNNConfig(audio_window=4, n_mfcc=3, visual_window=3, visual_dims=2, hidden=8, layers=1)
    net = SWDNN(cfg).eval()
    norm = Normaliser(np.zeros(3, np.float32), np.ones(3, np.float32),
                      np.array([10., 20.], np.float32), np.array([2., 3.], np.float32))
    mfcc = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    z = predict_z(net, mfcc, 15)
    raw = predict(net, norm, mfcc, 15)
    assert z.shape == raw.shape == (15, 2)
    assert np.allclose(raw, z * [2, 3] + [10, 20], atol=1e-5)
    with pytest.raises(ValueError, match=r"mfcc must be \(frames, 3\)"):
        predict_z(net, mfcc[:, :2], 15)


def synthetic(n_rec, seed, dims=2, n_mfcc=3):
    """Recordings whose visual frames are a fixed linear map of the MFCC frame at their centre."""
    rng = np.random.default_rng(seed)
    w = np.random.default_rng(99).normal(size=(n_mfcc, dims))
    recs = []
    for _ in range(n_rec):
        n_frames = 30
        mfcc = rng.normal(size=(100, n_mfcc)).astype(np.float32)
        centres = np.floor(100 * np.arange(n_frames) / 30 + 0.5).astype(int)
        visual = (mfcc[centres] @ w).astype(np.float32)
        recs.append(Recording(mfcc=mfcc, n_frames=n_frames, visual=visual, speech=np.arange(3, 27)))
    return recs


SMALL = SWDNNConfig(audio_window=10, n_mfcc=3, visual_window=3, visual_dims=2, hidden=64, layers=2, dropout=0.0)


def test_training_learns_a_learnable_mapping_and_keeps_the_best_epoch():
    train, val = synthetic(24, 0), synthetic(3, 1)
    result = fit(SMALL, train, val, TrainConfig(epochs=10, lr=0.05, batch_size=32), device="cpu")
    mses = [h["val_mse"] for h in result.history]
    assert len(mses) == 10
    assert min(mses) < 0.3  # z-scored: always predicting the training mean scores about 1
    assert result.history[-1]["train_mse"] < 0.5 * result.history[0]["train_mse"]
    assert result.best_val_mse == min(mses) and mses[result.best_epoch - 1] == min(mses)
    assert not result.net.training


def test_early_stopping_stops_after_patience_epochs_without_improvement():
    train, val = synthetic(4, 0), synthetic(2, 1)
    # a learning rate so small nothing improves after the first few epochs of noise
    result = fit(SMALL, train, val, TrainConfig(epochs=50, lr=1e-7, batch_size=32, patience=2), device="cpu")
    assert len(result.history) < 50
    assert len(result.history) - result.best_epoch == 2


def test_a_resumed_run_equals_an_uninterrupted_one(tmp_path):
    train, val = synthetic(4, 0), synthetic(2, 1)
    cfg = TrainConfig(epochs=4, lr=0.01, batch_size=16)
    straight = fit(SMALL, train, val, cfg, device="cpu")
    ckpt = tmp_path / "run.ckpt"
    fit(SMALL, train, val, TrainConfig(epochs=2, lr=0.01, batch_size=16), device="cpu", checkpoint=ckpt)
    seen = []
    resumed = fit(SMALL, train, val, cfg, device="cpu", checkpoint=ckpt, progress=seen.append)
    assert [h["epoch"] for h in seen] == [2, 3, 4]  # the resumed state first, then the new epochs
    assert seen[0]["start"] and seen[0]["val_mse"] == pytest.approx(straight.history[1]["val_mse"])
    assert [h["val_mse"] for h in resumed.history] == pytest.approx([h["val_mse"] for h in straight.history])
    for a, b in zip(straight.net.state_dict().values(), resumed.net.state_dict().values()):
        assert torch.allclose(a.float(), b.float())
    with pytest.raises(TrainError, match="another configuration"):
        fit(SMALL, train, val, TrainConfig(epochs=4, lr=0.02, batch_size=16), device="cpu", checkpoint=ckpt)


def test_weight_decay_shrinks_the_weights_and_a_checkpoint_from_before_it_still_resumes(tmp_path):
    train, val = synthetic(4, 0), synthetic(2, 1)
    def weight_norm(result):
        return sum(float((p.detach() ** 2).sum()) for name, p in result.net.named_parameters() if name.endswith("weight"))
    plain = fit(SMALL, train, val, TrainConfig(epochs=3, lr=0.01, batch_size=16), device="cpu")
    decayed = fit(SMALL, train, val, TrainConfig(epochs=3, lr=0.01, batch_size=16, weight_decay=0.5), device="cpu")
    assert weight_norm(decayed) < 0.9 * weight_norm(plain)
    with pytest.raises(TrainError, match="weight_decay=-0.1"):
        TrainConfig(weight_decay=-0.1)
    # a checkpoint written before the setting existed (no weight_decay in it) resumes at the default
    ckpt = tmp_path / "old.ckpt"
    fit(SMALL, train, val, TrainConfig(epochs=2, lr=0.01, batch_size=16), device="cpu", checkpoint=ckpt)
    state = torch.load(ckpt, weights_only=True)
    del state["train_config"]["weight_decay"]
    torch.save(state, ckpt)
    seen = []
    fit(SMALL, train, val, TrainConfig(epochs=3, lr=0.01, batch_size=16), device="cpu", checkpoint=ckpt,
        progress=seen.append)
    assert [h["epoch"] for h in seen] == [2, 3]
    with pytest.raises(TrainError, match="another configuration"):
        fit(SMALL, train, val, TrainConfig(epochs=3, lr=0.01, batch_size=16, weight_decay=0.5), device="cpu",
            checkpoint=ckpt)


def test_training_refuses_mismatched_arrays():
    train, val = synthetic(2, 0), synthetic(1, 1)
    with pytest.raises(TrainError, match=r"mfcc must be \(frames, 5\)"):
        fit(SWDNNConfig(n_mfcc=5, visual_dims=2, audio_window=4, hidden=8), train, val)
    with pytest.raises(TrainError, match="no validation recordings"):
        fit(SMALL, train, [])
