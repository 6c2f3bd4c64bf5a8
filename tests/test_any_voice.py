"""A face for any voice: ``train swdnn --any-voice`` (heard phones and loudness in, not the talker's MFCCs),
its model file, its look-ahead, streaming, and ``experiment voices``."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.features.phones import FILE, PHONES, PhoneFrontEnd, StreamingPhones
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
    """A small any-voice SW-DNN trained through the command line on a copy of the tiny corpus."""
    import shutil

    root = tmp_path_factory.mktemp("any") / "corpus"
    shutil.copytree(tiny_features, root)
    out = root.parent / "any.pt"
    assert main(["train", "swdnn", str(root), "--out", str(out), "--any-voice", "--hidden", "64", "--layers", "2",
                 "--epochs", "3", "--lr", "0.1"]) == 0
    return root, out


def test_the_front_end_hears_phones_in_speech_and_silence_around_it():
    audio, rate = grid_speech()
    x = PhoneFrontEnd().features(audio, rate, 298)
    assert x.shape == (298, len(PHONES) + 1) and np.allclose(x[:, :-1].sum(1), 1)
    phone = np.array(PHONES)[x[:, :-1].argmax(1)]
    # bbaf2n, "bin blue at f two now": GRID's own alignment has the speech from 0.95 s to 2.12 s
    # (a breath at 0.45 s is heard as a consonant or two)
    assert (phone[:80] == "sil").mean() > 0.75 and (phone[110:200] != "sil").mean() > 0.9
    loud = x[:, -1]
    # the vowels within 10 dB of the running peak (0), the room's noise before the speech 5 dB further down
    assert np.percentile(loud[110:200], 90) > -1 and np.percentile(loud[110:200], 90) > np.percentile(loud[:40], 90) + 0.5


def test_streaming_gives_the_same_loudness_and_mostly_the_same_phones():
    audio, rate = grid_speech()
    fe = PhoneFrontEnd()
    offline = fe.features(audio, rate, 298)
    stream, out = StreamingPhones(rate, fe), []
    for i in range(0, len(audio), rate // 50):
        out.append(stream.push(audio[i: i + rate // 50]))
    out.append(stream.finish())
    online = np.concatenate(out)
    assert online.shape == offline.shape
    assert np.allclose(online[:, -1], offline[:, -1], atol=1e-4)
    # the live decoder's running cepstral mean and partial paths differ from the whole utterance's a little
    assert (online[:, :-1].argmax(1) == offline[:, :-1].argmax(1)).mean() > 0.6


@pytest.mark.slow
def test_an_any_voice_model_records_its_inputs_and_keeps_the_papers_look_ahead(any_voice):
    root, path = any_voice
    model = load_model(path)
    assert model.phones == PhoneFrontEnd() and model.config.n_mfcc == len(PHONES) + 1
    assert torch.load(path, weights_only=True)["inputs"]["kind"] == "phones"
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


def test_a_model_file_from_before_any_voice_loads_as_the_papers_mfcc_swdnn(tiny_swdnn, tmp_path):
    state = torch.load(tiny_swdnn, weights_only=True)
    state.pop("inputs", None)
    torch.save(state, tmp_path / "old.pt")
    model = load_model(tmp_path / "old.pt")
    assert model.phones is None and model.lookahead_ms == pytest.approx(PAPER_LOOKAHEAD_MS, abs=0.1)
    state["inputs"] = {"kind": "wav2vec"}
    torch.save(state, tmp_path / "future.pt")
    with pytest.raises(ValueError, match=r"future\.pt: inputs of kind 'wav2vec'; this version knows 'mfcc' and 'phones'"):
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
