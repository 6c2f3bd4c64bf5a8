"""The mixed-effects logistic regression recovers effects chosen in advance (its 95% intervals cover the
truth in at least 85% of 50 seeded simulated studies), and the planning line's arithmetic is the
textbook design effect. ``pytest tests/test_study_mixed_effects.py -s -m slow`` prints the coverage."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from evaluation.study import stats

CONDITIONS = ["GT", "SW-DNN", "HMMI"]
TRUTH = {"GT": 1.0, "SW-DNN - GT": -0.5, "HMMI - GT": -1.5}  # log-odds of GT, log-odds ratios of the others


def simulate(seed: int, *, participants=24, sentences=12, participant_sd=0.8, sentence_sd=0.5):
    """Every participant judges every sentence in every condition: logit = b + u_participant + v_sentence."""
    rng = np.random.default_rng(seed)
    u, v = rng.normal(0, participant_sd, participants), rng.normal(0, sentence_sd, sentences)
    beta = {"GT": TRUTH["GT"], "SW-DNN": TRUTH["GT"] + TRUTH["SW-DNN - GT"], "HMMI": TRUTH["GT"] + TRUTH["HMMI - GT"]}
    return [stats.Response(f"p{p}", f"s{s}", c, int(rng.random() < 1 / (1 + math.exp(-(beta[c] + u[p] + v[s])))))
            for p in range(participants) for s in range(sentences) for c in CONDITIONS]


@pytest.mark.slow
def test_the_intervals_cover_the_true_effects_in_at_least_85_percent_of_50_studies():
    covered = {term: 0 for term in TRUTH}
    estimates = {term: [] for term in TRUTH}
    for seed in range(50):
        fit = stats.mixed_effects(simulate(seed), conditions=CONDITIONS, real_condition="GT")
        for e in fit.effects:
            covered[e.term] += e.low <= TRUTH[e.term] <= e.high
            estimates[e.term].append(e.estimate)
    for term in TRUTH:
        print(f"{term:12s} truth {TRUTH[term]:+.2f}  mean estimate {np.mean(estimates[term]):+.3f}  "
              f"95% interval covers the truth in {covered[term]} of 50")
    assert all(n >= 0.85 * 50 for n in covered.values()), covered


def test_it_names_the_terms_and_gives_each_condition_its_probability():
    fit = stats.mixed_effects(simulate(0), conditions=CONDITIONS, real_condition="GT")
    assert [e.term for e in fit.effects] == ["GT", "SW-DNN - GT", "HMMI - GT"]
    assert (fit.n, fit.participants, fit.sentences) == (24 * 12 * 3, 24, 12)
    gt, sw, hm = fit.effects
    assert gt.prob == pytest.approx(1 / (1 + math.exp(-gt.estimate)))
    assert hm.prob == pytest.approx(1 / (1 + math.exp(-(gt.estimate + hm.estimate))))
    assert hm.prob_low < hm.prob < hm.prob_high and hm.p < 1e-6
    assert 0.4 < fit.participant_sd < 1.3


def test_too_little_data_gives_no_fit():
    one = [r for r in simulate(0) if r.participant == "p0"]
    assert stats.mixed_effects(one, conditions=CONDITIONS, real_condition="GT") is None


def test_the_planning_line_uses_the_design_effect_of_the_between_participant_variance():
    # two participants, 10 answers each in one condition: 8 and 2 judged real
    responses = [stats.Response(p, f"s{i}", "X", int(i < k)) for p, k in (("a", 8), ("b", 2)) for i in range(10)]
    (plan,) = stats.planning(responses, ["X"], target=0.05)
    p = (10 + 2) / (20 + 4)  # Agresti-Coull rate
    between = ((0.8 - 0.5) ** 2 + (0.2 - 0.5) ** 2) / 1  # variance of the per-participant proportions
    rho = (between - p * (1 - p) / 10) / (p * (1 - p))
    deff = 1 + (10 - 1) * rho
    z = 1.959963984540054
    assert plan.icc == pytest.approx(rho) and plan.design_effect == pytest.approx(deff)
    assert plan.half_width == pytest.approx(z * math.sqrt(p * (1 - p) * deff / 20))
    assert plan.participants_needed == math.ceil(z * z * p * (1 - p) * deff / (0.05 ** 2 * 10))
    assert plan.line().startswith("X: 50% judged real, ±")
    # answers independent of the participant: no clustering, the design effect is 1
    flat = [stats.Response(p, f"s{i}", "X", i % 2) for p in "abcd" for i in range(10)]
    (plan,) = stats.planning(flat, ["X"])
    assert plan.design_effect == pytest.approx(1.0) and plan.participants_needed == math.ceil(z * z * 0.25 / (0.0025 * 10))


def test_a_study_whose_answers_separate_gets_no_estimates_and_no_error():
    # every clip judged real: the MLE of every log-odds is infinite (the export once failed here)
    responses = [stats.Response(f"p{p}", f"s{s}", c, 1) for p in range(3) for s in range(2) for c in CONDITIONS]
    assert stats.mixed_effects(responses, conditions=CONDITIONS, real_condition="GT") is None


@pytest.mark.parametrize("seed", range(6))
def test_one_condition_answered_all_alike_gets_no_estimates_and_no_error(seed):
    # every GT clip judged real, the others at random: quasi-separation, the GT log-odds run off towards
    # infinity with a huge standard error (the export once failed here with an OverflowError)
    rng = random.Random(seed)
    responses = [stats.Response(f"p{p}", f"s{s}", c, 1 if c == "GT" else int(rng.random() < 0.5))
                 for p in range(4) for s in range(4) for c in CONDITIONS]
    assert stats.mixed_effects(responses, conditions=CONDITIONS, real_condition="GT") is None
