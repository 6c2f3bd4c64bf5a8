"""A face for any voice: ``train swdnn --any-voice`` (phone posteriors and loudness in, not the talker's MFCCs),
its front end, its model file, its look-ahead, streaming, the live page, and ``experiment voices``."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from chromium import requires_chromium
from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.features.phones import FILE, PHONES, PosteriorFrontEnd, aligned, to_16k
from synthesis.media import frame_count
from synthesis.models import load_model

GRID = Path(__file__).parent / "fixtures" / "grid"
PAPER_LOOKAHEAD_MS = 198.3  # the MFCC SW-DNN's at 32 / 3 frames and 30 fps


def grid_speech():
    from synthesis.media import mono, read_audio

    audio, rate = read_audio(GRID / "bbaf2n.mkv")
    return mono(audio).astype(np.float32), rate


@pytest.fixture(scope="module")
def any_voice(tiny_features, tmp_path_factory):
    """A small any-voice SW-DNN trained through the command line on a copy of the tiny corpus, as long as
    ``tiny_swdnn``: enough that its face moves in speech."""
    import shutil

    root = tmp_path_factory.mktemp("any") / "corpus"
    shutil.copytree(tiny_features, root)
    out = root.parent / "any.pt"
    assert main(["train", "swdnn", str(root), "--out", str(out), "--any-voice", "--hidden", "64", "--layers", "2",
                 "--epochs", "30", "--lr", "0.1"]) == 0
    return root, out


def test_the_posteriors_hear_phones_in_speech_and_silence_around_it():
    audio, rate = grid_speech()
    x = PosteriorFrontEnd().features(audio, rate, 298)
    assert x.shape == (298, len(PHONES) + 1) and x.dtype == np.float32
    assert np.allclose(x[:, :-1].sum(1), 1, atol=1e-5)
    heard, sil = np.array(PHONES)[x[:, :-1].argmax(1)], x[:, PHONES.index("sil")]
    # bbaf2n, "bin blue at f two now": GRID's alignment has the speech from 0.95 s to 2.12 s; before it the
    # room's quiet is silence, a breath or a closure, in it the phones of the words
    assert sil[:90].mean() > 0.15 and sil[100:205].mean() < 0.02
    assert (heard[100:205] != "sil").mean() > 0.95 and len(set(heard[100:205])) > 10
    loud = x[:, -1]
    # the vowels within 10 dB of the running peak (0), the room's noise before the speech 5 dB further down
    assert np.percentile(loud[110:200], 90) > -1 and np.percentile(loud[110:200], 90) > np.percentile(loud[:40], 90) + 0.5


def test_streamed_posteriors_equal_the_files():
    audio, rate = grid_speech()
    fe = PosteriorFrontEnd()
    offline = fe.features(audio, rate, 298)
    for chunk in (rate // 50, 4096):
        stream, out = fe.stream(rate), []
        for i in range(0, len(audio), chunk):
            out.append(stream.push(audio[i: i + chunk]))
            # every frame is out once the sound covers its window and the delta-deltas' frames ahead
            assert sum(map(len, out)) >= int((min(i + chunk, len(audio)) / rate * 1000 - fe.analysis_ms) / 10)
        out.append(stream.finish())
        assert np.allclose(np.concatenate(out), offline, atol=1e-5)


def test_the_cepstra_are_pocketsphinxs_own():
    """Fed back into PocketSphinx's decoder, this front end's cepstra decode to the phones it hears in the sound."""
    import os

    import pocketsphinx

    from synthesis.features import acoustic

    audio, rate = grid_speech()
    x = to_16k(audio, rate)
    path = os.path.join(pocketsphinx.get_model_path(), "en-us")
    hyps = []
    for feed in ("raw", "cep"):
        d = pocketsphinx.Decoder(hmm=os.path.join(path, "en-us"), allphone=os.path.join(path, "en-us-phone.lm.bin"),
                                 lm=None, lw=2.0, samprate=16000, bestpath=False, loglevel="FATAL")
        d.start_utt()
        if feed == "raw":
            d.process_raw((np.clip(x, -1, 1) * 32767).astype("<i2").tobytes(), full_utt=True)
        else:
            d.process_cep(acoustic.cepstra(x).astype(np.float32).tobytes(), full_utt=True)
        d.end_utt()
        hyps.append([s.word for s in d.seg() if s.word not in ("SIL", "+NSN+", "+SPN+")])
    import difflib

    # the one-best path flips on small differences (the sound's decoder pads a last frame into its cepstral mean);
    # a front end a little off decodes to something else: without the lifter 0.0, scaled by 0.7 0.33, log10 0.30
    assert len(hyps[0]) > 10 and difflib.SequenceMatcher(None, *hyps).ratio() > 0.55, hyps


def test_the_acoustic_models_files_are_read_whole():
    from synthesis.features.acoustic import shipped_model

    m = shipped_model()
    assert len(m.phones) == 42 and "SIL" in m.phones and m.sen2phone.shape == (5126,)
    # each senone's mixture weights over a stream's 128 codewords sum to one (less the sendump's rounding)
    total = np.exp(m.log_weights).sum(1)
    assert total.shape == (3, 5126) and 0.85 < total.min() and total.max() < 1.01
    # the context-independent senones, 3 a phone, come first
    assert list(m.sen2phone[:6]) == [0, 0, 0, 1, 1, 1]


def test_the_phone_scores_are_each_phones_best_senone_by_the_book():
    """The float32 scorer against the sums written out in float64: per senone, over each stream, the log of
    its mixture weights times its phone's Gaussians; per phone, its best senone; a frame alone as a whole
    sentence's frames."""
    from scipy.special import logsumexp

    from synthesis.features import acoustic

    m = acoustic.shipped_model()
    audio, rate = grid_speech()
    c = acoustic.CausalMean().remove(acoustic.cepstra(to_16k(audio, rate)))
    feats = acoustic.streams(c[110 - acoustic.CONTEXT:116 + acoustic.CONTEXT])  # 6 frames of speech: "blue"
    var = np.maximum(m.vars.astype(np.float64), acoustic.VAR_FLOOR)
    book = np.zeros((6, len(m.sen2phone)))
    for f, x in enumerate(feats):
        mu, v = m.means[:, f].astype(np.float64), var[:, f]  # (phones, 128, 13)
        ll = -0.5 * (np.log(2 * np.pi * v).sum(-1)[None] + (((x[:, None, None] - mu[None]) ** 2) / v[None]).sum(-1))
        ll = np.where((m.vars[:, f] == 0).all(-1)[None], -np.inf, ll)  # (frames, phones, 128)
        dens = ll[:, m.sen2phone]  # each senone's phone's Gaussians
        book += logsumexp(dens + m.log_weights[f].T.astype(np.float64)[None], axis=-1)
    expected = np.stack([book[:, m.sen2phone == p].max(1) for p in range(len(m.phones))], 1)
    scores = m.phone_scores(feats)
    assert scores.shape == (6, 42) and np.abs(scores - expected).max() < 1e-3 * np.abs(expected).max()
    alone = np.concatenate([m.phone_scores([x[i:i + 1] for x in feats]) for i in range(6)])
    assert np.abs(alone - scores).max() < 1e-4 * np.abs(expected).max()
    assert m.phone_scores([x[:0] for x in feats]).shape == (0, 42)


