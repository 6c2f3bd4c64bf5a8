"""The objective evaluation's arithmetic, against answers worked out by hand."""
import numpy as np
import pytest

from synthesis.objective import evaluate as ev
from synthesis.corpus import Phone

PHONES = [Phone(0.0, 0.2, "sil"), Phone(0.2, 0.5, "b"), Phone(0.5, 0.9, "aa"), Phone(0.9, 1.0, "sil")]


def test_speech_frames_run_from_the_first_to_the_last_non_silence_phone():
    idx = ev.speech_frames(PHONES, 30, 30)
    assert idx[0] == 6 and idx[-1] == 26  # 6/30 = 0.2 s, 26/30 = 0.867 s < 0.9 s
    assert len(idx) == 21


def test_every_frame_belongs_to_the_phone_it_lies_in():
    owner = ev.frame_phones(PHONES, 30, 30)
    assert owner[0] == 0 and owner[5] == 0 and owner[6] == 1 and owner[15] == 2 and owner[29] == 3


def test_mse_is_the_mean_over_frames_and_dimensions():
    gt = np.zeros((4, 2))
    pred = np.array([[1, 0], [0, 0], [2, 0], [0, 0]], float)
    assert ev.sentence_mse(pred, gt) == pytest.approx((1 + 4) / 8)


def test_correlation_is_averaged_over_dimensions_and_skips_constant_ones():
    gt = np.array([[0, 1, 5], [1, 2, 5], [2, 3, 5], [3, 4, 5]], float)
    pred = np.stack([gt[:, 0], -gt[:, 1], gt[:, 2]], axis=1)
    assert ev.sentence_correlation(pred, gt) == pytest.approx(0.0)  # (+1 + -1) / 2; the constant one is left out
    assert ev.sentence_correlation(gt, gt) == pytest.approx(1.0)


def test_standard_error_uses_the_sample_deviation():
    m, se = ev.mean_se([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5 and se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)


def test_holm_adjusts_like_the_textbook():
    # p = 0.01, 0.04, 0.03 -> sorted 0.01*3 = 0.03, 0.03*2 = 0.06, max(0.06, 0.04) = 0.06
    assert ev.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_per_phoneme_pools_the_frames_of_every_instance():
    sent = ev.Sentence("u1", PHONES, np.zeros((30, 2)), ev.speech_frames(PHONES, 30, 30))
    pred = np.zeros((30, 2))
    pred[6:15] = 2.0  # the /b/ frames: squared error 4
    sent.preds["M"] = pred
    inst = ev.phone_errors([sent], "M", 30)
    assert [r["phone"] for r in inst] == ["b", "aa"]
    rows = {r["phone"]: r for r in ev.per_phoneme(inst)}
    assert rows["b"]["mse"] == pytest.approx(4.0) and rows["aa"]["mse"] == 0.0
    assert rows["b"]["frames"] == 9


def test_the_report_html_has_its_tables_and_images():
    page = ev.markdown_to_html("# T\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![F](f.png)\n", "t")
    assert "<th>a</th>" in page and "<td>2</td>" in page and '<img src="f.png"' in page


def test_smoothness_is_the_mean_absolute_frame_to_frame_change():
    traj = np.array([[0.0, 0.0], [1.0, -2.0], [1.0, 0.0]])
    assert ev.mean_abs_delta(traj) == pytest.approx((1 + 2 + 0 + 2) / 4)


def test_the_error_of_the_change_punishes_jitter_and_over_smoothing_but_not_an_offset():
    t = np.linspace(0, 2 * np.pi, 60)
    gt = np.stack([np.sin(t), np.cos(t)], axis=1)
    assert ev.change_error(gt + 5.0, gt) == pytest.approx(0.0, abs=1e-12)  # moves exactly as the truth
    jitter = gt + 0.05 * np.array([[1, -1]]) * (-1.0) ** np.arange(60)[:, None]
    flat = np.repeat(gt.mean(0, keepdims=True), 60, axis=0)
    assert ev.change_error(jitter, gt) == pytest.approx(0.1)  # alternating +-0.05: each change off by 0.1
    assert ev.change_error(flat, gt) == pytest.approx(ev.mean_abs_delta(gt))  # no movement at all
