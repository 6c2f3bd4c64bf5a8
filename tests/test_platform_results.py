"""The exported aggregates equal an independent recomputation from responses.csv, and the statistics
give answers known in advance."""
from __future__ import annotations

import csv
import io
import math
import random
from collections import defaultdict
from statistics import NormalDist

import pytest

from evaluation.study import services, stats
from evaluation.study.export import export_results
from platform_helpers import answer_all, make_study, media_root  # noqa: F401


def read_csv(path):
    return list(csv.DictReader(io.StringIO(path.read_text())))


def wilson_by_hand(k, n):
    z = 1.959963984540054
    p = k / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return centre - half, centre + half


@pytest.mark.django_db
def test_exported_aggregates_equal_a_recomputation_from_responses_csv(make_study, tmp_path):
    study = make_study("agg", 4, familiarisation=5)
    rng = random.Random(7)
    realism = {"GT": 0.8, "SW-DNN": 0.6, "HMMI": 0.3}
    for _ in range(7):
        p = services.participant_start(study=study)
        answer_all(p, lambda t: "real" if rng.random() < realism[t.clip.condition] else "synthesised")
    out = tmp_path / "results"
    names = sorted(path.name for path in export_results(study, out))
    assert names == sorted(["responses.csv", "per_sentence.csv", "per_condition.csv", "pairwise.csv",
                            "per_participant.csv", "mixed_effects.csv", "figure2.png", "figure2.svg"])
    responses = read_csv(out / "responses.csv")
    assert len(responses) == 7 * 12
    assert set(responses[0]) >= {"participant", "trial_index", "sentence", "condition", "response",
                                 "reaction_time_ms", "played_to_end", "familiarisation", "excluded",
                                 "exclusion_reason"}
    kept = [r for r in responses if r["familiarisation"] == "0"]
    assert len(kept) == 7 * 7
    kept = [r for r in kept if r["excluded"] == "false"]  # an excluded participant leaves every aggregate
    by_sentence, by_condition = defaultdict(list), defaultdict(list)
    for r in kept:
        value = 1 if r["response"] == "real" else 0
        by_sentence[(r["sentence"], r["condition"])].append(value)
        by_condition[r["condition"]].append(value)
    exported = read_csv(out / "per_sentence.csv")
    assert {(r["sentence"], r["condition"]) for r in exported if int(r["n"])} == set(by_sentence)
    for row in exported:
        values = by_sentence.get((row["sentence"], row["condition"]), [])
        assert int(row["n"]) == len(values) and int(row["real"]) == sum(values)
        if values:
            assert float(row["mean_real"]) == pytest.approx(sum(values) / len(values), abs=1e-6)
            low, high = wilson_by_hand(sum(values), len(values))
            assert float(row["ci95_low"]) == pytest.approx(max(0, low), abs=1e-6)
            assert float(row["ci95_high"]) == pytest.approx(min(1, high), abs=1e-6)
    for row in read_csv(out / "per_condition.csv"):
        values = by_condition[row["condition"]]
        assert int(row["n"]) == len(values)
        assert float(row["mean_real"]) == pytest.approx(sum(values) / len(values), abs=1e-6)
    pairwise = read_csv(out / "pairwise.csv")
    assert len(pairwise) == 6 and {r["test"].split()[0] for r in pairwise} == {"fisher_exact", "wilcoxon_signed_rank"}
    assert all(float(r["p"]) <= float(r["p_holm"]) <= 1 for r in pairwise)
    # d' per participant and synthetic condition, recomputed with the log-linear correction
    counts = defaultdict(lambda: [0, 0])
    for r in kept:
        counts[(r["participant"], r["condition"])][0] += r["response"] == "real"
        counts[(r["participant"], r["condition"])][1] += 1
    z = NormalDist().inv_cdf
    expected = {}
    for (participant, condition), (k, n) in counts.items():
        if condition != "GT" and (participant, "GT") in counts:
            hk, hn = counts[(participant, "GT")]
            expected[(participant, condition)] = z((hk + 0.5) / (hn + 1)) - z((k + 0.5) / (n + 1))
    detection = read_csv(out / "per_participant.csv")
    assert len(detection) == len(expected) >= 7  # a participant whose GT clips all fell in familiarisation has none
    for row in detection:
        assert float(row["d_prime"]) == pytest.approx(expected[(row["participant"], row["synthetic_condition"])], abs=1e-5)
    assert (out / "figure2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (out / "figure2.svg").read_bytes()[:500]


def test_wilson_interval_matches_the_textbook_value():
    # Wilson (1927) / Newcombe (1998) example: 81 of 263 -> 0.2553 to 0.3662
    low, high = stats.wilson_interval(81, 263)
    assert (round(low, 4), round(high, 4)) == (0.2553, 0.3662)
    assert stats.wilson_interval(0, 10)[0] == pytest.approx(0, abs=1e-12)
    assert stats.wilson_interval(10, 10)[1] == pytest.approx(1, abs=1e-12)


def test_holm_adjusts_step_down():
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_d_prime_of_a_perfect_observer_is_large_and_of_a_guesser_is_zero():
    perfect = [stats.Response("p", f"s{i}", c, int(c == "GT")) for i in range(20) for c in ("GT", "X")]
    guess = [stats.Response("q", f"s{i}", c, i % 2) for i in range(20) for c in ("GT", "X")]
    (d1,) = stats.detection(perfect, real_condition="GT", conditions=["GT", "X"])
    (d2,) = stats.detection(guess, real_condition="GT", conditions=["GT", "X"])
    assert d1.d_prime > 3 and d1.criterion == pytest.approx(0)
    assert d2.d_prime == pytest.approx(0) and d2.hit_rate == pytest.approx(10.5 / 21)
