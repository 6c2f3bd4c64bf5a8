"""Each participant's first responses (the study's setting, 5 by default) are familiarisation: stored,
flagged, and excluded from every aggregate; practice sentences supply them when the bundle has any."""
from __future__ import annotations

import pytest

from evaluation.study import selectors, services
from evaluation.study.export import results_files
from evaluation.study.models import Trial
from platform_helpers import answer_all, make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


def test_the_first_five_responses_are_stored_flagged_and_excluded(make_study):
    study = make_study("fam", 4)  # 12 clips, familiarisation 5
    services.study_update(study, exclude_straight_lining=False)  # all analysed answers alike, on purpose
    p = services.participant_start(study=study)
    # the familiarisation trials are answered "real", every analysed one "synthesised"
    answer_all(p, lambda t: "real" if t.familiarisation else "synthesised")
    trials = list(p.trials.order_by("index"))
    assert [t.familiarisation for t in trials] == [True] * 5 + [False] * 7
    assert all(t.response for t in trials)  # stored, not deleted
    analysed = selectors.responses_for_analysis(study)
    assert len(analysed) == 7 and all(r.real == 0 for r in analysed)
    per_condition = results_files(study)["per_condition.csv"].decode().splitlines()[1:]
    assert sum(int(line.split(",")[1]) for line in per_condition) == 7
    assert all(line.split(",")[2] == "0" for line in per_condition)  # no "real" counted anywhere
    responses = results_files(study)["responses.csv"].decode().splitlines()
    assert len(responses) == 1 + 12 and sum(line.split(",")[8] == "1" for line in responses[1:]) == 5


def test_the_number_of_familiarisation_trials_follows_the_study(make_study):
    study = make_study("fam3", 4, familiarisation=3)
    p = services.participant_start(study=study)
    assert p.trials.filter(familiarisation=True).count() == 3
    assert list(p.trials.filter(familiarisation=True).values_list("index", flat=True)) == [0, 1, 2]


def test_practice_sentences_supply_the_familiarisation_trials(make_study):
    study = make_study("prac", 3, practice=2)
    p = services.participant_start(study=study)
    trials = list(p.trials.select_related("clip__sentence").order_by("index"))
    assert len(trials) == 5 + 9  # five practice trials, then every clip of the three analysed sentences
    assert all(t.familiarisation and t.clip.sentence.practice for t in trials[:5])
    assert all(not t.familiarisation and not t.clip.sentence.practice for t in trials[5:])
    answer_all(p)
    assert {r.sentence for r in selectors.responses_for_analysis(study)} == {"prac-003", "prac-004", "prac-005"}
    assert "prac-001" not in results_files(study)["per_sentence.csv"].decode()


def test_each_participant_has_their_own_stored_order(make_study):

    study = make_study("order", 6)
    orders = set()
    for _ in range(4):
        p = services.participant_start(study=study)
        order = tuple(p.trials.order_by("index").values_list("clip_id", flat=True))
        assert len(order) == 18 and len(set(order)) == 18  # every sentence in every condition, once
        orders.add(order)
        # the stored seed reproduces the order
        sentences = [services.PlannedSentence(s.position, s.practice, {c.condition: c.id for c in s.clips.all()})
                     for s in study.sentences.prefetch_related("clips")]
        plan = services.plan_trials(sentences, conditions=study.conditions(), design="all", familiarisation=5,
                                    seed=p.seed, latin_row=None)
        assert tuple(c for c, _ in plan) == order
    assert len(orders) == 4
    assert Trial.objects.count() == 4 * 18
