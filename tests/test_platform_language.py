"""A study's language (issue 36): set at import and in the dashboard, English without one, refused without a
catalogue or once participants have answered; its pages speak it whatever the browser asks, with the
answer labels and their shortcuts translated and the stored and exported answers the canonical codes."""
from __future__ import annotations

import csv
import io
import re

import pytest
from django.core.management import call_command
from django.core.management.base import CommandError

from evaluation.study import services
from evaluation.study.export import results_files
from evaluation.study.models import Participant, Study
from platform_helpers import make_study, manifest_for, media_root, write_bundle  # noqa: F401
from test_platform_participant_pages import answer, start

pytestmark = pytest.mark.django_db


def trial_page(client, slug: str) -> str:
    reply = client.get(f"/s/{slug}/trial/")
    assert reply.status_code == 200, reply.status_code
    return reply.content.decode()


def answer_buttons(html: str) -> list[tuple[str, str, str]]:
    """(value, key, label) of each answer button of a page."""
    return re.findall(r'<button type="submit" name="response" value="([^"]+)" class="answer" disabled '
                      r'data-key="([^"]+)" aria-keyshortcuts="[^"]+">([^<]+)</button>', html)


def test_a_study_without_a_language_is_english(client, make_study):
    study = make_study("plain", 1)
    assert study.language == "en"
    assert '<html lang="en">' in client.get("/s/plain/").content.decode()


def test_the_import_sets_the_language_and_refuses_one_without_a_catalogue(tmp_path, media_root, capsys):
    bundle = write_bundle(tmp_path / "set.zip", manifest_for(2))
    with pytest.raises(CommandError, match=r"no catalogue for language 'xx'; the languages there are: en, de, es"):
        call_command("import_sentence_set", str(bundle), "--study", "nowhere", "--language", "xx")
    assert not Study.objects.exists()  # refused before anything was imported
    call_command("import_sentence_set", str(bundle), "--study", "berlin", "--language", "de", "--open")
    assert Study.objects.get(slug="berlin").language == "de"
    assert "language de" in capsys.readouterr().out


def test_a_change_of_language_is_refused_once_participants_have_answered(client, make_study, tmp_path):
    study = make_study("madrid", 2)
    services.study_update(study, language="es")  # no answers yet: free to change
    start(client, "madrid")
    answer(client, "madrid", 1)
    with pytest.raises(services.InvalidInput, match="cannot change from 'es' to 'de': participants have given 1 answers"):
        services.study_update(study, language="de")
    services.study_update(study, language="es", title="the same language")  # unchanged: accepted
    bundle = write_bundle(tmp_path / "more.zip", manifest_for(1, prefix="more"))
    with pytest.raises(CommandError, match="cannot change from 'es' to 'en'"):
        call_command("import_sentence_set", str(bundle), "--study", "madrid", "--language", "en")
    assert Study.objects.get(slug="madrid").sentences.count() == 2  # and nothing was added
    assert Study.objects.get(slug="madrid").language == "es"


def test_the_dashboard_sets_the_language_and_says_why_it_refuses(client, make_study, django_user_model):
    make_study("dash", 2)
    client.force_login(django_user_model.objects.create_user("ada", password="x", is_staff=True))
    settings = {"action": "settings", "title": "Dash", "design": "all", "familiarisation_trials": 1,
                "rushing_rt_ms": 150, "rushing_share": 0.25, "catch_failures": 0}
    page = client.get("/dashboard/dash/").content.decode()
    assert re.search(r'<option value="de">de: Deutsch</option>', page)
    assert client.post("/dashboard/dash/", settings | {"language": "xx"}).status_code == 200
    assert Study.objects.get(slug="dash").language == "en"
    assert client.post("/dashboard/dash/", settings | {"language": "de"}).status_code == 302
    assert Study.objects.get(slug="dash").language == "de"
    other = client.__class__()
    start(other, "dash")
    answer(other, "dash", 1)
    reply = client.post("/dashboard/dash/", settings | {"language": "es"})
    assert reply.status_code == 200 and "cannot change from &#x27;de&#x27; to &#x27;es&#x27;" in reply.content.decode()
    assert Study.objects.get(slug="dash").language == "de"


def test_a_german_study_speaks_german_whatever_the_browser_asks(client, make_study):
    study = make_study("bonn", 2, familiarisation=1)
    services.study_update(study, language="de")
    consent = client.get("/s/bonn/", HTTP_ACCEPT_LANGUAGE="es, en;q=0.8").content.decode()
    assert '<html lang="de">' in consent and "Bevor Sie beginnen" in consent
    assert "Sie sehen kurze Videos eines sprechenden Gesichts und sollen bei jedem entscheiden" in consent
    start(client, "bonn")
    instructions = client.get("/s/bonn/instructions/", HTTP_ACCEPT_LANGUAGE="en").content.decode()
    assert "<strong>6</strong> kurze Videos" in instructions and "die ersten <strong>1</strong> zur Übung" in instructions
    html = trial_page(client, "bonn")
    assert "Durchgang 1 von 6" in html
    assert answer_buttons(html) == [("real", "e", "Echt"), ("synthesised", "s", "Synthetisch")]
    assert "<kbd>E</kbd> Echt, <kbd>S</kbd> Synthetisch." in html  # the shortcuts follow the labels, shown
    assert client.get("/s/bonn/trial/")["Content-Language"] == "de"


