"""A keyboard-only participant completes a whole study of each paradigm (issue 36): Tab and Shift+Tab, Enter
and Space, the answers' shortcut keys (which follow the translated labels), the arrow keys on MUSHRA's
sliders. After every key the focus is on an element, visibly: it matches :focus-visible and its ring is at
least 2 px and 3:1 (WCAG 1.4.11) against what surrounds it. A trial page's first stop is its first Play
button, and each video's state (playing, ended, answers enabled) is said on the aria-live line. Each walk
speaks one of the languages, and the stored answers are the canonical codes. With $A11Y_REPORT set, each
walk adds its number of focus stops and its smallest ring contrast to that file."""
from __future__ import annotations

import json
import os

import pytest
from django.utils import translation

from browser_wait import wait_until
from chromium import DESKTOP, browser_marks
from platform_helpers import manifest_for, media_root, write_bundle  # noqa: F401
from test_platform_browser import browser  # noqa: F401

pytestmark = browser_marks()
RINGS: list[float] = []  # the contrast of every focus ring met in a walk, for $A11Y_REPORT

# the focused element, whether its focus shows, and its ring's contrast against what lies around the ring
# (a playing video's ring is its stage's, as site.css draws it)
FOCUS = """(() => {
  const el = document.activeElement;
  if (!el || el === document.body) return null;
  const ring = el.tagName === 'VIDEO' ? el.closest('.stage') : el;
  const style = getComputedStyle(ring);
  const rgba = c => c.match(/[\\d.]+/g).map(Number);
  const lum = ([r, g, b]) => [r, g, b].map(v => (v /= 255) <= 0.04045 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4)
    .reduce((sum, v, i) => sum + v * [0.2126, 0.7152, 0.0722][i], 0);
  let around = ring.parentElement, behind = [255, 255, 255];
  for (; around; around = around.parentElement) {
    const c = rgba(getComputedStyle(around).backgroundColor);
    if (c.length < 4 || c[3] > 0) { behind = c; break; }
  }
  const a = lum(rgba(style.outlineColor)), b = lum(behind);
  return {element: el.tagName.toLowerCase() + (el.id ? '#' + el.id : '') + (el.className ? '.' + el.className.trim().split(/\\s+/).join('.') : ''),
          visible: el.matches(':focus-visible'), style: style.outlineStyle, width: parseFloat(style.outlineWidth),
          contrast: (Math.max(a, b) + 0.05) / (Math.min(a, b) + 0.05)};
})()"""
# every text the aria-live lines took, in order, from the first script on
LISTEN = """window.said = [];
document.addEventListener('DOMContentLoaded', () => document.querySelectorAll('[aria-live]').forEach(line =>
  new MutationObserver(() => window.said.push(line.textContent)).observe(line, {childList: true, characterData: true, subtree: true})));"""


def focus(page, expected: str | None = None) -> dict:
    """The focused element, asserted visibly focused (and ``expected``, a CSS selector, when given)."""
    got = page.evaluate(FOCUS)
    assert got is not None, "the focus is lost (on the page's body)"
    assert got["visible"] and got["style"] != "none" and got["width"] >= 2, f"focus not visible: {got}"
    assert got["contrast"] >= 3, f"focus ring below 3:1: {got}"
    RINGS.append(got["contrast"])
    if expected:
        assert page.evaluate(f"document.activeElement.matches({expected!r})"), f"focus on {got['element']}, not {expected}"
    return got


def press(page, key: str, expected: str | None = None) -> dict:
    page.keyboard.press(key)
    return focus(page, expected)


def consent(page):
    press(page, "Tab", "input[name=consent]")
    press(page, "Tab", "form.consent button")
    press(page, "Shift+Tab", "input[name=consent]")
    press(page, "Space")
    assert page.is_checked("input[name=consent]")
    press(page, "Tab", "form.consent button")
    page.keyboard.press("Enter")


def sound_check(page):
    page.wait_for_selector("#sound-play:focus")
    press(page, "Enter", "#sound-play")  # the focus stays on it while the tones play
    wait_until(page, "document.activeElement.id === 'id_heard'", timeout=20000)
    focus(page, "#id_heard")
    page.keyboard.type(page.get_attribute("#sound-check", "data-tones"))
    page.keyboard.press("Enter")


def instructions(page):
    page.wait_for_selector(".facts")
    press(page, "Tab", "a.button")
    page.keyboard.press("Enter")


# the elements Tab stops at, in document order
TAB_STOPS = """[...document.querySelectorAll('a[href], button, input, select, textarea, [tabindex]')]
  .filter(e => !e.disabled && e.type !== 'hidden' && e.tabIndex >= 0 && e.getClientRects().length)"""


def first_stop_is_the_first_play_button(page):
    """The page starts with the focus on its first Play button, and no Tab stop comes before it."""
    page.wait_for_selector("button.play:focus")
    focus(page, "button.play")
    assert page.evaluate(f"{TAB_STOPS}[0] === document.querySelector('button.play') && "
                         "document.activeElement === document.querySelector('button.play')")


