"""``experiment faces``: cheek colour, its flicker and lip sharpness of each condition's clips, on answers
known in advance and on the tiny corpus."""
from __future__ import annotations

import csv

import numpy as np
import pytest


def test_a_cheek_disc_sits_between_the_jaw_and_the_lip_corner_a_fifth_of_a_mouth_up():
    from synthesis.objective.faces import cheek_discs

    names = ["outer_lip_left_corner", "outer_lip_right_corner", "jaw_01", "jaw_09"]
    lm = np.array([[[100.0, 200.0], [150.0, 200.0], [60.0, 180.0], [190.0, 180.0]]])  # a 50 px wide mouth
    discs = cheek_discs(lm, names)
    np.testing.assert_allclose(discs[0, 0], [0.55 * 60 + 0.45 * 100, 0.55 * 180 + 0.45 * 200 - 10, 10])
    np.testing.assert_allclose(discs[0, 1], [0.55 * 190 + 0.45 * 150, 0.55 * 180 + 0.45 * 200 - 10, 10])


def test_the_colour_of_a_disc_is_its_pixels_mean_lab_and_a_sharp_mouth_scores_higher():
    import cv2

    from synthesis.objective.faces import disc_lab, lip_sharpness

    frame = np.zeros((40, 40, 3), np.uint8)
    frame[:, :20] = (200, 120, 90)  # the disc at (10, 20) with radius 5 sees only this colour
    expected = cv2.cvtColor(np.array([[[200, 120, 90]]], np.float32) / 255, cv2.COLOR_RGB2LAB)[0, 0]
    np.testing.assert_allclose(disc_lab(frame, np.array([10.0, 20.0, 5.0])), expected, atol=1e-4)
    stripes = np.zeros((40, 40, 3), np.uint8)
    stripes[::2] = 255
    box = np.array([[0.0, 0.0], [39.0, 39.0]])
    assert lip_sharpness(stripes, box) > 10 * lip_sharpness(cv2.GaussianBlur(stripes, (0, 0), 3), box)


@pytest.mark.slow
def test_faces_measures_every_condition_against_gt(tiny_features, tiny_swdnn, tmp_path):
    from synthesis.cli import main

    assert main(["experiment", "faces", str(tiny_features), "--model", f"SW-DNN={tiny_swdnn}", "--out", str(tmp_path)]) == 0
    rows = {r["condition"]: r for r in csv.DictReader(open(tmp_path / "faces.csv"))}
    assert list(rows) == ["recording", "GT", "SW-DNN", "training mean", "still face"]
    assert float(rows["GT"]["cheek_de76_median"]) == 0 and float(rows["GT"]["flicker_vs_gt"]) == 1
    for r in rows.values():
        assert np.isfinite(float(r["cheek_de76_p95"])) and float(r["lip_sharpness_median"]) > 0
