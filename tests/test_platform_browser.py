"""End to end in headless Chromium (Debian's, which decodes H.264): an experimenter uploads a bundle and
opens the study; a participant consents, presses Play on each clip, which really plays, and can answer
only after it ended; the experimenter downloads responses.csv and looks through the admin. Every page
runs under the site's content security policy, and any violation the browser reports fails the test: the
`browser` fixture watches every context, so every browser test that uses it is held to the policy (a page
that breaks it is shown to be caught). Screenshots of the participant pages at
desktop and phone size go to $PLATFORM_SCREENSHOTS_DIR when set (docs/ holds the committed ones)."""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import pytest

from browser_wait import wait_until
from chromium import DESKTOP, PHONE, browser_marks, launch, screenshot
from platform_helpers import clip_bytes, manifest_for, media_root, write_bundle  # noqa: F401

pytestmark = browser_marks()


@pytest.fixture
def browser():
    playwright_api = pytest.importorskip("playwright.sync_api")
    os.environ["DJANGO_ALLOW_ASYNC_UNSAFE"] = "true"  # Playwright's loop shares the thread with the ORM
    with playwright_api.sync_playwright() as p:
        b = launch(p)
        b.csp_violations = []
        new_context = b.new_context

        def watched_context(**options):
            context = new_context(**options)
            watch_csp(context, b.csp_violations)
            return context

        b.new_context = watched_context  # every context of every browser test reports its violations
        yield b
        b.close()
        assert b.csp_violations == [], f"the browser reported Content Security Policy violations: {b.csp_violations}"


# Chromium fires securitypolicyviolation in the page and logs a console error naming the policy: both are
# collected, page after page, from the first script on (init scripts run before the page's own).
WATCH_CSP = """document.addEventListener('securitypolicyviolation', e =>
    window.cspViolation(`${e.violatedDirective} blocked ${e.blockedURI || 'inline'} at ${e.documentURI}`));"""


def watch_csp(context, violations: list[str]) -> None:
    """Append the CSP violations (events and console errors) of every page of ``context`` to ``violations``."""
    context.expose_binding("cspViolation", lambda source, text: violations.append(text))
    context.add_init_script(WATCH_CSP)
    context.on("console", lambda msg: violations.append(msg.text) if "Content Security Policy" in msg.text else None)


def shot(page, name: str, tmp_path: Path):
    screenshot(page, name, tmp_path, prefix="platform", env="PLATFORM_SCREENSHOTS_DIR")


def do_trial(page, number: int, total: int, response: str, before_play=None):
    page.wait_for_selector(f"text=Trial {number} of {total}")
    real, synth = page.get_by_role("button", name="Real", exact=True), page.get_by_role("button", name="Synthesised")
    assert real.is_disabled() and synth.is_disabled()
    if before_play:
        wait_until(page, "document.getElementById('clip').readyState >= 2")
        before_play()
    page.get_by_role("button", name="Play the video").click()
    wait_until(page, "document.getElementById('clip').currentTime > 0")
    # read the clip's state and the buttons' in one go: on a loaded machine a short clip can end between two calls
    state = page.evaluate("""(() => { const v = document.getElementById('clip');
        return {playing: !v.ended && !v.paused,
                locked: [...document.querySelectorAll('button.answer')].every(b => b.disabled)}; })()""")
    if state["playing"]:  # still playing: the answers must still be locked
        assert state["locked"]
    wait_until(page, "document.getElementById('clip').ended", timeout=15000)
    video = page.evaluate("""(() => { const v = document.getElementById('clip');
        return {ended: v.ended, t: v.currentTime, d: v.duration, frames: v.webkitDecodedFrameCount,
                audio: v.webkitAudioDecodedByteCount, w: v.videoWidth}; })()""")
    assert video["ended"] and video["t"] == pytest.approx(video["d"], abs=0.1) and video["d"] > 0.5
    assert video["frames"] > 10 and video["audio"] > 0 and video["w"] == 256  # really decoded, picture and sound
    wait_until(page, "!document.querySelector('button.answer').disabled")
    assert real.is_enabled() and synth.is_enabled()
    return real if response == "real" else synth


def sound_check(page, heard=None):
    """Play the browser-made tones, wait until the last has played, and type their number (or ``heard``)."""
    page.wait_for_selector("text=Sound check")
    assert page.is_disabled("#id_heard")  # nothing to type before the tones have played
    page.get_by_role("button", name="Play the tones").click()
    wait_until(page, "!document.getElementById('id_heard').disabled", timeout=15000)
    assert page.input_value("#sound-played") == "1"
    tones = int(page.get_attribute("#sound-check", "data-tones"))
    page.fill("#id_heard", str(tones if heard is None else heard(tones)))
    page.get_by_role("button", name="Continue").click()
    return tones