def test_the_experimenters_own_texts_are_shown_as_written(client, make_study):
    study = make_study("own", 1)
    services.study_update(study, language="es", consent_text="Bitte zustimmen.", question_text="Vero o falso?")
    assert "Bitte zustimmen." in client.get("/s/own/").content.decode()
    start(client, "own")
    assert 'data-question="Vero o falso?"' in trial_page(client, "own")


@pytest.mark.parametrize("language, labels", [
    ("en", ["Excellent", "Good", "Fair", "Poor", "Bad"]),
    ("de", ["Ausgezeichnet", "Gut", "Ordentlich", "Dürftig", "Schlecht"]),  # ITU-T P.800's German
    ("es", ["Excelente", "Buena", "Aceptable", "Mediocre", "Mala"]),
])
def test_acr_buttons_carry_the_languages_labels_and_the_canonical_scores(client, make_study, language, labels):
    study = make_study("acr", 2, paradigm="acr", familiarisation=0)
    services.study_update(study, language=language)
    start(client, "acr")
    html = trial_page(client, "acr")
    assert answer_buttons(html) == [(str(5 - i), str(5 - i), label) for i, label in enumerate(labels)]


@pytest.mark.parametrize("language, labels", [
    ("en", [("A", "a", "A"), ("B", "b", "B"), ("none", "n", "No preference")]),
    ("de", [("A", "a", "A"), ("B", "b", "B"), ("none", "k", "Keine Präferenz")]),
    ("es", [("A", "a", "A"), ("B", "b", "B"), ("none", "s", "Sin preferencia")]),
])
def test_ab_buttons_follow_the_language_and_keep_their_codes(client, make_study, language, labels):
    study = make_study("ab", 2, paradigm="ab", familiarisation=0)
    services.study_update(study, language=language, allow_no_preference=True)
    start(client, "ab")
    assert answer_buttons(trial_page(client, "ab")) == labels


def test_the_messages_of_a_spanish_study_are_spanish(client, make_study):
    study = make_study("cerrado", 1)
    services.study_update(study, language="es")
    refused = client.post("/s/cerrado/", {})
    assert refused.status_code == 400 and "Solo puede participar después de aceptar" in refused.content.decode()
    bad = client.post("/s/cerrado/", {"consent": "yes", "PROLIFIC_PID": "no spaces"})
    assert "PROLIFIC_PID debe tener de 1 a 64 letras" in bad.content.decode()
    start(client, "cerrado")
    assert "la respuesta debe ser una de" in client.post("/s/cerrado/trial/", {"index": 1, "response": "x"}).content.decode()
    services.study_set_open(study, False)
    closed = client.get("/s/cerrado/trial/").content.decode()
    assert "<title>Este estudio está cerrado</title>" in closed and "no admite participantes" in closed


def test_answers_of_a_german_study_export_with_the_codes_and_columns_of_an_english_one(client, make_study):
    exports = {}
    for language in ("en", "de"):
        study = make_study(f"export-{language}", 2, familiarisation=1)
        services.study_update(study, language=language)
        visitor = client.__class__()
        start(visitor, study.slug)
        for k in range(1, 7):
            answer(visitor, study.slug, k, "real" if k % 2 else "synthesised")
        assert Participant.objects.get(study=study).completed_at
        exports[language] = results_files(study)
    assert exports["en"].keys() == exports["de"].keys()
    for name in exports["en"]:
        if name.endswith(".csv"):
            en, de = (list(csv.reader(io.StringIO(exports[lang][name].decode()))) for lang in ("en", "de"))
            assert en[0] == de[0], name  # the same columns
    rows = list(csv.DictReader(io.StringIO(exports["de"]["responses.csv"].decode())))
    assert {r["response"] for r in rows} == {"real", "synthesised"}


HOOKS = {  # what tools outside the project find on the pages, in every language
    "consent": [r'<input type="checkbox" name="consent"'],
    "sound check": [r'id="sound-check" class="sound-check" data-tones="\d+"', r'id="sound-play"', r'id="id_heard"',
                    r'id="sound-submit"'],
    "instructions": [r'<a class="button primary" href="/s/[\w-]+/trial/">'],
    "trial": [r'<video id="[\w-]+" class="clip', r'<button type="button"[^>]* class="play" data-for="[\w-]+"'],
    "done": [r'id="completion-code"', r'id="redirect"'],
    "screened out": [r'id="screen-out-code"', r'id="redirect"'],
}


@pytest.mark.parametrize("language", ["en", "de", "es"])
@pytest.mark.parametrize("paradigm, trial_hooks", [
    ("real-or-synthesised", [r'class="answer" disabled data-key="\w"']),
    ("mushra", [r'class="clip optional"', r'<button type="submit" id="next"']),
])
def test_the_pages_hooks_are_the_same_in_every_language(client, make_study, paradigm, trial_hooks, language):
    from test_platform_translated_pages import pages, twin

    got = pages(client, twin(make_study, paradigm, language))
    for page, hooks in (HOOKS | {"trial": HOOKS["trial"] + trial_hooks}).items():
        if page in got:
            for hook in hooks:
                assert re.search(hook, got[page]), f"{paradigm} {page} ({language}): no {hook}"
    assert paradigm == "mushra" or HOOKS.keys() <= got.keys()  # every page seen
