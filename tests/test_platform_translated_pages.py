"""A German or Spanish study's participant pages show none of their own English strings (issue 36): each page
of each paradigm, as the server renders it, beside the same page of an English twin study. Whatever the two
share must be the study's own (its title, numbers, letters) or a word the language writes as English does
("Real" in Spanish); so a string left out of the catalogues, or a template that forgot to translate one,
fails here. The browser test (test_platform_accessibility.py) checks the pages again after their clips played."""
from __future__ import annotations

import re
from html.parser import HTMLParser

import pytest

from catalogues import english_patterns, same_in
from evaluation.study import services
from evaluation.study.language import study_languages
from evaluation.study.models import Participant
from evaluation.study.views import script_strings
from platform_helpers import make_study, media_root  # noqa: F401

pytestmark = pytest.mark.django_db
TITLE, CODE = "Pilot 36", "OUT36"  # the study's own, shown as written in every language
SHOWN_ATTRIBUTES = {"aria-label", "title", "alt", "placeholder", "data-question",
                    *(f"data-{key}" for key in script_strings())}  # what a page shows, says or will say
PARADIGMS = ["real-or-synthesised", "ab", "acr", "acr-hr", "mushra"]
TRANSLATED = [code for code in study_languages() if code != "en"]  # every catalogue: de, es, and any added


class Shown(HTMLParser):
    """The strings a page shows: its text, title and labels, and what its script will say."""

    def __init__(self):
        super().__init__()
        self.strings: set[str] = set()
        self.hidden = 0  # inside <script> or <style>

    def handle_starttag(self, tag, attrs):
        self.hidden += tag in ("script", "style")
        for name, value in attrs:
            if name in SHOWN_ATTRIBUTES and value:
                self.add(value)

    def handle_endtag(self, tag):
        self.hidden -= tag in ("script", "style")

    def handle_data(self, data):
        if not self.hidden:
            self.add(data)

    def add(self, text):
        if string_shown(text):
            self.strings.add(string_shown(text))


def string_shown(text: str) -> str | None:
    """``text`` as compared: its spaces collapsed, the punctuation around it gone; None without words (a
    number, a letter, a symbol)."""
    text = re.sub(r"\s+", " ", text).strip(" .,;:!?¡¿…")
    return text if re.search(r"[^\W\d_]{2}", text) else None


def english_left(english: set[str], translated: set[str], language: str) -> list[str]:
    """What a page in ``language`` shows of English: strings its English twin shows too (the study's own and
    the words the language writes alike aside), and any English msgid its catalogue translates."""
    same = same_in(language)
    left = {s for s in english & translated if s not in (TITLE, CODE) and not any(p.match(s) for p in same)}
    text = "\n".join(translated)  # a placeholder stands for words of one string, not across two
    return sorted(left) + [msgid for msgid, p in english_patterns(language).items() if p.search(text)]


def shown(html: str) -> set[str]:
    parser = Shown()
    parser.feed(html)
    return parser.strings


def pages(client, study) -> dict[str, str]:
    """Every participant page of ``study``, rendered: a participant through it, one screened out, the
    closed and refused messages."""
    slug, got = study.slug, {}
    got["consent"] = client.get(f"/s/{slug}/").content.decode()
    got["consent needed"] = client.post(f"/s/{slug}/", {}).content.decode()
    client.post(f"/s/{slug}/", {"consent": "yes"})
    participant = Participant.objects.get(study=study)
    if study.sound_check:
        got["sound check"] = client.get(f"/s/{slug}/sound-check/").content.decode()
        tones = services.sound_check_tones(participant)
        got["sound check failed"] = client.post(f"/s/{slug}/sound-check/", {"heard": str(tones + 1)}).content.decode()
        participant.refresh_from_db()
        client.post(f"/s/{slug}/sound-check/", {"heard": str(services.sound_check_tones(participant))})
    got["instructions"] = client.get(f"/s/{slug}/instructions/").content.decode()
    got["trial"] = client.get(f"/s/{slug}/trial/").content.decode()
    got["refused answer"] = client.post(f"/s/{slug}/trial/", {"index": "x"}).content.decode()
    for page, trials in enumerate(participant.trials.order_by("index").values_list("page", flat=True).distinct()):
        if study.paradigm == "mushra":
            ratings = {f"rating-{t.index + 1}": "50" for t in participant.trials.filter(page=trials)}
            client.post(f"/s/{slug}/trial/", {"page": trials + 1, "rt_ms": "500", "played": "1", **ratings})
        else:
            code = {"real-or-synthesised": "real", "ab": "A"}.get(study.paradigm, "3")
            client.post(f"/s/{slug}/trial/", {"index": trials + 1, "response": code, "rt_ms": "500", "played": "1"})
    got["done"] = client.get(f"/s/{slug}/done/").content.decode()
    assert "completion-code" in got["done"]
    other = client.__class__()
    other.post(f"/s/{slug}/", {"consent": "yes"})
    deaf = Participant.objects.filter(study=study).latest("started_at")
    services.participant_sound_check(participant=deaf, heard="99")
    services.participant_sound_check(participant=deaf, heard="99")
    got["screened out"] = other.get(f"/s/{slug}/screened-out/").content.decode()
    services.study_set_open(study, False)
    got["closed"] = client.__class__().get(f"/s/{slug}/").content.decode()
    return got


def twin(make_study, paradigm: str, language: str):
    """A study of one sentence in ``paradigm`` and ``language``, its every page shown: the sound check in the
    paper's paradigm, A/B's "No preference", the redirect links."""
    study = make_study(f"{paradigm}-{language}", 1, paradigm=paradigm, familiarisation=1,
                       sound_check=paradigm == "real-or-synthesised")
    return services.study_update(
        study, language=language, title=TITLE, screen_out_code=CODE, allow_no_preference=paradigm == "ab",
        completion_redirect_url="https://recruit.example/done?cc={code}",
        screen_out_redirect_url="https://recruit.example/out?cc={code}")


@pytest.mark.parametrize("language", TRANSLATED)
@pytest.mark.parametrize("paradigm", PARADIGMS)
def test_no_page_shows_its_own_english_strings(client, make_study, paradigm, language):
    english = pages(client, twin(make_study, paradigm, "en"))
    translated = pages(client.__class__(), twin(make_study, paradigm, language))
    assert english.keys() == translated.keys()
    for name, html in translated.items():
        assert f'<html lang="{language}">' in html, name
        left = english_left(shown(english[name]), shown(html), language)
        assert not left, f"{paradigm} {name} page in {language} shows English: {left}"
