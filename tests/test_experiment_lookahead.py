"""``experiment lookahead``: one SW-DNN per look-ahead at one budget, scored on the test split as Table 2."""
from __future__ import annotations

import csv

import pytest

pytestmark = pytest.mark.slow


def test_each_look_ahead_gets_its_model_scored_on_the_test_split_and_a_figure(tiny_features, tiny_swdnn, tmp_path,
                                                                             capsys):
    from synthesis.cli import main

    args = ["experiment", "lookahead", str(tiny_features), "--lookahead-ms", "0,60,198", "--epochs", "1",
            "--model", f"reference={tiny_swdnn}", "--out", str(tmp_path)]
    assert main(args) == 0
    rows = list(csv.DictReader(open(tmp_path / "lookahead.csv")))
    assert [r["model"] for r in rows] == ["SW-DNN"] * 3 + ["reference"]
    looks = [float(r["true_lookahead_ms"]) for r in rows[:3]]
    # 0 ms is below what any frame needs at 30 fps: trained at that floor, 31.7 ms
    assert looks[0] == pytest.approx(31.7) and looks[1] <= 60 and looks[2] == pytest.approx(198.3)
    assert [float(r["visual_shift"]) for r in rows[:3]] == [1, 1, 0]
    for r in rows:
        assert float(r["test_mse"]) > 0 and float(r["lmd_px"]) > 0
    assert (tmp_path / "lookahead.png").stat().st_size > 10_000
    # a second run resumes: every cell is done, nothing is trained again
    capsys.readouterr()
    assert main(args) == 0
    assert "3 of 3 cells done" in capsys.readouterr().out
