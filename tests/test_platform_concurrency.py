"""Concurrent answers to the same trial record exactly one (the row-level guard in trial_answer). Runs
where the database serves several connections at once: PostgreSQL (test_platform_postgres.py runs this
file there); the SQLite path is exercised under load by evaluation/loadtest.py."""
from __future__ import annotations

import threading

import pytest
from django.db import connection, connections

from evaluation.study import services
from evaluation.study.models import Trial
from platform_helpers import make_study, media_root  # noqa: F401


def race(n: int, fn) -> list:
    """``fn(i)`` in ``n`` threads released together, each on its own database connection; their results."""
    barrier, results = threading.Barrier(n), []

    def run(i):
        try:
            barrier.wait()
            results.append(fn(i))
        finally:
            connections.close_all()

    threads = [threading.Thread(target=run, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def needs_server_database():
    if connection.vendor != "postgresql":
        pytest.skip("needs a server database; test_platform_postgres.py runs this on PostgreSQL")


def _answer(participant, index):
    return lambda i: services.trial_answer(participant=participant, index=index,
                                           response="real" if i % 2 else "synthesised", reaction_time_ms=100,
                                           played_to_end=True)


@pytest.mark.django_db(transaction=True)
def test_racing_answers_to_one_trial_record_one(make_study):
    needs_server_database()
    participant = services.participant_start(study=make_study("race", 2))
    results = [a.recorded for a in race(8, _answer(participant, 0))]
    assert sorted(results) == [False] * 7 + [True]
    assert Trial.objects.exclude(response="").count() == 1


@pytest.mark.django_db(transaction=True)
def test_racing_answers_to_the_last_trial_record_one_and_complete_once(make_study):
    needs_server_database()
    from evaluation.study.models import Participant

    participant = services.participant_start(study=make_study("race-last", 2))
    n = participant.trials.count()
    for index in range(n - 1):
        _answer(participant, index)(0)
    results = [(a.recorded, a.completed) for a in race(8, _answer(participant, n - 1))]
    assert sorted(results) == [(False, True)] * 7 + [(True, True)]
    assert Trial.objects.filter(participant=participant).exclude(response="").count() == n
    done = Participant.objects.get(pk=participant.pk)
    assert done.completed_at is not None and len(done.completion_code) == 8


@pytest.mark.django_db(transaction=True)
def test_racing_starts_share_the_latin_square_evenly(make_study):
    needs_server_database()
    study = make_study("square", 3, practice=1, design="balanced")
    rows = race(6, lambda i: services.participant_start(study=study).latin_square_row)
    assert sorted(rows) == [0, 0, 1, 1, 2, 2]
