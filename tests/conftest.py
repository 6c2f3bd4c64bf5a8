"""Shared fixtures. Small data only, made here by the tests themselves."""
from __future__ import annotations

import os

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
    from synthesis.demo_talker import build_corpus, select_sentences

    root = tmp_path_factory.mktemp("tiny") / "tiny_corpus"
    sentences = select_sentences(TINY_SENTENCES, source="tiny")
    build_corpus(root, sentences, seed=0, workers=2, source="tiny", progress=False)
    return root
