"""The paper's selection experiments on a small fake corpus: grids, resuming cell by cell, outputs."""
import csv
import json

import numpy as np
import pytest

from swdnn.network import SWDNNConfig
from synthesis.corpus import Corpus, Phone, write_lab
from synthesis.objective.experiments import (SEARCH_SPACE, ExperimentError, _load, experiment_mfcc, experiment_search,
                                   experiment_windows, mean_baseline, raw_validation_mse, search_trials, window_cells)

SMALL = SWDNNConfig(hidden=16, layers=1, dropout=0.0)


def fake_corpus(root, n_utts=(4, 2, 1)):
    """Feature files only (mfcc.npy, visual.npy, phones.lab): what the experiments read."""
    rng = np.random.default_rng(0)
    w = rng.normal(size=(40, 3))
    split, i = {}, 0
    for name, n in zip(("train", "val", "test"), n_utts):
        split[name] = []
        for _ in range(n):
            utt = f"u{i:03d}"
            i += 1
            (root / utt).mkdir(parents=True)
            mfcc = rng.normal(size=(100, 40)).astype(np.float32)
            c = np.floor(100 * np.arange(30) / 30 + 0.5).astype(int)
            np.save(root / utt / "mfcc.npy", mfcc)
            np.save(root / utt / "visual.npy", (mfcc[c] @ w).astype(np.float32))
            write_lab(root / utt / "phones.lab", [Phone(0, 0.1, "sil"), Phone(0.1, 0.9, "aa"), Phone(0.9, 1.0, "sil")])
            split[name].append(utt)
    (root / "corpus.json").write_text(json.dumps({"name": "fake", "fps": 30, "audio_rate": 16000, "split": split}))
    return Corpus(root)


def test_the_window_grid_has_no_visual_window_longer_than_the_audio_window():
    cells = window_cells()
    assert len(cells) == 2 + 3 + 4 + 5 + 5
    assert {"audio_window": 8, "visual_window": 3} in cells  # 100 ms and 100 ms
    assert {"audio_window": 8, "visual_window": 5} not in cells  # 167 ms > 100 ms
    assert {"audio_window": 32, "visual_window": 9} in cells  # 300 ms <= 340 ms


def test_windows_writes_table1_marks_the_best_cell_and_resumes(tmp_path, capsys):
    corpus = fake_corpus(tmp_path / "c")
    out = tmp_path / "exp"
    rows = experiment_windows(corpus, out, epochs=2, base=SMALL, audio_windows=(8, 16), visual_windows=(1, 3, 5))
    assert [(r["audio_window"], r["visual_window"]) for r in rows] == [(8, 1), (16, 1), (8, 3), (16, 3), (16, 5)]
    table = list(csv.reader((out / "table1.csv").open()))
    z, raw = table[:4], table[5:]  # the z-scored block, a blank row, the raw-units block
    assert z[0] == ["z-scored: visual_window \\ audio_window", "8 (100 ms)", "16 (180 ms)"]
    assert raw[0][0] == "raw AAM units: visual_window \\ audio_window" and table[4] == []
    for block in (z, raw):
        assert [r[0] for r in block[1:]] == ["1 (33 ms)", "3 (100 ms)", "5 (167 ms)"]
        assert block[3][1] == ""  # 167 ms visual > 100 ms audio: not run
        assert sum(c.endswith(" *") for r in block[1:] for c in r) == 1
        assert all(float(c.removesuffix(" *")) > 0 for r in block[1:] for c in r[1:] if c)  # plain numbers
    assert all(np.isfinite(r["val_mse_raw"]) and r["val_mse_raw"] > 0 for r in rows)
    printed = capsys.readouterr().out
    for col, units in (("val_mse", "z-scored"), ("val_mse_raw", "raw AAM units")):
        best = min(rows, key=lambda r: r[col])
        assert f"best in {units}: audio window {best['audio_window']} frames" in printed
    assert (out / "table1.png").stat().st_size > 10_000
    # resume: drop the last finished cell, rerun, only it is trained again
    lines = (out / "results.csv").read_text().splitlines()
    (out / "results.csv").write_text("\n".join(lines[:-1]) + "\n")
    again = experiment_windows(corpus, out, epochs=2, base=SMALL, audio_windows=(8, 16), visual_windows=(1, 3, 5))
    assert "4 of 5 cells done" in capsys.readouterr().out
    assert [r["val_mse"] for r in again[:4]] == [r["val_mse"] for r in rows[:4]]
    assert again[4]["val_mse"] == pytest.approx(rows[4]["val_mse"], rel=1e-6)
    assert len((out / "results.csv").read_text().splitlines()) == 6
    with pytest.raises(ExperimentError, match="other settings.*epochs: 2 there, 3 now"):
        experiment_windows(corpus, out, epochs=3, base=SMALL, audio_windows=(8, 16), visual_windows=(1, 3, 5))


