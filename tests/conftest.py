"""Shared fixtures. Small data only, made here by the tests themselves."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

# Tests share two cores with everything else: keep torch from oversubscribing them.
os.environ.setdefault("OMP_NUM_THREADS", "2")


# ---- the demo talker's tiny corpus (issue 2): 6 short sentences, split 4/1/1 ----------------------------
TINY_SENTENCES = [
    "Bob saw a map.",
    "We won, too.",
    "Pam ate the plum.",
    "Sue rode home.",
    "Mow the lawn.",
    "Ray is wise.",
]


@pytest.fixture(scope="session")
def tiny_corpus(tmp_path_factory):
    """A demo-talker corpus of 6 short sentences (train 4, val 1, test 1), built once per test session.

    The same build as ``python -m synthesis corpus build OUT --text-file FILE --seed 0``; returns the
    corpus folder (a ``pathlib.Path``). Treat it as read-only: copy it to change it.
    """
    import shutil

    from synthesis.corpus.demo_talker.build import build_corpus, select_sentences

    root = tmp_path_factory.mktemp("tiny") / "tiny_corpus"
    cached = _tiny_corpus_cache()
    if not cached.is_dir():  # synthesis takes ~1 min of CPU: built once per version of the talker's code
        part = cached.with_name(cached.name + f".part{os.getpid()}")
        shutil.rmtree(part, ignore_errors=True)
        sentences = select_sentences(TINY_SENTENCES, source="tiny")
        build_corpus(part / root.name, sentences, seed=0, workers=2, source="tiny", progress=False)
        try:
            os.replace(part, cached)
        except OSError:  # another test session finished the same build first
            shutil.rmtree(part, ignore_errors=True)
    shutil.copytree(cached / root.name, root)
    return root


def _tiny_corpus_cache():
    """work/.test-cache/tiny-<hash of the sentences and of the code that builds a corpus>."""
    import hashlib
    from pathlib import Path

    repo = Path(__file__).resolve().parent.parent
    h = hashlib.sha256("\n".join(TINY_SENTENCES).encode())
    for name in ("corpus/demo_talker/build", "corpus/demo_talker/phonetics", "corpus/demo_talker/face",
                 "media", "corpus/format"):
        h.update((repo / "synthesis" / f"{name}.py").read_bytes())
    cache = repo / "work" / ".test-cache"
    cache.mkdir(parents=True, exist_ok=True)
    return cache / f"tiny-{h.hexdigest()[:16]}"


# ---- features (issue 3): the tiny corpus with mfcc.npy, visual.npy and aam.npz -------------------------
@pytest.fixture(scope="session")
def tiny_features(tiny_corpus, tmp_path_factory):
    """A copy of ``tiny_corpus`` with features extracted (``python -m synthesis features``), built once.

    Each utterance gains ``mfcc.npy`` (frames at 100 Hz, 40) and ``visual.npy`` (video frames, n_params);
    the root gains ``aam.npz`` (fitted on the 4 training sentences) and ``features.json``. Read-only.
    """
    import shutil

    from synthesis.features.extract import extract_features

    root = tmp_path_factory.mktemp("tiny_features") / "tiny_features"
    shutil.copytree(tiny_corpus, root)
    extract_features(root, workers=1, progress=False)
    return root


# ---- a small SW-DNN trained on the tiny corpus (issue 13: the live page, trajectories) -------------------
@pytest.fixture(scope="session")
def tiny_swdnn(tiny_features, tmp_path_factory):
    """A model file of a small SW-DNN (2 x 64 hidden, the paper's windows) trained 30 epochs on
    ``tiny_features``: enough that its face moves in speech and rests in silence. Read-only."""
    from swdnn.network import SWDNNConfig
    from swdnn.train import TrainConfig
    from synthesis.corpus import Corpus
    from synthesis.models.swdnn import SWDNNModel

    path = tmp_path_factory.mktemp("tiny_swdnn") / "swdnn.pt"
    model = SWDNNModel(SWDNNConfig(hidden=64, layers=2), TrainConfig(epochs=30, lr=0.1), device="cpu")
    model.fit(Corpus(tiny_features))
    model.save(path)
    return path


@pytest.fixture
def corpus_with_another_aam(tmp_path):
    """``make(root)``: a copy of the corpus at ``root`` whose AAM differs by one pixel of its mean frame, so
    that its hash differs too: a model trained on the original must be refused with it."""
    from synthesis.features.aam import AAM

    def make(root) -> Path:
        other = tmp_path / "other"
        shutil.copytree(root, other)
        aam = AAM.load(other / "aam.npz")
        aam.mean_frame_ = aam.mean_frame_.copy()
        aam.mean_frame_[0, 0] ^= 1
        aam._prepare()
        aam.save(other / "aam.npz")
        return other

    return make