@pytest.mark.django_db(transaction=True)
def test_an_experimenter_runs_a_study_that_a_participant_completes(browser, live_server, media_root, tmp_path):
    from django.contrib.auth import get_user_model

    from evaluation.study.models import Participant, Trial

    get_user_model().objects.create_user("ada", password="lovelace-1843", is_staff=True)
    manifest = manifest_for(2, practice=1, prefix="web")
    files = {m: clip_bytes(j, 1.2, 256) for s in manifest["sentences"] for j, m in enumerate(s["clips"].values())}
    bundle = write_bundle(tmp_path / "sentences.zip", manifest, files=files)

    # the experimenter: log in, create the study, upload the set, fewer practice trials, open it
    staff = browser.new_context(viewport=DESKTOP).new_page()
    staff.goto(f"{live_server.url}/dashboard/")
    staff.fill("#id_username", "ada")
    staff.fill("#id_password", "lovelace-1843")
    staff.click("input[type=submit]")
    staff.fill("#id_slug", "web")
    staff.fill("#id_title", "Real or synthesised?")
    staff.click("text=Create study")
    staff.set_input_files("#id_bundle", str(bundle))
    staff.click("text=Upload sentence set")
    staff.wait_for_selector("text=imported")
    staff.fill("#id_familiarisation_trials", "2")
    staff.click("text=Save settings")
    staff.click("text=Open study")
    staff.wait_for_selector("text=is now open")

    # the participant, on a desktop
    page = browser.new_context(viewport=DESKTOP).new_page()
    page.goto(f"{live_server.url}/s/web/?PROLIFIC_PID=pp001&STUDY_ID=st1&SESSION_ID=se1")
    shot(page, "consent-desktop", tmp_path)
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Continue").click()
    sound_check(page)  # on by default
    page.wait_for_selector("text=Instructions")
    shot(page, "instructions-desktop", tmp_path)
    page.get_by_role("link", name="Start").click()
    total = 2 + 6
    for number in range(1, total + 1):
        before = (lambda: shot(page, "trial-before-play-desktop", tmp_path)) if number == 1 else None
        button = do_trial(page, number, total, "real" if number % 2 else "synthesised", before)
        if number == 3:
            shot(page, "trial-desktop", tmp_path)
        button.click()
    page.wait_for_selector("#completion-code")
    shot(page, "completion-desktop", tmp_path)
    p = Participant.objects.get(prolific_pid="pp001")
    assert page.inner_text("#completion-code") == p.completion_code
    assert (p.recruitment_study_id, p.recruitment_session_id) == ("st1", "se1")
    assert Trial.objects.filter(participant=p, played_to_end=True).count() == total

    # a second participant on a phone, answering with the keyboard
    phone = browser.new_context(viewport=PHONE, is_mobile=True, has_touch=True).new_page()
    phone.goto(f"{live_server.url}/s/web/")
    shot(phone, "consent-phone", tmp_path)
    phone.get_by_label("I have read the above and agree to take part.").check()
    phone.get_by_role("button", name="Continue").click()
    sound_check(phone)
    phone.get_by_role("link", name="Start").click()
    for number in range(1, total + 1):
        do_trial(phone, number, total, "real")
        if number == 2:
            shot(phone, "trial-phone", tmp_path)
        phone.keyboard.press("s")
    phone.wait_for_selector("#completion-code")
    shot(phone, "completion-phone", tmp_path)

    # the experimenter downloads the responses
    staff.goto(f"{live_server.url}/dashboard/web/")
    shot(staff, "dashboard-desktop", tmp_path)
    with staff.expect_download() as download:
        staff.click("text=responses.csv")
    rows = list(csv.DictReader(io.StringIO(Path(download.value.path()).read_text())))
    assert len(rows) == 2 * total
    assert sum(r["familiarisation"] == "1" for r in rows) == 4
    assert [r["response"] for r in rows if r["participant"] == p.public_id] == \
        ["real" if k % 2 else "synthesised" for k in range(1, total + 1)]
    assert {r["response"] for r in rows if r["participant"] != p.public_id} == {"synthesised"}
    assert all(r["played_to_end"] == "1" and int(r["reaction_time_ms"]) >= 0 for r in rows)

    # deleting a participant asks first (dashboard.js, not an inline handler): dismissed, nothing is deleted
    dialogs = []
    staff.once("dialog", lambda dialog: (dialogs.append(dialog.message), dialog.dismiss()))
    staff.get_by_role("button", name="Delete (consent withdrawn)").first.click()
    staff.wait_for_timeout(300)
    assert dialogs == ["Delete this participant and all their responses? This cannot be undone."]
    assert Participant.objects.count() == 2

    # the admin's own scripts (filters, the date-time widgets, the related-object pop-ups) under the policy
    get_user_model().objects.filter(username="ada").update(is_superuser=True)
    for path in ("/admin/", "/admin/study/study/", f"/admin/study/study/{p.study_id}/change/",
                 "/admin/study/participant/", "/admin/auth/user/add/"):
        staff.goto(f"{live_server.url}{path}")
        staff.wait_for_load_state("networkidle")
    assert browser.csp_violations == []


@pytest.mark.django_db(transaction=True)
def test_a_page_that_breaks_the_policy_is_caught(browser, live_server):
    page = browser.new_context().new_page()
    policy = page.request.get(f"{live_server.url}/admin/login/").headers["content-security-policy"]
    page.route("**/probe/", lambda route: route.fulfill(
        status=200, headers={"Content-Security-Policy": policy, "Content-Type": "text/html"},
        body='<p style="color:red">x</p><script>document.title = "ran"</script>'))
    page.goto(f"{live_server.url}/probe/")
    page.wait_for_timeout(300)
    assert page.title() != "ran"
    caught = list(browser.csp_violations)
    assert any("script-src" in v for v in caught) and any("style-src" in v for v in caught), caught
    browser.csp_violations.clear()  # expected here: the fixture fails any other test that leaves one