def test_mfcc_sweeps_the_number_of_cepstra(tmp_path, capsys):
    corpus = fake_corpus(tmp_path / "c")
    rows = experiment_mfcc(corpus, tmp_path / "m", epochs=2, base=SMALL, n_mfccs=(13, 40))
    assert [r["n_mfcc"] for r in rows] == [13, 40] and all(np.isfinite(r["val_mse"]) for r in rows)
    assert (tmp_path / "m" / "figure1.png").is_file()
    assert "<- best" in capsys.readouterr().out


def test_the_raw_validation_mse_of_a_network_that_predicts_the_training_mean_is_the_baselines(tmp_path):
    import torch

    from swdnn.network import SWDNN
    from swdnn.train import normaliser_for

    train, val = _load(fake_corpus(tmp_path / "c"), n_mfcc=25)
    net = SWDNN(SWDNNConfig(hidden=8, layers=1, visual_dims=3)).eval()
    with torch.no_grad():  # a zero output layer: z-scored 0 everywhere, the training mean in raw units
        net.net[-1].weight.zero_()
        net.net[-1].bias.zero_()
    z, raw = mean_baseline(train, val)
    assert raw_validation_mse(net, normaliser_for(train), val) == pytest.approx(raw, rel=1e-5)
    assert raw > 10 * z  # the fake visual features' variance is well above 1


def test_search_trials_are_drawn_from_the_papers_ranges_and_ranked(tmp_path, monkeypatch):
    trials = search_trials(200, seed=0)
    assert trials == search_trials(200, seed=0) and trials != search_trials(200, seed=1)
    assert {t["layers"] for t in trials} == set(range(1, 8))
    assert all(100 <= t["hidden"] <= 4000 and 0 <= t["dropout"] <= 0.9 and 1e-5 <= t["lr"] <= 1e-2 for t in trials)
    assert np.mean([t["lr"] < 1e-3 for t in trials]) == pytest.approx(2 / 3, abs=0.1)  # log-uniform
    corpus = fake_corpus(tmp_path / "c")
    monkeypatch.setitem(SEARCH_SPACE, "hidden", (8, 32))  # small networks: a quick test
    monkeypatch.setitem(SEARCH_SPACE, "layers", (1, 2))
    ranked = experiment_search(corpus, tmp_path / "s", trials=2, epochs=1,
                               base=SWDNNConfig(audio_window=24, n_mfcc=40, hidden=16, layers=1))
    assert [r["val_mse"] for r in ranked] == sorted(r["val_mse"] for r in ranked)
    assert {r["trial"] for r in ranked} == {1, 2}
    assert (tmp_path / "s" / "search.png").is_file()
    table = list(csv.DictReader((tmp_path / "s" / "ranked.csv").open()))
    assert [r["rank"] for r in table] == ["1", "2"]
    assert [float(r["val_mse"]) for r in table] == [r["val_mse"] for r in ranked]


def test_a_corpus_without_features_is_refused_with_the_file(tmp_path):
    corpus = fake_corpus(tmp_path / "c")
    (tmp_path / "c" / "u000" / "mfcc.npy").unlink()
    with pytest.raises(ValueError, match=r"u000/mfcc.npy: missing \(run `python -m synthesis features"):
        experiment_mfcc(corpus, tmp_path / "m", epochs=1, base=SMALL, n_mfccs=(13,))


def test_cells_train_in_two_worker_processes_and_resume_alike(tmp_path, capfd):
    corpus = fake_corpus(tmp_path / "c")
    grid = dict(epochs=2, base=SMALL, audio_windows=(8, 16), visual_windows=(1, 3))
    alone = experiment_windows(corpus, tmp_path / "one", **grid)
    out = tmp_path / "two"
    both = experiment_windows(corpus, out, workers=2, **grid)
    assert [(r["audio_window"], r["visual_window"]) for r in both] == [(8, 1), (16, 1), (8, 3), (16, 3)]
    # one torch thread a worker against this process's threads: the same networks to float rounding
    for a, b in zip(alone, both):
        assert b["val_mse"] == pytest.approx(a["val_mse"], rel=1e-3) and b["best_epoch"] == a["best_epoch"]
    assert "epoch 2/2, val" in capfd.readouterr().err  # each worker's progress (its own stderr), one line an epoch
    assert not list(out.glob("*.ckpt"))  # every finished cell's checkpoint removed
    rows = (out / "results.csv").read_text().splitlines()
    (out / "results.csv").write_text("\n".join(rows[:-2]) + "\n")  # two cells lost: both run again, in workers
    again = experiment_windows(corpus, out, workers=2, **grid)
    assert "2 of 4 cells done" in capfd.readouterr().out
    assert sorted(r["val_mse"] for r in again) == pytest.approx(sorted(r["val_mse"] for r in both), rel=1e-6)
    with pytest.raises(ExperimentError, match="--workers 0 must be at least 1"):
        experiment_windows(corpus, out, workers=0, **grid)