def play(page, video: str, key: str, strings: dict) -> None:
    """Start ``video`` with ``key`` on its focused Play button; wait for its end, having heard it said."""
    assert page.evaluate(f"document.activeElement.dataset.for === {video!r}")
    press(page, key, f"video#{video}")  # the button goes while the video plays; the focus stays, on it
    wait_until(page, f"document.getElementById({video!r}).ended", timeout=15000)
    label = page.get_attribute(f"#{video}", "aria-label")
    said = page.evaluate("window.said")
    assert strings["playing"] % {"video": label} in said
    assert any(strings["ended"] % {"video": label} in s for s in said)


def answer_trial(page, strings: dict, keys: list[str]) -> None:
    """Play the page's videos in turn (Enter, then Space), then answer with ``keys``."""
    videos = page.evaluate("[...document.querySelectorAll('video.clip')].map(v => v.id)")
    for n, video in enumerate(videos):
        play(page, video, ("Enter", "Space")[n % 2], strings)
        if n + 1 < len(videos):
            focus(page, f"button.play[data-for='{videos[n + 1]}']")  # the next one to play
    wait_until(page, "!document.querySelector('button.answer').disabled")
    focus(page, "button.answer")  # the first answer
    assert strings["answers-enabled"] in page.inner_text("#status")
    for key in keys[:-1]:
        press(page, key, "button.answer")
    page.keyboard.press(keys[-1])


def answer_mushra(page, strings: dict, steps: list[int]) -> None:
    """Tab past the reference to each version's Play, play it, move its slider with the arrow keys."""
    for n, step in enumerate(steps):
        press(page, "Tab", "button.play")
        video = page.evaluate("document.activeElement.dataset.for")
        play(page, video, "Enter", strings)
        focus(page, f"input[data-for='{video}']")  # its slider, now enabled
        for _ in range(abs(step)):
            press(page, "ArrowRight" if step > 0 else "ArrowLeft")
    press(page, "Tab", "#next")
    assert strings["press-next"] in page.inner_text("#status")
    page.keyboard.press("Enter")


# paradigm -> (language, keys of each trial, the answers they store)
WALKS = {
    "real-or-synthesised": ("de", [["e"], ["s"], ["Tab", "Enter"]], ["real", "synthesised", "synthesised"]),
    "ab": ("es", [["Enter"], ["Tab", "Space"], ["s"]], ["A", "B", "none"]),
    "acr": ("en", [["Tab", "Tab", "Space"], ["4"], ["Tab", "Tab", "Shift+Tab", "Enter"]], ["3", "4", "4"]),
    "acr-hr": ("de", [["1"], ["Enter"], ["Tab", "Tab", "Tab", "Tab", "Space"]], ["1", "5", "1"]),
    "mushra": ("es", [[5, -3, 12]], ["55", "47", "62"]),
}


@pytest.mark.django_db(transaction=True)
@pytest.mark.parametrize("paradigm", list(WALKS))
def test_a_keyboard_only_participant_completes_a_study(browser, live_server, media_root, tmp_path, paradigm):  # noqa: F811
    from evaluation.study.models import Participant, Study
    from evaluation.study.services import study_import_bundle, study_update
    from evaluation.study.views import script_strings

    language, trials, stored = WALKS[paradigm]
    # clips of 1.2 s: long enough to find the focus on the playing video before it ends
    bundle = write_bundle(tmp_path / "set.zip", manifest_for(1, paradigm=paradigm, prefix=paradigm), seconds=1.2)
    study_import_bundle(slug=paradigm, zip_path=bundle, open_study=True)
    study_update(Study.objects.get(slug=paradigm), language=language, familiarisation_trials=1,
                 sound_check=paradigm == "real-or-synthesised", allow_no_preference=paradigm == "ab",
                 exclude_straight_lining=False, completion_redirect_url="https://recruit.example/done?cc={code}")
    with translation.override(language):
        strings = script_strings()
    context = browser.new_context(viewport=DESKTOP)
    context.add_init_script(LISTEN)
    page = context.new_page()
    page.goto(f"{live_server.url}/s/{paradigm}/")
    consent(page)
    if paradigm == "real-or-synthesised":
        sound_check(page)
    instructions(page)
    for keys in trials:
        page.wait_for_selector("video.clip")
        first_stop_is_the_first_play_button(page)
        if paradigm == "mushra":
            answer_mushra(page, strings, keys)
        else:
            answer_trial(page, strings, keys)
        page.wait_for_load_state()
    page.wait_for_selector("#completion-code")
    press(page, "Tab", "a#redirect")  # the way back to the recruiting site, reached by keyboard too
    participant = Participant.objects.get(study__slug=paradigm)
    assert participant.completed_at is not None
    answers = list(participant.trials.order_by("index").values_list("response", flat=True))
    assert answers == stored  # MUSHRA's: the sliders in the order of their letters
    if os.environ.get("A11Y_REPORT"):
        with open(os.environ["A11Y_REPORT"], "a") as f:
            f.write(json.dumps({"keyboard walk": paradigm, "language": language, "focus stops": len(RINGS),
                                "smallest ring contrast": round(min(RINGS), 2)}) + "\n")
    RINGS.clear()
