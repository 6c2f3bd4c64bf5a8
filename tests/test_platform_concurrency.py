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


@pytest.mark.django_db(transaction=True)
def test_racing_answers_to_one_trial_record_one(make_study):
    if connection.vendor != "postgresql":
        pytest.skip("needs a server database; test_platform_postgres.py runs this on PostgreSQL")
    study = make_study("race", 2)
    participant = services.participant_start(study=study)
    barrier, results = threading.Barrier(8), []

    def answer(response):
        try:
            barrier.wait()
            results.append(services.trial_answer(participant=participant, index=0, response=response,
                                                 reaction_time_ms=100, played_to_end=True).recorded)
        finally:
            connections.close_all()

    threads = [threading.Thread(target=answer, args=("real" if i % 2 else "synthesised",)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == [False] * 7 + [True]
    assert Trial.objects.exclude(response="").count() == 1


@pytest.mark.django_db(transaction=True)
def test_racing_answers_to_the_last_trial_record_one_and_complete_once(make_study):
    if connection.vendor != "postgresql":
        pytest.skip("needs a server database; test_platform_postgres.py runs this on PostgreSQL")
    from evaluation.study.models import Participant

    study = make_study("race-last", 2)
    participant = services.participant_start(study=study)
    n = participant.trials.count()
    for index in range(n - 1):
        services.trial_answer(participant=participant, index=index, response="real", reaction_time_ms=100,
                              played_to_end=True)
    barrier, results = threading.Barrier(8), []

    def answer(response):
        try:
            barrier.wait()
            a = services.trial_answer(participant=participant, index=n - 1, response=response,
                                      reaction_time_ms=100, played_to_end=True)
            results.append((a.recorded, a.completed))
        finally:
            connections.close_all()

    threads = [threading.Thread(target=answer, args=("real" if i % 2 else "synthesised",)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == [(False, True)] * 7 + [(True, True)]
    assert Trial.objects.filter(participant=participant).exclude(response="").count() == n
    done = Participant.objects.get(pk=participant.pk)
    assert done.completed_at is not None and len(done.completion_code) == 8


@pytest.mark.django_db(transaction=True)
def test_racing_starts_share_the_latin_square_evenly(make_study):
    if connection.vendor != "postgresql":
        pytest.skip("needs a server database; test_platform_postgres.py runs this on PostgreSQL")
    study = make_study("square", 3, practice=1, design="balanced")
    barrier, rows = threading.Barrier(6), []

    def start():
        try:
            barrier.wait()
            rows.append(services.participant_start(study=study).latin_square_row)
        finally:
            connections.close_all()

    threads = [threading.Thread(target=start) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(rows) == [0, 0, 1, 1, 2, 2]
