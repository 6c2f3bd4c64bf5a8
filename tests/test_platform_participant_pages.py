"""A participant through the pages: consent, instructions, trials (a reload resumes the same trial),
completion; recruitment parameters stored; no second start; closed studies refuse."""
from __future__ import annotations

import re

import pytest

from evaluation.study.models import Participant, Trial
from platform_helpers import make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db


def start(client, slug, query=""):
    assert client.get(f"/s/{slug}/{query}").status_code == 200
    fields = dict(re.findall(r'name="(PROLIFIC_PID|STUDY_ID|SESSION_ID)" value="([^"]*)"',
                             client.get(f"/s/{slug}/{query}").content.decode()))
    return client.post(f"/s/{slug}/", {"consent": "yes", **fields})


def current(client, slug):
    page = client.get(f"/s/{slug}/trial/")
    assert page.status_code == 200, page.status_code
    html = page.content.decode()
    number, total = map(int, re.search(r"Trial (\d+) of (\d+)", html).groups())
    return number, total, re.search(r'src="(/clip/[0-9a-f]{32}/)"', html).group(1), html


def answer(client, slug, number, response="real"):
    return client.post(f"/s/{slug}/trial/", {"index": number, "response": response, "rt_ms": "420", "played": "1"})


def test_a_participant_completes_the_study(client, make_study):
    make_study("pages", 2, familiarisation=2)
    assert start(client, "pages").url == "/s/pages/instructions/"
    assert "6</strong> short videos" in client.get("/s/pages/instructions/").content.decode()
    for k in range(1, 7):
        number, total, clip, html = current(client, "pages")
        assert (number, total) == (k, 6)
        for label in ("Real", "Synthesised"):
            assert re.search(rf'<button type="submit" name="response" value="\w+" class="answer" disabled[^>]*>{label}</button>', html)
        assert "playsinline" in html and "controls " not in html
        reply = answer(client, "pages", number, "real" if k % 2 else "synthesised")
        assert reply.status_code == 302
    assert reply.url == "/s/pages/done/"
    p = Participant.objects.get()
    done = client.get("/s/pages/done/").content.decode()
    assert p.completion_code and p.completion_code in done
    assert list(p.trials.values_list("response", flat=True)) == ["real", "synthesised"] * 3
    assert set(p.trials.values_list("reaction_time_ms", flat=True)) == {420}


def test_a_reload_resumes_at_the_same_trial(client, make_study):
    make_study("resume", 2)
    start(client, "resume")
    answer(client, "resume", 1)
    answer(client, "resume", 2)
    first = current(client, "resume")
    again = current(client, "resume")
    assert first[:3] == again[:3] and first[0] == 3
    assert client.get("/s/resume/").url == "/s/resume/trial/"  # the entry page too
    trial = Trial.objects.get(index=2)
    presented = trial.presented_at
    current(client, "resume")
    trial.refresh_from_db()
    assert trial.presented_at == presented  # the first showing is what counts


def test_an_old_trial_posted_again_keeps_its_first_answer(client, make_study):
    make_study("back", 2)
    start(client, "back")
    answer(client, "back", 1, "real")
    assert answer(client, "back", 1, "synthesised").status_code == 302  # e.g. the back button
    assert Trial.objects.get(index=0).response == "real"
    assert current(client, "back")[0] == 2


def test_malformed_answers_get_a_readable_400(client, make_study):
    make_study("garbage", 2)
    start(client, "garbage")
    reply = client.post("/s/garbage/trial/", {"index": "one", "response": "real"})
    assert reply.status_code == 400 and "index and rt_ms must be whole numbers" in reply.content.decode()
    reply = client.post("/s/garbage/trial/", {"index": "1", "response": "dunno"})
    assert reply.status_code == 400 and "response must be one of" in reply.content.decode()
    assert not Trial.objects.exclude(response="").exists()


def test_recruitment_parameters_are_stored_and_a_finished_participant_cannot_start_again(client, make_study):
    make_study("prolific", 1, familiarisation=0)
    start(client, "prolific", "?PROLIFIC_PID=abc123&STUDY_ID=st9&SESSION_ID=se7")
    p = Participant.objects.get()
    assert (p.prolific_pid, p.recruitment_study_id, p.recruitment_session_id) == ("abc123", "st9", "se7")
    for k in (1, 2, 3):
        answer(client, "prolific", k)
    client.cookies.clear()  # a new browser, same recruitment id
    assert client.get("/s/prolific/?PROLIFIC_PID=abc123").url == "/s/prolific/done/"
    assert client.post("/s/prolific/", {"consent": "yes", "PROLIFIC_PID": "abc123"}).url == "/s/prolific/done/"
    assert Participant.objects.count() == 1


def test_the_same_session_cannot_start_again(client, make_study):
    make_study("session", 1, familiarisation=0)
    start(client, "session")
    for k in (1, 2, 3):
        answer(client, "session", k)
    assert client.post("/s/session/", {"consent": "yes"}).url == "/s/session/done/"
    assert Participant.objects.count() == 1


def test_consent_is_required(client, make_study):
    make_study("consent", 1)
    reply = client.post("/s/consent/", {})
    assert reply.status_code == 400 and "after agreeing" in reply.content.decode()
    assert Participant.objects.count() == 0


def test_a_closed_study_refuses_new_and_current_participants(client, make_study):
    study = make_study("closed", 2)
    start(client, "closed")
    study.is_open = False
    study.save()
    number = 1
    reply = answer(client, "closed", number)
    assert reply.status_code == 403 and "This study is closed" in reply.content.decode()
    other = client.__class__()
    assert other.get("/s/closed/").status_code == 403
    assert other.post("/s/closed/", {"consent": "yes"}).status_code == 403
    assert Participant.objects.count() == 1 and not Trial.objects.exclude(response="").exists()


def test_nothing_a_participant_sees_names_the_condition(client, make_study):
    make_study("blind", 2)
    start(client, "blind")
    for k in range(1, 7):
        _, _, clip_url, html = current(client, "blind")
        for word in ("GT", "SW-DNN", "HMMI", "blind-00"):
            # as a word: a random CSRF token may hold the letters "GT"
            assert not re.search(rf"(?<![A-Za-z0-9]){re.escape(word)}(?![A-Za-z0-9])", html), word
        reply = client.get(clip_url)
        assert reply["Content-Type"] == "video/mp4" and "Content-Disposition" not in reply
        answer(client, "blind", k)
