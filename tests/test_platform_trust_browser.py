"""In headless Chromium: one participant fails a catch trial and another passes (the export flags the first
with the reason, the aggregates are a recomputation without them); the sound check passed, and failed twice."""
from __future__ import annotations

import csv
import io
from collections import defaultdict

import pytest

from chromium import DESKTOP
from platform_helpers import clip_bytes, manifest_for, media_root, write_bundle  # noqa: F401
from test_platform_browser import browser, do_trial, pytestmark, shot, sound_check  # noqa: F401


def study_with_catch(tmp_path, *, sound_check_on: bool):
    from evaluation.study import services
    from evaluation.study.models import Study

    manifest = manifest_for(2, catch=1, prefix="trust")  # 7 trials: 1 familiarisation, 6 analysed
    files = {m: clip_bytes(j, 1.2, 256) for s in manifest["sentences"] for j, m in enumerate(s["clips"].values())}
    files["clips/catch-01.mp4"] = clip_bytes(9, 1.2, 256)
    services.study_import_bundle(slug="trust", zip_path=write_bundle(tmp_path / "b.zip", manifest, files=files),
                                 open_study=True)
    return services.study_update(Study.objects.get(), familiarisation_trials=1, sound_check=sound_check_on)


def take_part(browser, url, answers, tmp_path=None):
    """A participant in a fresh browser context; ``answers(condition)`` -> "real" or "synthesised"."""
    from evaluation.study.models import Participant

    page = browser.new_context(viewport=DESKTOP).new_page()
    page.goto(url)
    page.get_by_label("I have read the above and agree to take part.").check()
    page.get_by_role("button", name="Continue").click()
    page.get_by_role("link", name="Start").click()
    participant = Participant.objects.order_by("-started_at").first()
    trials = list(participant.trials.select_related("clip").order_by("index"))
    for number, trial in enumerate(trials, 1):
        button = do_trial(page, number, len(trials), answers(trial.clip.condition))
        if tmp_path is not None and trial.clip.condition == "catch":
            shot(page, "catch-trial", tmp_path)  # the same page as any trial
        page.wait_for_timeout(400)  # a person's reaction, not a rushed click
        button.click()
    page.wait_for_selector("#completion-code")  # an excluded participant is thanked like everyone
    return participant


@pytest.mark.django_db(transaction=True)
def test_a_catch_failure_is_flagged_and_left_out_of_the_aggregates(browser, live_server, media_root, tmp_path):
    from evaluation.study.export import results_files

    study = study_with_catch(tmp_path, sound_check_on=False)
    url = f"{live_server.url}/s/trust/"
    careless = take_part(browser, url, lambda c: "real" if c in ("GT", "catch") else "synthesised", tmp_path)
    careful = take_part(browser, url, lambda c: "real" if c == "GT" else "synthesised")
    files = results_files(study)
    rows = list(csv.DictReader(io.StringIO(files["responses.csv"].decode())))
    assert len(rows) == 2 * 7 and sum(r["condition"] == "catch" for r in rows) == 2
    flags = {(r["participant"], r["excluded"], r["exclusion_reason"]) for r in rows}
    assert flags == {(careless.public_id, "true", "catch failures: 1 of 1 catch trials wrong (tolerated 0)"),
                     (careful.public_id, "false", "")}
    assert all(int(r["reaction_time_ms"]) >= 150 for r in rows)
    # recomputed from responses.csv without the excluded participant
    kept = defaultdict(list)
    for r in rows:
        if r["excluded"] == "false" and r["familiarisation"] == "0" and r["condition"] != "catch":
            kept[r["condition"]].append(int(r["real"]))
    exported = list(csv.DictReader(io.StringIO(files["per_condition.csv"].decode())))
    assert sum(int(r["n"]) for r in exported) == sum(map(len, kept.values())) == 5
    for r in exported:
        assert (int(r["n"]), int(r["real"])) == (len(kept[r["condition"]]), sum(kept[r["condition"]]))


