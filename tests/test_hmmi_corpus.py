"""HMMI end to end on the demo talker's tiny corpus with features: train, predict and bench commands."""
from __future__ import annotations

import json

import numpy as np
import pytest

from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.media import frame_count, read_audio

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def trained(tiny_features, tmp_path_factory):
    out = tmp_path_factory.mktemp("hmmi") / "hmmi.pt"
    # the tiny corpus has too few frames for 25 MFCCs + the AAM in full covariance: 13 MFCCs, 2 iterations
    assert main(["train", "hmmi", str(tiny_features), "--out", str(out), "--mfcc", "13", "--iterations", "2"]) == 0
    return out


def test_train_hmmi_writes_a_model_that_predicts_the_contracted_frames(tiny_features, trained, tmp_path):
    from synthesis.features.aam import aam_hash
    from synthesis.models import load_model

    model = load_model(trained)
    corpus = Corpus(tiny_features)
    assert model.kind == "hmmi" and model.aam_hash == aam_hash(corpus.aam_path)
    assert any("back-off" in line or "mixtures per state" in line for line in model.training_log_)
    utt = corpus.ids("test")[0]
    wav = corpus.path(utt, "audio.wav")
    out = tmp_path / "pred.npy"
    assert main(["predict", str(trained), str(wav), "--out", str(out)]) == 0
    pred = np.load(out)
    samples, rate = read_audio(wav)
    assert pred.shape == (frame_count(len(samples) / rate, corpus.fps), corpus.visual(utt).shape[1])
    assert pred.shape == corpus.visual(utt).shape and np.all(np.isfinite(pred))


def test_predict_with_oracle_labels_uses_them(tiny_features, trained, tmp_path):
    corpus = Corpus(tiny_features)
    utt = corpus.ids("test")[0]
    out = tmp_path / "oracle.npy"
    assert main(["predict", str(trained), str(corpus.path(utt, "audio.wav")), "--out", str(out),
                 "--oracle-labels", str(corpus.path(utt, "phones.lab"))]) == 0
    assert np.load(out).shape == corpus.visual(utt).shape


def test_bench_hmmi_reports_both_modes_and_draws_figure3(tiny_features, trained, tmp_path, capsys):
    assert main(["bench", "hmmi", str(tiny_features), str(trained), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "hmmi_benchmark.json").read_text())["summary"]
    for mode in ("decoded", "oracle"):
        assert np.isfinite(summary[mode]["mse"][0]) and summary[mode]["iterations"][0] >= 2
    assert (tmp_path / "figure3.png").stat().st_size > 10_000
    assert "transcript-free" in capsys.readouterr().out


def test_training_on_a_corpus_without_features_is_refused(tiny_corpus, tmp_path, capsys):
    assert main(["train", "hmmi", str(tiny_corpus), "--out", str(tmp_path / "m.pt")]) == 2
    assert "mfcc.npy: missing" in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()
