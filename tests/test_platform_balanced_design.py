"""The balanced design: each participant sees each sentence once, the conditions counterbalanced by a
Latin square whose rows the server hands out, so analysed responses per clip stay even."""
from __future__ import annotations

from collections import Counter

import pytest

from evaluation.study import selectors, services
from platform_helpers import answer_all, make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


def test_counts_per_clip_stay_even_and_each_sentence_is_seen_once(make_study):
    study = make_study("latin", 5, practice=1, design="balanced")
    for _ in range(6):  # two full rounds of the 3-row square
        p = services.participant_start(study=study)
        analysed = list(p.trials.filter(familiarisation=False).select_related("clip__sentence"))
        assert sorted(t.clip.sentence.key for t in analysed) == [f"latin-{i:03d}" for i in range(2, 7)]
        answer_all(p)
    counts = Counter((r.sentence, r.condition) for r in selectors.responses_for_analysis(study))
    assert len(counts) == 5 * 3  # every clip of every analysed sentence
    assert set(counts.values()) == {2}
    assert sorted(study.participants.values_list("latin_square_row", flat=True)) == [0, 0, 1, 1, 2, 2]


def test_a_withdrawn_participants_row_goes_to_the_next_one(make_study):
    study = make_study("refill", 3, practice=1, design="balanced")
    people = [services.participant_start(study=study) for _ in range(3)]
    assert [p.latin_square_row for p in people] == [0, 1, 2]
    services.participant_delete(participant=people[1], actor="tester")
    assert services.participant_start(study=study).latin_square_row == 1


def test_the_latin_square_rows_give_every_clip_once():
    sentences = [services.PlannedSentence(i, False, {c: 10 * i + j for j, c in enumerate("ABC")}) for i in range(4)]
    seen = Counter()
    for row in range(3):
        plan = services.plan_trials(sentences, conditions=list("ABC"), design="balanced", familiarisation=0,
                                    seed=row, latin_row=row)
        assert len(plan) == 4
        seen.update(clip for clip, _ in plan)
    assert sorted(seen) == sorted(10 * i + j for i in range(4) for j in range(3)) and set(seen.values()) == {1}
