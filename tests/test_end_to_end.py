"""From a corpus and two trained models to the objective report and a study the platform serves (issue 7).

Tiny models on the tiny corpus: the point is that the parts fit, not the numbers.
"""
import csv
import json
import zipfile

import numpy as np
import pytest

pytestmark = pytest.mark.slow

CONDITION_NAMES = ("GT", "SW-DNN", "HMMI")


@pytest.fixture(scope="module")
def tiny_models(tiny_features, tmp_path_factory):
    from swdnn.network import SWDNNConfig
    from swdnn.train import TrainConfig
    from synthesis.corpus import Corpus
    from synthesis.models.hmmi import HMMIConfig, HMMIModel
    from synthesis.models.swdnn import SWDNNModel

    corpus = Corpus(tiny_features)
    out = tmp_path_factory.mktemp("models")
    sw = SWDNNModel(SWDNNConfig(hidden=64, layers=2), TrainConfig(epochs=3, batch_size=32)).fit(corpus)
    sw.save(out / "swdnn.pt")
    hm = HMMIModel(HMMIConfig(n_mix=1, iterations=1, n_mfcc=13)).fit(corpus, progress=False)
    hm.save(out / "hmmi.pt")
    return out / "swdnn.pt", out / "hmmi.pt"


def test_evaluate_writes_table2_the_figures_and_a_report(tiny_features, tiny_models, tmp_path):
    from synthesis import media
    from synthesis.corpus import Corpus
    from synthesis.objective.evaluate import evaluate

    sw, hm = tiny_models
    corpus = Corpus(tiny_features)
    summary = evaluate(corpus, [("SW-DNN", str(sw)), (None, str(hm))], tmp_path, command="test")

    rows = list(csv.DictReader(open(tmp_path / "table2.csv")))
    assert [r["condition"] for r in rows] == ["SW-DNN", "HMMI", "training mean"]
    for r in rows:
        assert float(r["mse"]) > 0
    # the mean baseline's MSE is what it is by definition: recompute it from the arrays
    mean = np.mean(np.concatenate([
        corpus.visual(u)[np.flatnonzero(_speech(corpus, u))] for u in corpus.ids("train")]), axis=0)
    u = corpus.ids("test")[0]
    gt = corpus.visual(u)[np.flatnonzero(_speech(corpus, u))]
    assert float(rows[2]["mse"]) == pytest.approx(np.mean((gt - mean) ** 2), rel=1e-4)
    # lmd_px: the lip points the mean motion places over the recording against the tracked ones, by hand
    from synthesis.features.aam import AAM, Reference

    aam, names = AAM.load(corpus.aam_path), corpus.meta["landmark_names"]
    lips = [i for i, n in enumerate(names) if n.startswith(("outer_lip_", "inner_lip_"))]
    tracked = corpus.landmarks(u)[np.flatnonzero(_speech(corpus, u))]
    placed = aam.placed(np.repeat(mean[None], len(gt), 0).astype(np.float32), tracked,
                        Reference.load(corpus.path(u, "reference.npz")))
    lmd = np.mean(np.linalg.norm(placed[:, lips] - tracked[:, lips], axis=-1))
    assert float(rows[2]["lmd_px"]) == pytest.approx(lmd, rel=1e-3) and lmd > 0.5
    width = np.mean(np.linalg.norm(tracked[:, names.index("outer_lip_left_corner")]
                                   - tracked[:, names.index("outer_lip_right_corner")], axis=-1))
    assert float(rows[2]["lmd_mouth"]) == pytest.approx(lmd / width, rel=1e-3)
    assert "lmd_px" in (tmp_path / "report.md").read_text()

    for name in ("figure3", "figure4", "figure5", "smoothness"):
        assert (tmp_path / f"{name}.png").stat().st_size > 5000 and (tmp_path / f"{name}.svg").exists()
    report = (tmp_path / "report.md").read_text()
    assert "Table 2" in report and "figure4.png" in report and "59.2" in report
    assert "<table>" in (tmp_path / "report.html").read_text()
    info = media.probe_mp4(tmp_path / "side_by_side.mp4")
    assert info.frames == len(corpus.visual(u)) and info.audio_codec == "aac"
    assert info.width > 2 * info.height  # GT | SW-DNN | HMMI, three renders wide
    assert summary["test_sentences"] == 1


