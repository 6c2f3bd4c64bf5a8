"""``bundle --catch N`` on the tiny corpus: a format 2 bundle whose catch clips the site imports, and a
sync report beside it in which every ordinary clip is within ITU-R BT.1359 and the shifted catch clip is
beyond; a model whose face lags its sound is refused unless --allow-offsets."""
from __future__ import annotations

import csv
import json
import zipfile

import numpy as np
import pytest

pytestmark = pytest.mark.slow


class LateFace:
    """A 'model' whose prediction is the ground truth 0.3 s late: the sound comes 300 ms early."""

    def __init__(self, corpus):
        self.corpus = corpus

    def predict(self, audio, rate):
        for utt in self.corpus.ids():
            visual = self.corpus.visual(utt)
            if len(self.corpus.audio(utt)[0]) == len(audio):
                k = round(0.3 * self.corpus.fps)
                return np.concatenate([np.repeat(visual[:1], k, axis=0), visual[:-k]])
        raise AssertionError("unknown audio")


@pytest.fixture
def gt_only(monkeypatch):
    """Bundles of the ground truth and a named stand-in model, no training needed."""
    import synthesis.models

    def load(aam_path, named, taken=()):
        return {name: model for name, model in named}

    monkeypatch.setattr(synthesis.models, "load_models_for", load)


@pytest.mark.django_db
def test_catch_clips_and_the_sync_report(tiny_features, tmp_path, gt_only, settings):
    from synthesis.bundle import make_bundle
    from synthesis.corpus import Corpus

    corpus = Corpus(tiny_features)
    gt_copy = type("Copy", (), {"predict": lambda self, audio, rate: _visual_of(corpus, audio)})()
    manifest = make_bundle(corpus, [("COPY", gt_copy)], tmp_path / "set.zip", sentences=5, catch=2, workers=1)
    assert manifest["format"] == 2
    assert manifest["catch_trials"] == [{"id": "catch-01", "clip": "clips/catch-01.mp4", "answer": "Synthesised"},
                                        {"id": "catch-02", "clip": "clips/catch-02.mp4", "answer": "Synthesised"}]
    with zipfile.ZipFile(tmp_path / "set.zip") as z:
        assert sorted(z.namelist()) == sorted(["manifest.json", "clips/catch-01.mp4", "clips/catch-02.mp4"]
                                              + [f"clips/test-001-{c}.mp4" for c in ("GT", "COPY")])
        assert json.loads(z.read("manifest.json")) == manifest
    rows = {r["clip"]: r for r in csv.DictReader(open(tmp_path / "set.sync.csv"))}
    ordinary = [r for r in rows.values() if r["checked"] == "yes"]
    assert len(ordinary) == 2 and all(r["verdict"] == "ok" for r in ordinary)
    shifted = rows["clips/catch-01.mp4"]
    assert shifted["condition"] == "catch (shifted)" and shifted["verdict"] == "sound late"
    # its face is the recording's and its sound 500 ms late: the envelope estimate, reported beside, finds it
    assert float(shifted["sound_vs_gt_ms"]) == pytest.approx(500, abs=75)  # one short sentence: 543 measured
    assert rows["clips/catch-02.mp4"]["condition"] == "catch (frozen)" and rows["clips/catch-02.mp4"]["lag_ms"] == ""

    # the site takes it: catch clips stored as condition "catch", sound and picture together
    from evaluation.study.services import study_import_bundle

    settings.MEDIA_ROOT = tmp_path / "media"
    sentence_set = study_import_bundle(slug="tiny", zip_path=tmp_path / "set.zip")
    assert sorted(sentence_set.sentences.exclude(catch_answer="").values_list("key", "clips__condition")) == \
        [("catch-01", "catch"), ("catch-02", "catch")]


def _visual_of(corpus, audio):
    for utt in corpus.ids():
        if len(corpus.audio(utt)[0]) == len(audio):
            return corpus.visual(utt)
    raise AssertionError("unknown audio")


def test_a_clip_whose_face_lags_its_sound_refuses_the_bundle(tiny_features, tmp_path, gt_only):
    from synthesis.bundle import BundleRefused, make_bundle
    from synthesis.corpus import Corpus

    corpus = Corpus(tiny_features)
    with pytest.raises(BundleRefused, match=r"not written: 1 clip\(s\) beyond the ITU-R BT.1359 thresholds .*"
                                            r"clips/test-001-LATE.mp4 \(-\d+ ms, sound early\)"):
        make_bundle(corpus, [("LATE", LateFace(corpus))], tmp_path / "late.zip", sentences=1)
    assert not (tmp_path / "late.zip").exists()
    (late,) = [r for r in csv.DictReader(open(tmp_path / "late.sync.csv")) if r["condition"] == "LATE"]
    assert float(late["lag_ms"]) == pytest.approx(-300, abs=75)  # one short sentence: -251 measured
    make_bundle(corpus, [("LATE", LateFace(corpus))], tmp_path / "late.zip", sentences=1, allow_offsets=True,
                force=True, workers=1)
    assert (tmp_path / "late.zip").exists()


def test_the_raw_recording_is_a_catch_clip_only_when_asked_for(tiny_features):
    from synthesis.bundle import catch_kinds
    from synthesis.corpus import Corpus

    corpus = Corpus(tiny_features)  # the demo talker's: it has no recording but its own render
    assert catch_kinds(corpus, 5) == ["shifted", "frozen", "shifted", "frozen", "shifted"]
    assert catch_kinds(corpus, 3, ("frozen",)) == ["frozen"] * 3
    with pytest.raises(ValueError, match="--catch-kinds recording: .* demo talker's"):
        catch_kinds(corpus, 2, ("shifted", "recording"))
    with pytest.raises(ValueError, match="--catch-kinds shifted,blurred: expected some of shifted, frozen, recording"):
        catch_kinds(corpus, 2, ("shifted", "blurred"))
