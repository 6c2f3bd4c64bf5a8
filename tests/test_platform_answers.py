"""Answering trials: the first answer stands, only the current trial can be answered, input is checked,
closed studies take nothing, and a finished participant has a completion code."""
from __future__ import annotations

import pytest

from evaluation.study import services
from evaluation.study.models import Trial
from platform_helpers import answer_all, make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


def test_it_refuses_a_second_answer(make_study):
    p = services.participant_start(study=make_study("twice", 2))
    first = services.trial_answer(participant=p, index=0, response="real", reaction_time_ms=300, played_to_end=True)
    again = services.trial_answer(participant=p, index=0, response="synthesised", reaction_time_ms=1, played_to_end=False)
    assert first.recorded and not again.recorded
    trial = Trial.objects.get(participant=p, index=0)
    assert (trial.response, trial.reaction_time_ms, trial.played_to_end) == ("real", 300, True)
    assert Trial.objects.exclude(response="").count() == 1


def test_it_refuses_to_skip_ahead(make_study):
    p = services.participant_start(study=make_study("skip", 2))
    with pytest.raises(services.InvalidInput, match="trial 3 is not the current trial"):
        services.trial_answer(participant=p, index=2, response="real", reaction_time_ms=None, played_to_end=True)
    with pytest.raises(services.InvalidInput, match="trial 99 does not exist"):
        services.trial_answer(participant=p, index=98, response="real", reaction_time_ms=None, played_to_end=True)


@pytest.mark.parametrize("response, rt, message", [
    ("maybe", 10, r"response must be one of \['real', 'synthesised'\], got 'maybe'"),
    ("real", -5, "reaction time must be 0 to 3600000 ms, got -5"),
])
def test_it_refuses_malformed_answers(make_study, response, rt, message):
    p = services.participant_start(study=make_study("bad", 2))
    with pytest.raises(services.InvalidInput, match=message):
        services.trial_answer(participant=p, index=0, response=response, reaction_time_ms=rt, played_to_end=True)
    assert not Trial.objects.exclude(response="").exists()


def test_a_closed_study_takes_no_participants_or_responses(make_study):
    study = make_study("closing", 2)
    p = services.participant_start(study=study)
    services.study_set_open(study, False)
    with pytest.raises(services.StudyClosed):
        services.participant_start(study=study)
    with pytest.raises(services.StudyClosed, match="closed"):
        services.trial_answer(participant=p, index=0, response="real", reaction_time_ms=1, played_to_end=True)
    assert not Trial.objects.exclude(response="").exists()


def test_finishing_gives_a_completion_code(make_study):
    p = services.participant_start(study=make_study("finish", 2))
    last = answer_all(p)
    p.refresh_from_db()
    assert last.completed and p.completed_at is not None and len(p.completion_code) == 8


def test_a_known_recruitment_id_gets_the_same_participant(make_study):
    study = make_study("prolific", 2)
    a = services.participant_start(study=study, prolific_pid="5f0c1a2b3c")
    b = services.participant_start(study=study, prolific_pid="5f0c1a2b3c")
    assert a.pk == b.pk and study.participants.count() == 1
    with pytest.raises(services.InvalidInput, match="PROLIFIC_PID must be 1-64 letters"):
        services.participant_start(study=study, prolific_pid="<script>")


def _statements(context) -> list[str]:
    """The SQL statements run, less the savepoints of the test's own transaction."""
    return [q["sql"] for q in context.captured_queries if "SAVEPOINT" not in q["sql"]]


def test_an_answer_costs_two_statements_and_the_last_one_three(make_study):
    """The answer is the request participants wait on most: one read, one guarded update (docs/capacity.md)."""
    from django.db import connection
    from django.test.utils import CaptureQueriesContext

    p = services.participant_start(study=make_study("cheap", 2))
    n = p.trials.count()
    for index in range(n - 1):
        with CaptureQueriesContext(connection) as context:
            answer = services.trial_answer(participant=p, index=index, response="real", reaction_time_ms=5,
                                           played_to_end=True)
        assert len(_statements(context)) == 2, _statements(context)
        assert answer.recorded and not answer.completed and answer.trial.response == "real"
    with CaptureQueriesContext(connection) as context:
        last = services.trial_answer(participant=p, index=n - 1, response="synthesised", reaction_time_ms=5,
                                     played_to_end=True)
    assert len(_statements(context)) == 3, _statements(context)
    p.refresh_from_db()
    assert last.completed and p.completed_at is not None
    with CaptureQueriesContext(connection) as context:  # answered again (a double click): the first answer stands
        again = services.trial_answer(participant=p, index=n - 1, response="real", reaction_time_ms=5,
                                      played_to_end=True)
    assert len(_statements(context)) == 1, _statements(context)
    assert not again.recorded and again.completed and again.trial.response == "synthesised"