def _speech(corpus, utt):
    from synthesis.objective.evaluate import speech_frames

    n = len(corpus.visual(utt))
    mask = np.zeros(n, bool)
    mask[speech_frames(corpus.phones(utt), n, corpus.fps)] = True
    return mask


def test_evaluate_refuses_a_model_trained_for_another_aam(tiny_features, tiny_models, tmp_path):
    import shutil

    from synthesis.corpus import Corpus
    from synthesis.objective.evaluate import evaluate

    other = tmp_path / "other"
    shutil.copytree(tiny_features, other)
    with np.load(other / "aam.npz") as z:  # another AAM: same arrays, another content hash
        arrays = dict(z)
    arrays["hash"] = np.frombuffer(b"0" * len(bytes(arrays["hash"])), dtype=arrays["hash"].dtype)
    np.savez(other / "aam.npz", **arrays)
    with pytest.raises(ValueError, match="another AAM"):
        evaluate(Corpus(other), [(None, str(tiny_models[0]))], tmp_path / "out")


@pytest.fixture(scope="module")
def bundle(tiny_features, tiny_models, tmp_path_factory):
    from synthesis.bundle import make_bundle
    from synthesis.corpus import Corpus

    out = tmp_path_factory.mktemp("bundle") / "set.zip"
    manifest = make_bundle(Corpus(tiny_features), [(None, str(m)) for m in tiny_models], out, sentences=20,
                           workers=1)
    return out, manifest


def test_a_bundle_holds_one_clip_per_condition_and_nothing_else(bundle):
    path, manifest = bundle
    assert manifest["conditions"] == list(CONDITION_NAMES) and manifest["real_condition"] == "GT"
    assert len(manifest["sentences"]) == 1  # the tiny corpus's whole test split
    names = set(zipfile.ZipFile(path).namelist())
    named = {p for s in manifest["sentences"] for p in s["clips"].values()}
    assert names == named | {"manifest.json"}
    assert json.loads(zipfile.ZipFile(path).read("manifest.json")) == manifest


def test_a_bundle_is_not_overwritten_unless_asked(bundle, tiny_features, tiny_models):
    from synthesis.bundle import make_bundle
    from synthesis.corpus import Corpus

    path, _ = bundle
    before = path.read_bytes()
    with pytest.raises(ValueError, match="already exists"):
        make_bundle(Corpus(tiny_features), [(None, str(tiny_models[0]))], path)
    assert path.read_bytes() == before


@pytest.mark.django_db
def test_the_platform_imports_a_bundle_and_nothing_a_participant_sees_tells_the_condition(bundle, settings, tmp_path):
    import av
    from django.urls import reverse

    from evaluation.study.models import Clip
    from evaluation.study.services import study_import_bundle

    settings.MEDIA_ROOT = str(tmp_path / "media")
    path, manifest = bundle
    study_import_bundle(slug="e2e", zip_path=path, open_study=True)
    clips = list(Clip.objects.filter(sentence__study__slug="e2e"))
    assert sorted(c.condition for c in clips) == sorted(CONDITION_NAMES)
    for clip in clips:
        url = reverse("study:clip", args=[clip.token])
        seen = [clip.path.name, url, clip.token]
        for condition in CONDITION_NAMES:
            for text in seen:
                assert condition.lower() not in text.lower(), (condition, text)
        with av.open(str(clip.path)) as c:
            tags = dict(c.metadata)
            for s in c.streams:
                tags.update(s.metadata)
        blob = " ".join(f"{k}={v}" for k, v in tags.items()).lower()
        for condition in CONDITION_NAMES:
            assert condition.lower() not in blob
        data = clip.path.read_bytes()
        assert b"SW-DNN" not in data and b"HMMI" not in data and b"test-001" not in data
    # every condition's file carries the same kind of metadata: nothing differs but the pictures
    kinds = set()
    for clip in clips:
        with av.open(str(clip.path)) as c:
            kinds.add(tuple(sorted(c.metadata)))
    assert len(kinds) == 1

