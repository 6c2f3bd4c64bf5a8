"""axe-core over every participant page (issue 36): each paradigm, each language (English, German, Spanish),
a desktop and a phone viewport, at load and after the clips have ended. Consent, sound check (before and
after its tones), instructions, a trial page, completion and screen-out with and without a redirect link,
and the closed-study message: no violation of the WCAG 2.0, 2.1 and 2.2 A and AA rules may be found. The
same walk checks that a German or Spanish page shows none of the English strings that its English twin
shows, also once its script has spoken. Set $A11Y_REPORT to a file to get the table of findings (JSON), and
$I18N_SCREENSHOTS_DIR to a folder for phone-sized screenshots of the German and Spanish pages (docs/i18n/
holds a few)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from browser_wait import wait_until
from chromium import DESKTOP, PHONE, browser_marks
from evaluation.study.language import study_languages
from platform_helpers import make_study, media_root  # noqa: F401
from test_platform_browser import browser  # noqa: F401
from test_platform_translated_pages import english_left, string_shown, twin

pytestmark = browser_marks()
TAGS = ["wcag2a", "wcag2aa", "wcag21a", "wcag21aa", "wcag22aa"]
LANGUAGES = study_languages()  # English first (the twin the others are compared with), then every catalogue
REPORT: list[dict] = []
SCREENSHOTS = ("consent", "sound check, tones played", "trial, clips ended", "completion, redirect link")

# the strings a page shows in the browser: its text, title and labels, as the participant meets them now
SHOWN = """(() => {
  const out = [document.title], walk = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  while (walk.nextNode()) if (!walk.currentNode.parentElement.closest('script, style, noscript')) out.push(walk.currentNode.textContent);
  for (const name of ['aria-label', 'title', 'alt', 'placeholder'])
    document.querySelectorAll(`[${name}]`).forEach(e => out.push(e.getAttribute(name)));
  return out; })()"""


def axe_violations(page) -> list[dict]:
    """axe-core's violations of the page as it is now, at the WCAG A and AA tags (axe from axe-playwright-python)."""
    from axe_playwright_python.base import AXE_SCRIPT

    if not page.evaluate("typeof axe !== 'undefined'"):
        page.evaluate(AXE_SCRIPT)
    options = {"runOnly": {"type": "tag", "values": TAGS}, "resultTypes": ["violations"]}
    return page.evaluate(f"axe.run(document, {json.dumps(options)}).then(r => r.violations)")


class Walk:
    """One study's participant pages audited in one language: each state at both viewports."""

    def __init__(self, paradigm: str, language: str, english: dict | None):
        self.paradigm, self.language, self.english = paradigm, language, english
        self.shown: dict[str, set[str]] = {}
        self.problems: list[str] = []

    def audit(self, page, state: str) -> None:
        assert page.get_attribute("html", "lang") == self.language, state
        for viewport, size in (("desktop", DESKTOP), ("phone", PHONE)):
            page.set_viewport_size(size)
            found = axe_violations(page)
            REPORT.append({"page": state, "paradigm": self.paradigm, "language": self.language,
                           "viewport": viewport, "violations": [v["id"] for v in found]})
            self.problems += [f"{state} ({self.language}, {viewport}): {v['id']} ({v['impact']}) at "
                              f"{[n['target'] for n in v['nodes']][:3]}" for v in found]
        if os.environ.get("I18N_SCREENSHOTS_DIR") and self.language != "en" and state in SCREENSHOTS:
            self.screenshot(page, state)
        page.set_viewport_size(DESKTOP)
        self.shown[state] = {s for s in map(string_shown, page.evaluate(SHOWN)) if s}
        if self.english is not None:
            left = english_left(self.english[state], self.shown[state], self.language)
            self.problems += [f"{state} ({self.language}): English {left}"] if left else []

    def screenshot(self, page, state: str) -> None:
        """The page at phone size, in 64 colours (a few kB)."""
        from PIL import Image

        folder = Path(os.environ["I18N_SCREENSHOTS_DIR"])
        folder.mkdir(parents=True, exist_ok=True)
        name = f"{self.language}-{self.paradigm}-{state.split(',')[0].replace(' ', '-')}.png"
        page.screenshot(path=str(folder / name), full_page=True)
        Image.open(folder / name).convert("RGB").quantize(64).save(folder / name, optimize=True)


def write_report() -> None:
    """Append the audits so far to the file $A11Y_REPORT names, one JSON object a line."""
    if os.environ.get("A11Y_REPORT"):
        with open(os.environ["A11Y_REPORT"], "a") as f:
            f.writelines(json.dumps(row) + "\n" for row in REPORT)
    REPORT.clear()


