"""The SW-DNN on the demo talker's tiny corpus with features: train, predict, stream (slow)."""
import numpy as np
import pytest

from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.models import load_model

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def features_root(request):
    try:
        return request.getfixturevalue("tiny_features")
    except pytest.FixtureLookupError:
        pytest.skip("no tiny_features fixture in tests/conftest.py yet")


def test_train_predict_and_stream_on_the_tiny_corpus(features_root, tmp_path):
    out = tmp_path / "swdnn.pt"
    assert main(["train", "swdnn", str(features_root), "--out", str(out), "--epochs", "4", "--hidden", "64",
                 "--layers", "2", "--batch-size", "32", "--lr", "0.01"]) == 0
    model = load_model(out)
    corpus = Corpus(features_root)
    utt = corpus.ids("test")[0]
    audio, rate = corpus.audio(utt)
    pred = model.predict(audio, rate)
    assert pred.shape == corpus.visual(utt).shape and np.isfinite(pred).all()
    # streamed in 10 ms chunks, the frames are predict's, rested outside speech alike (compared z-scored)
    stream = model.stream(rate)
    chunk = rate // 100
    streamed = np.concatenate([stream.push(audio[i:i + chunk]) for i in range(0, len(audio), chunk)]
                              + [stream.finish()])
    z = model.normaliser_.visual_z
    assert np.abs(z(streamed) - z(pred)).max() <= 1e-4
    assert main(["predict", str(out), str(corpus.path(utt, "audio.wav")), "--out", str(tmp_path / "p.npy")]) == 0
    assert np.allclose(np.load(tmp_path / "p.npy"), pred)
