"""The sound check before the first trial: a pass leads on to the instructions; two failures end the
session politely with no trials, stored, with the study's screen-out code or redirect; a setting turns
it off."""
from __future__ import annotations

import re

import pytest

from evaluation.study import selectors, services
from evaluation.study.models import Participant
from platform_helpers import make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


def enter(client, slug):
    return client.post(f"/s/{slug}/", {"consent": "yes"})


def tones_on_page(client, slug) -> int:
    page = client.get(f"/s/{slug}/sound-check/")
    assert page.status_code == 200
    return int(re.search(r'data-tones="(\d+)"', page.content.decode()).group(1))


def test_a_participant_who_hears_the_tones_goes_on(client, make_study):
    make_study("hear", 2, sound_check=True)
    assert enter(client, "hear").url == "/s/hear/sound-check/"
    assert client.get("/s/hear/trial/").url == "/s/hear/sound-check/"  # no trial before the check
    p = Participant.objects.get()
    n = tones_on_page(client, "hear")
    assert n == services.sound_check_tones(p) and 3 <= n <= 7
    assert client.post("/s/hear/sound-check/", {"heard": str(n)}).url == "/s/hear/instructions/"
    p.refresh_from_db()
    assert p.sound_check_passed_at and p.sound_check_failures == 0
    assert client.get("/s/hear/trial/").status_code == 200
    assert client.get("/s/hear/sound-check/").url == "/s/hear/trial/"


def test_one_failure_plays_another_sequence_and_two_end_the_session(client, make_study):
    study = make_study("deaf", 2, sound_check=True, design="balanced")
    services.study_update(study, screen_out_code="SCREEN42",
                          screen_out_redirect_url="https://recruit.example/out?cc={code}")
    enter(client, "deaf")
    p = Participant.objects.get()
    first = tones_on_page(client, "deaf")
    reply = client.post("/s/deaf/sound-check/", {"heard": str(first + 1)})
    assert reply.status_code == 200 and "not the number of tones" in reply.content.decode()
    assert "Attempt 2 of 2" in reply.content.decode()
    p.refresh_from_db()
    assert p.sound_check_failures == 1 and services.sound_check_tones(p) == tones_on_page(client, "deaf")
    assert client.post("/s/deaf/sound-check/", {"heard": "x"}).status_code == 400  # not counted
    assert client.post("/s/deaf/sound-check/", {"heard": "0"}).url == "/s/deaf/screened-out/"
    p.refresh_from_db()
    assert p.screened_out_at and p.sound_check_failures == 2 and p.trials.count() == 0 and not p.completed_at
    page = client.get("/s/deaf/screened-out/").content.decode()
    assert "SCREEN42" in page and "https://recruit.example/out?cc=SCREEN42" in page
    for url in ("/s/deaf/", "/s/deaf/trial/", "/s/deaf/instructions/", "/s/deaf/sound-check/", "/s/deaf/done/"):
        assert client.get(url).url == "/s/deaf/screened-out/", url
    summary = selectors.study_summary(study)
    assert (summary.participants, summary.screened_out, summary.responses) == (1, 1, 0)
    # a screened-out participant takes no Latin-square row from those who take part
    assert services.participant_start(study=study).latin_square_row == p.latin_square_row


def test_the_setting_turns_the_check_off(client, make_study):
    make_study("quiet", 2, sound_check=False)
    assert enter(client, "quiet").url == "/s/quiet/instructions/"
    assert client.get("/s/quiet/sound-check/").url == "/s/quiet/trial/"
