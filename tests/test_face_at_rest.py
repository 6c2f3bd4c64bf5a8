"""A face at rest has its mouth closed: the canvas face rests as the talker's references do, and every
model's face rests outside speech (silence, noise, a chord), offline and streaming alike."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from synthesis.corpus import Corpus, lip_opening
from synthesis.features.aam import AAM, Reference
from synthesis.models.rest import CHUNK_S, EASE_S, PAD_S, StreamingGate, VoiceProbe, gate, rest_outside_speech

GRID = Path(__file__).parent / "fixtures" / "grid"
RATE = 16_000
TOLERANCE = 0.02  # mouth widths: the lips at rest stay this close to rest


def opening(aam, y, names, reference=None):
    return lip_opening(aam.shape(np.asarray(y, np.float32), reference).reshape(len(y), -1, 2), names)


def canvas_against_references(root) -> tuple[float, float]:
    """(the canvas face's lip opening at rest, the median of the training sentences' references at rest)."""
    corpus, aam = Corpus(root), AAM.load(Path(root) / "aam.npz")
    names, rest = corpus.meta["landmark_names"], aam.rest_params_[None]
    refs = [opening(aam, rest, names, Reference.load(corpus.path(u, "reference.npz")))[0] for u in corpus.ids("train")]
    return float(opening(aam, rest, names)[0]), float(np.median(refs))


def sounds(seconds: float = 4.0) -> dict[str, np.ndarray]:
    t = np.arange(int(seconds * RATE)) / RATE
    rng = np.random.default_rng(0)
    return {"silence": np.zeros(len(t)), "noise at -60 dBFS": rng.standard_normal(len(t)) * 1e-3,
            "white noise at -20 dBFS": rng.standard_normal(len(t)) * 0.1,
            "a chord": sum(0.2 * np.sin(2 * np.pi * f * t) for f in (220, 277, 330))}


def grid_speech() -> tuple[np.ndarray, int]:
    from synthesis.media import mono, read_audio

    audio, rate = read_audio(GRID / "bbaf2n.mkv")
    return mono(audio).astype(np.float32), rate


# ------------------------------------------------------------------------------------------- the canvas
def test_the_canvas_face_rests_as_the_training_sentences_references_do(tiny_features):
    canvas, references = canvas_against_references(tiny_features)
    assert abs(canvas - references) <= TOLERANCE, (canvas, references)


def test_an_aam_whose_canvas_rested_half_open_is_rebuilt_by_features(tiny_features, tmp_path, capsys, monkeypatch):
    import synthesis.features.aam as aam_module
    from synthesis.features.extract import extract_features

    root = tmp_path / "corpus"
    shutil.copytree(tiny_features, root)
    old = AAM.load(root / "aam.npz")
    monkeypatch.setattr(aam_module, "FORMAT", 4)  # written as the code before the resting canvas wrote it
    old.save(root / "aam.npz")
    monkeypatch.undo()
    manifest = json.loads((root / "features.json").read_text())  # the features were made with it
    (root / "features.json").write_text(json.dumps(manifest | {"aam_hash": old.hash}))
    assert AAM.load(root / "aam.npz").format_ == 4  # it still loads (render, the live page) as it was
    before = (root / Corpus(root).ids()[0] / "visual.npy").stat().st_mtime_ns
    aam = extract_features(root, workers=1, progress=False)
    assert aam.format_ == aam_module.FORMAT == 5 and aam.hash != old.hash
    assert "format 4" in capsys.readouterr().err
    assert (root / Corpus(root).ids()[0] / "visual.npy").stat().st_mtime_ns > before  # every feature redone


def test_too_few_frames_at_rest_warn_and_fall_back(tiny_features):
    from synthesis.corpus.demo_talker import face
    from synthesis.features.aam import AAMConfig, AAMWarning

    frames, landmarks = face.render_frames(face.FaceParams(LD=np.linspace(0, 1, 40), LP=np.zeros(40),
                                                           JA=np.full(40, -4.0), TTX=np.full(40, 4.0),
                                                           TTY=np.zeros(40)))
    rest = np.zeros(40, bool)
    rest[[0, 39]] = True
    with pytest.warns(AAMWarning, match=r"only 2 training frames at rest \(at least 16 wanted\)"):
        aam = AAM(AAMConfig(max_frames=40)).fit(frames, landmarks, rest=rest)
    assert aam.canvas_frame_.shape == frames[0].shape


# ---------------------------------------------------------------------------------------------- the gate
def test_the_gate_is_open_near_heard_speech_and_eases_to_rest_beyond():
    from synthesis.corpus.importer.vad import ONSET_LEAD_S

    flags = np.zeros(100, bool)
    flags[40:60] = True  # speech heard from 1.28 s to 1.92 s
    onset, offset = 40 * CHUNK_S - ONSET_LEAD_S, 60 * CHUNK_S
    t = np.array([onset - PAD_S - EASE_S - 0.01, onset - PAD_S - EASE_S / 2, onset - PAD_S, 1.5,
                  offset + PAD_S, offset + PAD_S + EASE_S / 2, offset + PAD_S + EASE_S + 0.01])
    assert np.allclose(gate(flags, t, reach_s=1.0), [0, 0.5, 1, 1, 1, 0.5, 0])
    # it never looks further ahead than its reach: speech that starts later is not yet heard
    assert gate(flags, np.array([onset - PAD_S]), reach_s=0.05)[0] == 0
    assert not gate(np.zeros(10, bool), t, reach_s=1.0).any()


@pytest.mark.parametrize("name", list(sounds()))
def test_no_speech_is_heard_in_silence_noise_or_a_chord(name):
    probe = VoiceProbe(RATE)
    probe.push(sounds()[name].astype(np.float32), last=True)
    heard = np.flatnonzero(probe.flags) * CHUNK_S
    # a chord that starts from nothing sounds like a voice to Silero for its first few chunks, no longer
    assert not len(heard) or (name == "a chord" and heard.max() < 0.25), heard


def test_speech_is_heard_where_it_is_and_the_stream_gates_as_predict_does():
    audio, rate = grid_speech()
    probe = VoiceProbe(rate)
    probe.push(audio, last=True)
    heard = np.flatnonzero(probe.flags) * CHUNK_S
    # bbaf2n: GRID's own alignment has the speech from 0.95 s to 2.12 s
    assert 0.85 < heard.min() < 1.05 and 2.0 < heard.max() + CHUNK_S < 2.25
    y = np.random.default_rng(1).standard_normal((75, 4)).astype(np.float32)
    rest = np.full(4, 2.0, np.float32)
    offline = rest_outside_speech(y, audio, rate, fps=25, rest=rest, reach_s=0.166)
    assert np.allclose(offline[:5], rest) and np.allclose(offline[30:50], y[30:50], atol=1e-5)
    stream, out, sent = StreamingGate(rate, fps=25, rest=rest, reach_s=0.166), [], 0
    for i in range(0, len(audio), rate // 50):  # 20 ms chunks, frames as the network releases them
        stream.push(audio[i: i + rate // 50])
        ready = min(75, int(((i + rate // 50) / rate - 0.198) * 25) + 1)
        out.append(stream.take(y[sent:max(ready, sent)]))
        sent = max(ready, sent)
    stream.finish()
    out.append(stream.take(y[sent:]))
    assert np.array_equal(np.concatenate(out), offline)


# ------------------------------------------------------------------------------------------- the models
@pytest.fixture(scope="module")
def tiny_hmmi(tiny_features, tmp_path_factory):
    from synthesis.models.hmmi import HMMIConfig, HMMIModel

    path = tmp_path_factory.mktemp("tiny_hmmi") / "hmmi.pt"
    HMMIModel(HMMIConfig(n_mix=1)).fit(Corpus(tiny_features), progress=False).save(path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["SW-DNN", "HMMI"])
def test_a_models_face_rests_on_silence_noise_and_a_chord(kind, tiny_features, tiny_swdnn, tiny_hmmi):
    from synthesis.models import load_model

    model = load_model(tiny_swdnn if kind == "SW-DNN" else tiny_hmmi)
    corpus, aam = Corpus(tiny_features), AAM.load(tiny_features / "aam.npz")
    names = corpus.meta["landmark_names"]
    at_rest = opening(aam, aam.rest_params_[None], names)[0]
    for name, x in sounds().items():
        d = np.abs(opening(aam, model.predict(x.astype(np.float32), RATE), names) - at_rest)
        after = d[int(0.5 * model.fps):] if name == "a chord" else d  # past the chord's first chunks
        assert after.max() <= TOLERANCE, (name, float(after.max()))
    # and speech still moves it
    audio, rate = corpus.audio(corpus.ids("test")[0])
    assert np.abs(opening(aam, model.predict(audio, rate), names) - at_rest).max() > 2 * TOLERANCE
