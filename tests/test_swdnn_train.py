"""`python -m synthesis train swdnn`: a model file from a corpus, resumed after an interruption."""
import numpy as np
import pytest
import torch

from synthesis.cli import main
from synthesis.models import load_model
from synthesis.models.swdnn import EpochBar
from test_experiments import fake_corpus

TINY = ["--hidden", "16", "--layers", "1", "--audio-window", "8", "--mfcc", "13", "--batch-size", "32"]


@pytest.fixture
def corpus_dir(tmp_path):
    root = tmp_path / "c"
    fake_corpus(root)
    np.savez(root / "aam.npz", hash=np.array(b"fakehash"))  # all training reads of the AAM: its hash
    return root


def test_train_writes_one_self_contained_model_file(corpus_dir, tmp_path, capsys):
    out = tmp_path / "models" / "m.pt"
    assert main(["train", "swdnn", str(corpus_dir), "--out", str(out), "--epochs", "3", *TINY]) == 0
    assert "best epoch" in capsys.readouterr().out
    state = torch.load(out, weights_only=True)
    assert state["kind"] == "swdnn" and state["aam_hash"] == "fakehash" and len(state["history"]) == 3
    assert state["config"]["visual_dims"] == 3 and state["config"]["n_mfcc"] == 13
    model = load_model(out)
    assert model.predict(np.zeros(8000, np.float32), 16000).shape == (15, 3)
    assert not out.with_name("m.pt.ckpt").exists()


def test_an_interrupted_run_resumes_from_its_checkpoint(corpus_dir, tmp_path, monkeypatch, capsys):
    out = tmp_path / "m.pt"
    args = ["train", "swdnn", str(corpus_dir), "--out", str(out), "--epochs", "4", *TINY]
    assert main(args) == 0
    straight = torch.load(out, weights_only=True)["history"]
    out.unlink()

    original = EpochBar.__call__

    def interrupt_after_two(self, r):
        original(self, r)
        if r["epoch"] == 2 and not r.get("start"):
            raise KeyboardInterrupt

    monkeypatch.setattr(EpochBar, "__call__", interrupt_after_two)
    assert main(args) == 130
    assert not out.exists() and out.with_name("m.pt.ckpt").exists()
    monkeypatch.setattr(EpochBar, "__call__", original)
    capsys.readouterr()
    assert main(args) == 0
    assert "resuming from" in capsys.readouterr().out
    resumed = torch.load(out, weights_only=True)["history"]
    assert [h["val_mse"] for h in resumed] == pytest.approx([h["val_mse"] for h in straight])


def test_train_refuses_a_corpus_without_features(corpus_dir, tmp_path, capsys):
    (corpus_dir / "aam.npz").unlink()
    assert main(["train", "swdnn", str(corpus_dir), "--out", str(tmp_path / "m.pt"), "--epochs", "1", *TINY]) == 2
    assert "aam.npz: missing (run `python -m synthesis features" in capsys.readouterr().err
    assert main(["train", "swdnn", str(corpus_dir), "--out", str(tmp_path / "m.pt"), "--visual-window", "4"]) == 2
    assert "visual_window=4 must be a positive odd number" in capsys.readouterr().err


def test_lookahead_ms_gives_a_model_that_needs_at_most_that_much_sound_after_each_frame(corpus_dir, tmp_path, capsys):
    out = tmp_path / "m60.pt"  # the corpus is at 30 fps
    assert main(["train", "swdnn", str(corpus_dir), "--out", str(out), "--epochs", "1", *TINY,
                 "--audio-window", "32", "--lookahead-ms", "60"]) == 0
    assert "look-ahead 55.0 ms" in capsys.readouterr().out
    state = torch.load(out, weights_only=True)
    # a centred 3-frame visual window cannot go below 65 ms at 30 fps, so it moves a frame ahead (its frame and
    # the next two); of the 32 MFCC frames, 15 would lie after the frame: 11 of them move into the past
    assert state["config"]["audio_shift"] == 11 and state["config"]["visual_shift"] == 1
    model = load_model(out)
    assert model.lookahead_ms == pytest.approx(state["lookahead_ms"]) == pytest.approx(55.0)
    stream = model.stream(16000)
    assert stream.lookahead_ms() == model.lookahead_ms
    # offline and streamed frames still agree
    audio = (0.1 * np.random.default_rng(0).normal(size=16000)).astype(np.float32)
    streamed = np.concatenate([stream.push(audio[i:i + 160]) for i in range(0, 16000, 160)] + [stream.finish()])
    np.testing.assert_allclose(streamed, model.predict(audio, 16000), atol=1e-3)
    assert main(["train", "swdnn", str(corpus_dir), "--out", str(tmp_path / "m.pt"), "--lookahead-ms", "20", *TINY]) == 2
    assert "--lookahead-ms 20: a look-ahead of 20 ms is below the 31.7 ms" in capsys.readouterr().err