def finish(participant) -> None:
    """Answer what the participant has left, through the services (the walk audits the first trial page)."""
    from evaluation.study.services import page_answer, trial_answer

    for page in participant.trials.filter(response="").order_by("page").values_list("page", flat=True).distinct():
        trials = list(participant.trials.filter(page=page))
        if participant.study.paradigm == "mushra":
            page_answer(participant=participant, page=page, ratings={t.index: "50" for t in trials},
                        reaction_time_ms=500, played_to_end=True)
        else:
            code = {"real-or-synthesised": "real", "ab": "A"}.get(participant.study.paradigm, "3")
            trial_answer(participant=participant, index=trials[0].index, response=code, reaction_time_ms=500,
                         played_to_end=True)


def walk(browser, live_server, study, w: Walk) -> None:  # noqa: F811
    from evaluation.study import services
    from evaluation.study.models import Participant

    page = browser.new_context(viewport=DESKTOP).new_page()
    entry = f"{live_server.url}/s/{study.slug}/"
    page.goto(entry)
    w.audit(page, "consent")
    page.check("input[name=consent]")
    page.click("form.consent button[type=submit]")
    participant = Participant.objects.get(study=study)
    if study.sound_check:
        page.wait_for_selector("#sound-play")
        w.audit(page, "sound check")
        page.click("#sound-play")
        wait_until(page, "!document.getElementById('id_heard').disabled", timeout=20000)
        w.audit(page, "sound check, tones played")
        page.fill("#id_heard", page.get_attribute("#sound-check", "data-tones"))
        page.click("#sound-submit")
    page.wait_for_selector(".facts")
    w.audit(page, "instructions")
    page.click("a.button")
    page.wait_for_selector("video.clip")
    w.audit(page, "trial")
    for video in page.evaluate("[...document.querySelectorAll('video.clip')].map(v => v.id)"):
        page.click(f"button.play[data-for='{video}']")
        wait_until(page, f"document.getElementById('{video}').ended", timeout=15000)
        slider = page.locator(f"input[data-for='{video}']")
        if slider.count():
            slider.fill("70")
    wait_until(page, "[...document.querySelectorAll('button.answer, #next')].every(b => !b.disabled)")
    w.audit(page, "trial, clips ended")
    finish(participant)
    page.goto(f"{entry}done/")
    w.audit(page, "completion, redirect link")
    services.study_update(study, completion_redirect_url="")
    page.reload()
    w.audit(page, "completion")
    if study.sound_check:  # the pages no paradigm changes: screened out, with a link and without; a message
        deaf = browser.new_context(viewport=DESKTOP).new_page()
        deaf.goto(entry)
        deaf.check("input[name=consent]")
        deaf.click("form.consent button[type=submit]")
        deaf.wait_for_selector("#sound-play")
        screened = Participant.objects.filter(study=study).latest("started_at")
        for _ in range(services.SOUND_CHECK_ATTEMPTS):
            services.participant_sound_check(participant=screened, heard="99")
        deaf.goto(f"{entry}screened-out/")
        w.audit(deaf, "screened out, redirect link")
        services.study_update(study, screen_out_redirect_url="", screen_out_code="")
        deaf.reload()
        w.audit(deaf, "screened out")
        services.study_set_open(study, False)
        deaf.context.clear_cookies()
        deaf.goto(entry)
        w.audit(deaf, "message (closed study)")


@pytest.mark.django_db(transaction=True)
@pytest.mark.parametrize("paradigm", ["real-or-synthesised", "ab", "acr", "acr-hr", "mushra"])
def test_axe_finds_nothing_on_any_participant_page_in_any_language(browser, live_server, make_study, paradigm):  # noqa: F811
    english = None
    problems = []
    for language in LANGUAGES:
        w = Walk(paradigm, language, english)
        walk(browser, live_server, twin(make_study, paradigm, language), w)
        english = english or w.shown
        problems += w.problems
    write_report()
    assert not problems, "\n".join(problems)


@pytest.mark.django_db(transaction=True)
def test_axe_finds_nothing_on_the_experimenters_login_and_dashboard(browser, live_server, make_study):  # noqa: F811
    """The dashboard stays in English; axe holds it to the same rules (best practices aside: the admin's login
    has no <h1>, the participants table an empty header over its delete buttons)."""
    from django.contrib.auth import get_user_model

    twin(make_study, "acr", "en")
    get_user_model().objects.create_user("ada", password="lovelace-1843", is_staff=True)
    w = Walk("dashboard", "en-gb", None)
    page = browser.new_context(viewport=DESKTOP).new_page()
    page.goto(f"{live_server.url}/admin/login/?next=/dashboard/")
    w.audit(page, "login")
    page.fill("#id_username", "ada")
    page.fill("#id_password", "lovelace-1843")
    page.click("input[type=submit]")
    page.wait_for_url("**/dashboard/")
    w.audit(page, "dashboard")
    page.goto(f"{live_server.url}/dashboard/acr-en/")
    w.audit(page, "dashboard, a study")
    write_report()
    assert not w.problems, "\n".join(w.problems)