@pytest.mark.django_db(transaction=True)
def test_the_sound_check_passes_and_two_failures_end_the_session(browser, live_server, media_root, tmp_path):
    from evaluation.study import services
    from evaluation.study.models import Participant

    study = study_with_catch(tmp_path, sound_check_on=True)
    services.study_update(study, screen_out_code="NOSOUND7")
    ok = browser.new_context(viewport=DESKTOP).new_page()
    ok.goto(f"{live_server.url}/s/trust/?PROLIFIC_PID=hears")
    ok.get_by_label("I have read the above and agree to take part.").check()
    ok.get_by_role("button", name="Continue").click()
    shot(ok, "sound-check", tmp_path)
    sound_check(ok)
    ok.wait_for_selector("text=Instructions")
    assert Participant.objects.get(prolific_pid="hears").sound_check_passed_at is not None

    deaf = browser.new_context(viewport=DESKTOP).new_page()
    deaf.goto(f"{live_server.url}/s/trust/?PROLIFIC_PID=deaf")
    deaf.get_by_label("I have read the above and agree to take part.").check()
    deaf.get_by_role("button", name="Continue").click()
    first = sound_check(deaf, heard=lambda n: n + 1)
    deaf.wait_for_selector("text=not the number of tones")
    sound_check(deaf, heard=lambda n: n + 2)
    deaf.wait_for_selector("#screen-out-code")
    shot(deaf, "screened-out", tmp_path)
    assert deaf.inner_text("#screen-out-code") == "NOSOUND7" and "Thank you for your time" in deaf.content()
    p = Participant.objects.get(prolific_pid="deaf")
    assert p.screened_out_at and p.sound_check_failures == 2 and p.trials.count() == 0 and first >= 3
    deaf.goto(f"{live_server.url}/s/trust/trial/")  # no way back in
    assert deaf.url.endswith("/s/trust/screened-out/")


@pytest.mark.django_db(transaction=True)
def test_the_dashboard_shows_the_mixed_effects_model_and_the_planning_line(browser, live_server, media_root, tmp_path):
    import os
    import random
    import shutil
    from pathlib import Path

    from django.contrib.auth import get_user_model

    from evaluation.study import services
    from evaluation.study.models import Study
    from platform_helpers import answer_all

    manifest = manifest_for(8, catch=1, prefix="plan")
    services.study_import_bundle(slug="plan", zip_path=write_bundle(tmp_path / "p.zip", manifest), open_study=True)
    study = services.study_update(Study.objects.get(), title="Planning demo", familiarisation_trials=3)
    rng = random.Random(11)
    realism = {"GT": 0.75, "SW-DNN": 0.55, "HMMI": 0.3}
    for n in range(18):
        bias = rng.gauss(0, 0.12)  # some participants say "real" more often: answers cluster by participant
        answer_all(services.participant_start(study=study),
                   lambda t: "synthesised" if t.clip.condition == "catch"
                   else "real" if rng.random() < realism[t.clip.condition] + bias else "synthesised")
    answer_all(services.participant_start(study=study), lambda t: "real")  # excluded: catch and straight-lining
    get_user_model().objects.create_user("ada", password="lovelace-1843", is_staff=True)
    page = browser.new_context(viewport={"width": 1180, "height": 900}).new_page()
    page.goto(f"{live_server.url}/dashboard/plan/?half_width=5")
    page.fill("#id_username", "ada")
    page.fill("#id_password", "lovelace-1843")
    page.click("input[type=submit]")
    page.wait_for_selector("#planning li")
    lines = page.locator("#planning li").all_inner_texts()
    assert [line.split(":")[0] for line in lines] == ["GT", "SW-DNN", "HMMI"]
    assert all("±5 points needs" in line and "from 18 participants" in line for line in lines)
    assert "Excluded: 1 participants" in page.inner_text("#exclusions")
    path = tmp_path / "platform-dashboard-analysis.png"
    page.locator("#analysis").screenshot(path=str(path))
    if os.environ.get("PLATFORM_SCREENSHOTS_DIR"):
        shutil.copy(path, Path(os.environ["PLATFORM_SCREENSHOTS_DIR"]) / path.name)