def test_training_inputs_are_half_what_was_said(tiny_features):
    corpus = Corpus(tiny_features)
    utt = corpus.ids("train")[0]
    audio, rate = corpus.audio(utt)
    n = len(np.load(corpus.path(utt, "mfcc.npy")))
    fe = PosteriorFrontEnd()
    heard, taught = fe.features(audio, rate, n), fe.training_frames(audio, rate, n, corpus.phones(utt))
    said = aligned(corpus.phones(utt), n)
    assert np.allclose(taught[:, :-1], 0.5 * said + 0.5 * heard[:, :-1]) and np.array_equal(taught[:, -1], heard[:, -1])
    assert (taught[:, :-1].max(1) >= 0.5).all() and np.allclose(taught[:, :-1].sum(1), 1, atol=1e-5)


@pytest.mark.slow
def test_an_any_voice_model_records_its_inputs_and_keeps_the_papers_look_ahead(any_voice):
    root, path = any_voice
    model = load_model(path)
    assert model.phones == PosteriorFrontEnd() and model.config.n_mfcc == len(PHONES) + 1
    state = torch.load(path, weights_only=True)
    assert state["inputs"]["kind"] == "ppg"
    # four training sentences are too little speech to tell their talker's voice from others
    assert "too few to tell the training talker's voice from others" in state["own_voice"]["skipped"]
    assert model.lookahead_ms <= PAPER_LOOKAHEAD_MS + 0.5 and model.config.audio_shift > 0
    assert (root / Corpus(root).ids("train")[0] / FILE).is_file()  # its training inputs, kept for a resumed run
    audio, rate = grid_speech()
    n = frame_count(len(audio) / rate, model.fps)
    assert model.predict(audio, rate).shape == (n, model.config.visual_dims)
    # streaming: every frame is out once the sound is its look-ahead past it
    stream, sent = model.stream(rate), 0
    for i in range(0, len(audio), rate // 50):
        sent += len(stream.push(audio[i: i + rate // 50]))
        heard_ms = (i + rate // 50) / rate * 1000
        assert sent >= int((heard_ms - model.lookahead_ms) / 1000 * model.fps)
    assert sent + len(stream.finish()) == n


def demo_speech(root):
    from synthesis.media import mono

    corpus = Corpus(root)
    audio, rate = corpus.audio(corpus.ids("test")[0])
    return mono(audio).astype(np.float32), rate


@pytest.fixture(scope="module")
def two_voices(tiny_features, tmp_path_factory):
    """An any-voice SW-DNN with its training talker's network, trained on a copy of the tiny corpus, whose four
    sentences are let through as enough speech for a talker model."""
    import shutil

    from synthesis.features import talker

    root = tmp_path_factory.mktemp("two") / "corpus"
    shutil.copytree(tiny_features, root)
    out = root.parent / "two.pt"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(talker, "MIN_FRAMES", 100)
        mp.setattr(talker, "MIN_VAL", 1)
        assert main(["train", "swdnn", str(root), "--out", str(out), "--any-voice", "--hidden", "64", "--layers", "2",
                     "--epochs", "10", "--lr", "0.1"]) == 0
    return root, out


def test_the_talker_gate_starts_on_any_voice_and_takes_the_talkers_network_for_its_voice_alone():
    from synthesis.features.talker import MEMORY, PRIOR, TalkerModel

    rng = np.random.default_rng(0)

    def voice(centre, n_sentences):  # (streams, background, speech) of sentences of 200 speech frames
        return [(rng.normal(centre, 1, (200, 39)), np.zeros(200), np.ones(200, bool)) for _ in range(n_sentences)]

    model = TalkerModel.fit(voice(0.0, 20), voice(0.0, 5))
    assert model.low < model.high
    frames, background, _ = voice(0.0, 1)[0]
    loud, quiet = np.ones(200, bool), np.zeros(200, bool)
    gate = model.gate()
    assert (gate.frames(model.scores(frames, background), quiet) == 0).all()  # silence tells nothing: still any voice
    w = gate.frames(model.scores(frames, background), loud)
    assert w[0] < 0.25 and (w[2 * PRIOR:] == 1).all()  # the training talker's after a fifth of a second of speech
    other, _, _ = voice(1.5, 1)[0]
    assert (model.gate().frames(model.scores(other, background), loud) == 0).all()
    # a voice that changes: after its memory of speech, the gate forgets the training talker
    changed = np.concatenate([other] * (MEMORY // 200 + 2))
    w = gate.frames(model.scores(changed, np.zeros(len(changed))), np.ones(len(changed), bool))
    assert w[-1] == 0


@pytest.mark.slow
def test_an_any_voice_model_with_its_talkers_network_streams_as_it_predicts(two_voices):
    from synthesis.models.swdnn import TwoVoices

    root, path = two_voices
    model = load_model(path)
    state = torch.load(path, weights_only=True)
    assert isinstance(model.net_, TwoVoices) and model.phones.talker is not None
    assert model.config.n_mfcc == len(PHONES) + 2 and state["own_voice"]["best_epoch"] >= 1
    assert model.lookahead_ms <= PAPER_LOOKAHEAD_MS + 0.5
    for audio, rate in (demo_speech(root), grid_speech()):
        stream, out = model.stream(rate), []
        for i in range(0, len(audio), rate // 50):
            out.append(stream.push(audio[i: i + rate // 50]))
        out.append(stream.finish())
        assert np.allclose(np.concatenate(out), model.predict(audio, rate), atol=1e-2)


@pytest.mark.slow
def test_experiment_voices_says_how_sure_the_talker_gate_was_of_each_voice(two_voices, tiny_swdnn, tmp_path):
    root, path = two_voices
    out = tmp_path / "voices"
    assert main(["experiment", "voices", str(root), "--model", f"two={path}", "--model", f"paper={tiny_swdnn}",
                 "--out", str(out)]) == 0
    (row,) = pd.read_csv(out / "gate.csv").to_dict("records")  # the model with a gate, on the corpus's voice
    assert (row["model"], row["sentences"]) == ("two", len(Corpus(root).ids("test")))
    assert row["low"] < row["high"] and row["score_min"] <= row["score_median"] <= row["score_max"]
    assert 0 <= row["at_one"] <= 1 - row["at_zero"] <= 1
    assert main(["experiment", "voices", str(root), "--model", f"paper={tiny_swdnn}", "--out", str(out)]) == 0
    assert not (out / "gate.csv").exists()  # no model with a gate this time


@pytest.mark.slow
def test_the_two_voices_network_is_one_network_or_the_other_or_between(two_voices):
    from synthesis.models.swdnn import log_phones

    _, path = two_voices
    net = load_model(path).net_
    cfg = net.config
    z = torch.randn(3, cfg.audio_window, cfg.n_mfcc) * 0.1
    z[:, :, -1] = torch.tensor([0.0, 1.0, 0.25])[:, None]
    with torch.inference_mode():
        out = net(z.flatten(1))
        x = z[:, :, :-1]
        anyone = net.any(x.flatten(1))
        own = net.own(((log_phones(x * net.any_std + net.any_mean) - net.own_mean) / net.own_std).flatten(1))
    assert torch.equal(out[0], anyone[0]) and torch.allclose(out[1], own[1], atol=1e-5)
    assert torch.allclose(out[2], 0.75 * anyone[2] + 0.25 * own[2], atol=1e-5)
    assert not torch.allclose(anyone, own, atol=1e-2)


@pytest.mark.slow
def test_no_own_voice_trains_the_network_for_any_voice_alone(tiny_features, tmp_path):
    import shutil

    root = tmp_path / "corpus"
    shutil.copytree(tiny_features, root)
    assert main(["train", "swdnn", str(root), "--out", str(tmp_path / "any.pt"), "--any-voice", "--no-own-voice",
                 "--hidden", "32", "--layers", "1", "--epochs", "2"]) == 0
    model = load_model(tmp_path / "any.pt")
    assert model.phones == PosteriorFrontEnd() and model.config.n_mfcc == len(PHONES) + 1
    assert torch.load(tmp_path / "any.pt", weights_only=True)["own_voice"] is None


def test_a_model_file_from_before_any_voice_loads_as_the_papers_mfcc_swdnn(tiny_swdnn, tmp_path):
    state = torch.load(tiny_swdnn, weights_only=True)
    state.pop("inputs", None)
    torch.save(state, tmp_path / "old.pt")
    model = load_model(tmp_path / "old.pt")
    assert model.phones is None and model.lookahead_ms == pytest.approx(PAPER_LOOKAHEAD_MS, abs=0.1)
    state["inputs"] = {"kind": "wav2vec"}
    torch.save(state, tmp_path / "future.pt")
    with pytest.raises(ValueError, match=r"future\.pt: inputs of kind 'wav2vec'; this version knows 'mfcc' and 'ppg'"):
        load_model(tmp_path / "future.pt")


@pytest.mark.slow
def test_experiment_voices_writes_a_row_per_model_and_voice(tiny_features, tiny_swdnn, tmp_path):
    out = tmp_path / "voices"
    assert main(["experiment", "voices", str(tiny_features), "--model", f"paper={tiny_swdnn}", "--out", str(out)]) == 0
    table = pd.read_csv(out / "voices.csv")
    assert list(table.columns) == ["model", "voice", "sentences", "lip_r", "lip_r_se", "envelope_r"]
    (row,) = table.to_dict("records")
    corpus = Corpus(tiny_features)
    assert (row["model"], row["voice"], row["sentences"]) == ("paper", corpus.name, len(corpus.ids("test")))
    assert -1 <= row["lip_r"] <= 1 and -1 <= row["envelope_r"] <= 1
    assert (out / "voices.png").stat().st_size > 10_000


def test_a_face_that_does_not_move_scores_zero():
    from synthesis.objective.voices import pearson

    assert pearson(np.zeros(20), np.arange(20)) == 0.0
    assert pearson(np.arange(20), np.arange(20) * 2 + 1) == pytest.approx(1.0)


@pytest.mark.browser
@pytest.mark.slow
@requires_chromium()
def test_the_live_page_with_an_any_voice_model_follows_a_real_voice_and_rests_in_its_pauses(any_voice, tmp_path):
    """A GRID recording (another talker's real voice) between pauses through the fake microphone, one pass."""
    import json
    import urllib.request

    from live_helpers import live_page_with_sound

    from synthesis.media import write_wav

    root, path = any_voice
    audio, rate = grid_speech()
    pause_s = 1.5
    pause = np.zeros(int(pause_s * rate), np.float32)
    write_wav(tmp_path / "speech.wav", np.concatenate([pause, audio, pause]), rate)
    period = 2 * pause_s + len(audio) / rate
    with live_page_with_sound(root, path, tmp_path / "speech.wav") as (_, page, base, _, face):
        page.click("#live-start")
        page.wait_for_function("window.liveLog.length && window.liveLog[window.liveLog.length - 1].time_s > %f"
                               % period, timeout=60000)
        log = page.evaluate("window.liveLog")
        page.wait_for_timeout(1500)  # a latency report reaches the server
        stats = json.load(urllib.request.urlopen(base + "/stats"))
    t = np.array([f["time_s"] for f in log])
    mouth = np.array([f["mouth"] for f in log])[t < period]
    t = t[t < period]
    # bbaf2n's words are from 0.95 s to 2.12 s of the clip; before 1.2 s the file is digital silence
    words = (t > pause_s + 1.05) & (t < pause_s + 2.02)
    pauses = (t < pause_s - 0.3) | (t > pause_s + len(audio) / rate + 0.3)
    assert words.sum() > 8 and pauses.sum() > 8
    assert np.ptp(mouth[pauses]) < 0.5  # at rest: the same face, frame after frame
    assert np.ptp(mouth[words]) > 2 and np.std(mouth[words]) > 5 * max(np.std(mouth[pauses]), 0.05)
    assert stats["lookahead_ms"] == pytest.approx(load_model(path).lookahead_ms, abs=0.1)
    assert stats["lookahead_ms"] <= PAPER_LOOKAHEAD_MS + 0.5
    print(f"mouth in the words {np.ptp(mouth[words]):.1f} px, in the pauses {np.ptp(mouth[pauses]):.2f} px; "
          f"latency p50 {stats['latency_ms_p50']:.0f} ms, p95 {stats['latency_ms_p95']:.0f} ms, "
          f"look-ahead {stats['lookahead_ms']} ms")
    assert stats["latency_reports"] > 0 and stats["latency_ms_p95"] <= stats["lookahead_ms"] + 60
