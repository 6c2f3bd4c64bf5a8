"""The demo talker's corpus build: what it writes, that it agrees with itself, resumes, refuses and repeats."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from scipy.spatial import Delaunay

from synthesis.corpus.demo_talker import build as demo_talker, face
from synthesis.cli import main
from synthesis.corpus import PHONE_SET, Corpus
from synthesis.media import frame_count, probe_mp4

from conftest import TINY_SENTENCES


@pytest.fixture(scope="module")
def tiny(tiny_corpus):
    return Corpus(tiny_corpus)


def _phone_frames(c, utt, labels):
    t = np.arange(len(c.landmarks(utt))) / c.fps
    m = np.zeros(len(t), bool)
    for p in c.phones(utt):
        if p.label in labels:
            m |= (t >= p.start) & (t < p.end)
    return m


def test_the_corpus_json_describes_the_corpus(tiny):
    assert tiny.fps == 30 and tiny.audio_rate == 44100
    assert tiny.meta["landmark_names"] == list(face.LANDMARK_NAMES)
    assert [len(tiny.ids(s)) for s in ("train", "val", "test")] == [4, 1, 1]
    assert tiny.meta["build"]["seed"] == 0 and tiny.meta["build"]["sentences"] == 6
    assert sorted(tiny.ids()) == [f"utt{i:04d}" for i in range(1, 7)]


def test_landmarks_video_frames_and_audio_duration_agree(tiny):
    for utt in tiny.ids():
        audio, rate = tiny.audio(utt)
        n = frame_count(len(audio) / rate, tiny.fps)
        info = probe_mp4(tiny.path(utt, "video.mp4"))
        assert tiny.landmarks(utt).shape == (n, 34, 2)
        assert (info.frames, info.width, info.height, info.fps) == (n, face.SIZE, face.SIZE, 30.0)
        assert (info.video_codec, info.pix_fmt, info.audio_codec) == ("h264", "yuv420p", "aac")
        assert abs(info.audio_start_s - info.video_start_s) <= 1 / tiny.fps
        art = np.load(tiny.path(utt, "articulators.npz"))
        assert {"LD", "LP", "JA", "TTX", "TTY", "F0", "rest_weight"} <= set(art.files) and len(art.files) == 21
        assert all(len(art[k]) == n for k in art.files)


def test_labels_cover_the_audio_with_sil_at_the_ends(tiny):
    for i, utt in enumerate(sorted(tiny.ids())):
        phones = tiny.phones(utt)
        audio, rate = tiny.audio(utt)
        assert phones[0].start == 0 and phones[-1].end == pytest.approx(len(audio) / rate, abs=1e-6)
        assert phones[0].label == phones[-1].label == "sil"
        assert all(a.end == b.start for a, b in zip(phones, phones[1:]))
        assert {p.label for p in phones} <= PHONE_SET
        assert tiny.text(utt) == TINY_SENTENCES[i]
    assert "sp" in [p.label for p in tiny.phones("utt0002")]  # "We won, too."


def test_the_audio_has_a_noise_floor_and_does_not_clip(tiny):
    for utt in tiny.ids():
        audio, rate = tiny.audio(utt)
        frames = audio[: len(audio) // 441 * 441].reshape(-1, 441)  # 10 ms
        assert (np.abs(frames).max(1) > 0).all()
        assert 0.3 < np.abs(audio).max() < 0.99


def test_the_lips_close_at_rest_and_the_face_follows_the_speech(tiny):
    opening, width = {}, {}
    classes = {"bilabial": {"p", "b", "m"}, "open": {"aa", "ae", "ah", "ao"}, "rounded": {"uw", "ow", "w"},
               "iy": {"iy"}}
    for name, labels in classes.items():
        op, wd = [], []
        for utt in tiny.ids():
            lm, m = tiny.landmarks(utt), _phone_frames(tiny, utt, labels)
            op += list(face.inner_lip_opening(lm)[m])
            wd += list(face.mouth_width(lm)[m])
        opening[name], width[name] = np.mean(op), np.mean(wd)
    assert opening["bilabial"] < opening["open"] / 4
    assert width["rounded"] < width["iy"]
    for utt in tiny.ids():
        rest = np.load(tiny.path(utt, "articulators.npz"))["rest_weight"] == 1.0
        assert rest.sum() >= 10
        assert face.inner_lip_opening(tiny.landmarks(utt))[rest] == pytest.approx(face.MIN_GAP, abs=1e-4)


def test_no_landmark_triangle_flips_in_the_corpus(tiny):
    lm = np.concatenate([tiny.landmarks(u) for u in tiny.ids()]).astype(np.float64)
    mean = lm.mean(0)
    tri = Delaunay(mean).simplices

    def area(p):
        a, b, c = (p[..., tri[:, i], :] for i in range(3))
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])

    assert (np.sign(area(lm)) == np.sign(area(mean))).all()


def _files(root, utt):
    d = root / utt
    return {f: (d / f).read_bytes() for f in demo_talker.UTT_FILES if f != "video.mp4"}


@pytest.mark.slow  # synthesises two utterances again
def test_a_stopped_build_resumes_and_the_same_seed_gives_the_same_corpus(tiny_corpus, tmp_path, monkeypatch):
    root = tmp_path / "c"
    shutil.copytree(tiny_corpus, root)
    sentences = demo_talker.select_sentences(TINY_SENTENCES, source="tiny")
    original = {u: _files(tiny_corpus, u) for u in ("utt0002", "utt0005")}
    for u in original:
        shutil.rmtree(root / u)
    kept = (root / "utt0001" / "audio.wav").stat()

    real = demo_talker.make_utterance
    calls = []

    def stopped_on_second(sentence, seed, dest, workdir):
        calls.append(sentence.utt)
        if len(calls) == 2:  # half-written, then stopped
            dest.mkdir()
            (dest / "audio.wav").write_bytes(b"partial")
            raise KeyboardInterrupt
        return real(sentence, seed, dest, workdir)

    monkeypatch.setattr(demo_talker, "make_utterance", stopped_on_second)
    with pytest.raises(KeyboardInterrupt):
        demo_talker.build_corpus(root, sentences, seed=0, workers=1, source="tiny", progress=False)
    assert calls == ["utt0002", "utt0005"]
    assert (root / "utt0002").is_dir() and not (root / "utt0005").exists()
    assert not list(root.glob(".part-*"))  # nothing half-written is left

    monkeypatch.setattr(demo_talker, "make_utterance", real)
    demo_talker.build_corpus(root, sentences, seed=0, workers=1, source="tiny", progress=False)
    assert (root / "utt0001" / "audio.wav").stat().st_mtime_ns == kept.st_mtime_ns  # finished ones untouched
    for u, files in original.items():
        assert _files(root, u) == files, u  # equal samples, arrays and labels
    new, old = (json.loads((r / "corpus.json").read_text()) for r in (root, tiny_corpus))
    assert {**new, "name": None} == {**old, "name": None}


def _fake_utterance(sentence, seed, dest, workdir):
    dest.mkdir(parents=True)
    for f in demo_talker.UTT_FILES:
        (dest / f).write_text(f"{sentence.utt} {seed}")
    return 1.0


def test_an_out_built_with_other_parameters_is_refused_unless_forced(tmp_path, monkeypatch):
    monkeypatch.setattr(demo_talker, "make_utterance", _fake_utterance)
    sentences = demo_talker.select_sentences(TINY_SENTENCES[:3], source="t")
    out = tmp_path / "c"
    demo_talker.build_corpus(out, sentences, seed=0, workers=1, source="t", progress=False)
    with pytest.raises(demo_talker.BuildError, match="holds a corpus built with other parameters; .* --force"):
        demo_talker.build_corpus(out, sentences, seed=1, workers=1, source="t", progress=False)
    assert (out / "utt0001" / "text.txt").read_text() == "utt0001 0"
    demo_talker.build_corpus(out, sentences, seed=1, workers=1, force=True, source="t", progress=False)
    assert (out / "utt0001" / "text.txt").read_text() == "utt0001 1"
    assert json.loads((out / "corpus.json").read_text())["build"]["seed"] == 1


def test_a_folder_that_is_not_a_build_is_never_overwritten(tmp_path, monkeypatch):
    monkeypatch.setattr(demo_talker, "make_utterance", _fake_utterance)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    sentences = demo_talker.select_sentences(TINY_SENTENCES[:3], source="t")
    with pytest.raises(demo_talker.BuildError, match="holds no demo-talker build"):
        demo_talker.build_corpus(out, sentences, seed=0, workers=1, force=True, source="t", progress=False)
    assert (out / "thesis.tex").read_text() == "precious"


def test_the_command_line_refuses_text_it_cannot_say(tmp_path, capsys):
    text = tmp_path / "s.txt"
    text.write_text("Zorbling quux.\n\nFlimflam zorp.\n")
    assert main(["corpus", "build", str(tmp_path / "c"), "--text-file", str(text)]) == 2
    err = capsys.readouterr().err
    assert "skipping sentence 'Zorbling quux.': word 'zorbling' is not in the pronouncing dictionary" in err
    assert f"error: {text}: no sentence left that the demo talker can pronounce" in err
    assert main(["corpus", "build", str(tmp_path / "c"), "--sentences", "0"]) == 2
    assert "--sentences=0 must be between 1 and 720" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
