"""``python -m synthesis features``: the files it writes, their sizes, resuming, refusing a broken corpus."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from synthesis.features.aam import AAM, aam_hash
from synthesis.features.mfcc import mfcc, n_mfcc_frames
from synthesis.cli import main
from synthesis.corpus import Corpus
from synthesis.bench.features import bench
from synthesis.features.extract import FeaturesError, extract_features, reconstruction_report
from synthesis.media import frame_count, read_video_frames


def test_every_utterance_gets_mfcc_and_visual_of_the_contracted_sizes(tiny_features):
    c = Corpus(tiny_features)
    aam = AAM.load(c.aam_path)
    manifest = json.loads((tiny_features / "features.json").read_text())
    assert manifest["aam_hash"] == aam_hash(c.aam_path) == aam.hash
    for utt in c.ids():
        audio, rate = c.audio(utt)
        d = len(audio) / rate
        m, v = c.mfcc(utt), c.visual(utt)
        assert m.shape == (n_mfcc_frames(d), 40) and m.dtype == np.float32
        assert v.shape == (frame_count(d, c.fps), aam.n_params) and v.dtype == np.float32
        assert np.array_equal(m, mfcc(audio, rate))


def test_visual_rows_are_the_aam_encoding_of_each_video_frame_from_its_sentences_reference(tiny_features):
    from synthesis.corpus import rest_frames
    from synthesis.features.aam import Reference

    c = Corpus(tiny_features)
    aam = AAM.load(c.aam_path)
    assert aam.models_motion
    utt = c.ids("test")[0]
    video, lms, visual = read_video_frames(c.path(utt, "video.mp4")), c.landmarks(utt), c.visual(utt)
    reference = Reference.load(c.path(utt, "reference.npz"))
    for k in (0, len(visual) // 2, min(len(video), len(lms)) - 1):
        np.testing.assert_allclose(visual[k], aam.encode(video[k], lms[k], reference), rtol=1e-4, atol=1e-2)
    # the reference is the mean face of the frames at rest, so their motion averages to no motion at all
    rest = rest_frames(c.phones(utt), len(visual), c.fps)
    assert 0 < reference.frames == rest.sum() < len(visual)
    np.testing.assert_allclose(visual[rest].mean(0), aam.rest_params_, atol=1e-2 * np.sqrt(aam.combined_variances_[0]))
    # the mouth moves: the parameters are not constant over the sentence
    assert visual.std(0).max() > 0.1 * np.sqrt(aam.combined_variances_[0])


def test_the_aam_reconstructs_test_frames_within_30_db_and_1_px(tiny_features):
    c = Corpus(tiny_features)
    r = reconstruction_report(c, AAM.load(c.aam_path), max_frames=30)
    assert r["psnr_db_mean"] >= 30 and r["rmse_px_max"] <= 1.0, r


def test_the_report_prints_the_dimensions_and_psnr_and_writes_nothing(tiny_features, capsys):
    before = sorted((p, p.stat().st_mtime_ns) for p in tiny_features.rglob("*"))
    assert main(["features", str(tiny_features), "--report"]) == 0
    out = capsys.readouterr().out
    aam = AAM.load(Corpus(tiny_features).aam_path)
    assert f"AAM: {aam.n_params} parameters" in out
    psnr_db = float(out.split("PSNR inside the mesh ")[1].split(" dB")[0])
    assert psnr_db >= 30
    assert sorted((p, p.stat().st_mtime_ns) for p in tiny_features.rglob("*")) == before


def test_a_second_run_redoes_only_what_is_missing(tiny_features, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(tiny_features, root)
    c = Corpus(root)
    gone, kept = c.ids()[0], c.ids()[1]
    c.path(gone, "visual.npy").unlink()
    before = c.path(kept, "visual.npy").stat().st_mtime_ns
    aam_before = c.aam_path.stat().st_mtime_ns
    extract_features(root, workers=1, progress=False)
    assert c.path(gone, "visual.npy").is_file()
    assert np.array_equal(c.visual(gone), Corpus(tiny_features).visual(gone))
    assert c.path(kept, "visual.npy").stat().st_mtime_ns == before
    assert c.aam_path.stat().st_mtime_ns == aam_before


@pytest.mark.slow
def test_another_aam_makes_every_file_again(tiny_features, tmp_path):
    root = tmp_path / "c"
    shutil.copytree(tiny_features, root)
    c = Corpus(root)
    manifest = json.loads((root / "features.json").read_text())
    manifest["aam_hash"] = "0" * 16  # as if the files were made with another AAM
    (root / "features.json").write_text(json.dumps(manifest))
    stamp = {u: c.path(u, "mfcc.npy").stat().st_mtime_ns for u in c.ids()}
    extract_features(root, workers=1, progress=False)
    assert all(c.path(u, "mfcc.npy").stat().st_mtime_ns != stamp[u] for u in c.ids())


def test_it_refuses_a_corpus_that_corpus_check_fails(tiny_corpus, tmp_path, capsys):
    root = tmp_path / "broken"
    shutil.copytree(tiny_corpus, root)
    utt = Corpus(root).ids("train")[0]
    (root / utt / "landmarks.npy").unlink()
    with pytest.raises(FeaturesError, match=rf"(?s)corpus check` finds 1 problem; fix it first:.*{utt}/landmarks.npy: missing"):
        extract_features(root, workers=1, progress=False)
    assert not (root / "aam.npz").exists()
    assert main(["features", str(root)]) == 2
    assert "landmarks.npy: missing" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_reports_speeds_as_multiples_of_real_time(tiny_features):
    r = bench(Corpus(tiny_features), utterances=2)
    assert r["utterances"] == 2 and r["frames"] > 0
    for key in ("encode_x_realtime", "render_x_realtime"):
        assert r[key] > 0
    assert [m["rate"] for m in r["mfcc"]] == [16000, 44100, 48000]
    assert all(m["x_realtime"] > 0 and m["matmul"] > 0 for m in r["mfcc"])
