"""`corpus check` refuses each kind of broken corpus with a message naming the file and the reason."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from synthesis.cli import main
from synthesis.corpus import Corpus, Phone, read_lab, write_lab
from synthesis.corpus.check import check_corpus


@pytest.fixture
def corpus_copy(tiny_corpus, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(tiny_corpus, root)
    return root


def _problems(root):
    problems, _ = check_corpus(root)
    return [str(p) for p in problems]


def _meta(root):
    return json.loads((root / "corpus.json").read_text())


def _set_meta(root, meta):
    (root / "corpus.json").write_text(json.dumps(meta))


def _one(root):
    return Corpus(root).ids("train")[0]


def test_the_tiny_corpus_is_clean_and_summarised_on_one_line(tiny_corpus, capsys):
    assert _problems(tiny_corpus) == []
    assert main(["corpus", "check", str(tiny_corpus)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "6 utterances (train 4, val 1, test 1)" in out[0] and "no problems" in out[0]


def test_it_refuses_a_missing_file(corpus_copy, capsys):
    utt = _one(corpus_copy)
    (corpus_copy / utt / "landmarks.npy").unlink()
    assert _problems(corpus_copy) == [f"{corpus_copy / utt / 'landmarks.npy'}: missing"]
    assert main(["corpus", "check", str(corpus_copy)]) == 1
    assert f"{utt}/landmarks.npy: missing" in capsys.readouterr().out


def test_it_refuses_a_missing_corpus_json(corpus_copy):
    (corpus_copy / "corpus.json").unlink()
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{corpus_copy / 'corpus.json'}: missing")


def test_it_refuses_unreadable_audio(corpus_copy):
    utt = _one(corpus_copy)
    (corpus_copy / utt / "audio.wav").write_bytes(b"RIFF not really a wave file")
    problems = _problems(corpus_copy)
    assert any(p.startswith(f"{corpus_copy / utt / 'audio.wav'}: unreadable audio") for p in problems), problems


def test_it_refuses_landmark_frames_that_disagree_with_the_audio(corpus_copy):
    utt = _one(corpus_copy)
    lm = np.load(corpus_copy / utt / "landmarks.npy")
    np.save(corpus_copy / utt / "landmarks.npy", lm[:-2])  # two frames short: more than one frame off
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{corpus_copy / utt / 'landmarks.npy'}: {len(lm) - 2} landmark frames, but the audio")
    assert f"needs {len(lm)}" in p


def test_it_accepts_landmarks_one_frame_off(corpus_copy):
    utt = _one(corpus_copy)
    lm = np.load(corpus_copy / utt / "landmarks.npy")
    np.save(corpus_copy / utt / "landmarks.npy", lm[:-1])
    assert _problems(corpus_copy) == []


def test_it_refuses_video_frames_that_disagree_with_the_audio(corpus_copy):
    from synthesis.media import read_video_frames, write_mp4

    utt = _one(corpus_copy)
    frames = read_video_frames(corpus_copy / utt / "video.mp4")
    write_mp4(corpus_copy / utt / "video.mp4", list(frames[:-5]), fps=30)
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{corpus_copy / utt / 'video.mp4'}: {len(frames) - 5} video frames, but the audio")


def test_it_refuses_landmarks_of_the_wrong_shape(corpus_copy):
    utt = _one(corpus_copy)
    lm = np.load(corpus_copy / utt / "landmarks.npy")
    np.save(corpus_copy / utt / "landmarks.npy", lm[:, :20])
    [p] = _problems(corpus_copy)
    assert p == f"{corpus_copy / utt / 'landmarks.npy'}: shape {(len(lm), 20, 2)}, expected (frames, 34, 2)"


def _edit_labels(root, utt, edit):
    path = root / utt / "phones.lab"
    write_lab(path, edit(read_lab(path)))
    return path


def test_it_refuses_overlapping_labels(corpus_copy):
    utt = _one(corpus_copy)
    path = _edit_labels(corpus_copy, utt, lambda ph: [ph[0], Phone(ph[1].start - 0.05, ph[1].end, ph[1].label)] + ph[2:])
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{path}: line 2:") and "(labels overlap)" in p


def test_it_refuses_a_gap_between_labels(corpus_copy):
    utt = _one(corpus_copy)
    path = _edit_labels(corpus_copy, utt, lambda ph: [ph[0], Phone(ph[1].start + 0.02, ph[1].end, ph[1].label)] + ph[2:])
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{path}: line 2: gap from")


def test_it_refuses_labels_that_do_not_cover_the_audio(corpus_copy):
    utt = _one(corpus_copy)
    path = _edit_labels(corpus_copy, utt, lambda ph: ph[:-1] + [Phone(ph[-1].start, ph[-1].end - 0.2, "sil")])
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{path}: the labels end at") and "must cover the audio" in p


def test_it_refuses_labels_outside_the_phone_set(corpus_copy):
    utt = _one(corpus_copy)
    path = _edit_labels(corpus_copy, utt, lambda ph: [ph[0], Phone(ph[1].start, ph[1].end, "AA1")] + ph[2:])
    [p] = _problems(corpus_copy)
    assert p.startswith(f"{path}: labels not in the phone set") and p.endswith("AA1")


def test_it_refuses_a_split_naming_an_unknown_utterance(corpus_copy):
    meta = _meta(corpus_copy)
    meta["split"]["test"].append("utt9999")
    _set_meta(corpus_copy, meta)
    assert _problems(corpus_copy) == [
        f"{corpus_copy / 'utt9999'}: named in the split of corpus.json but there is no such utterance folder"]


def test_it_refuses_duplicate_ids(corpus_copy):
    meta = _meta(corpus_copy)
    utt = meta["split"]["train"][0]
    meta["split"]["val"].append(utt)
    _set_meta(corpus_copy, meta)
    assert _problems(corpus_copy) == [
        f"{corpus_copy / 'corpus.json'}: utterance id {utt!r} appears 2 times (in train, val)"]


def test_it_lists_every_problem_not_just_the_first(corpus_copy):
    ids = Corpus(corpus_copy).ids()
    (corpus_copy / ids[0] / "text.txt").unlink()
    (corpus_copy / ids[1] / "video.mp4").write_bytes(b"\0" * 100)
    problems = _problems(corpus_copy)
    assert len(problems) == 2
    assert problems[0] == f"{corpus_copy / ids[0] / 'text.txt'}: missing"
    assert problems[1].startswith(f"{corpus_copy / ids[1] / 'video.mp4'}: unreadable video")
