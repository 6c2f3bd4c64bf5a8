"""The exclusion rules: straight-lining and rushing, each a study setting, each reason recorded; an
excluded participant still gets the completion code and stays in responses.csv."""
from __future__ import annotations

import csv
import io

import pandas as pd
import pytest
from django.core.management import call_command
from django.core.management.base import CommandError

from evaluation.study import services, stats
from evaluation.study.export import results_files
from evaluation.study.models import Study
from platform_helpers import answer_all, make_study, manifest_for, media_root, write_bundle  # noqa: F401


def table(rows):
    return pd.DataFrame(rows, columns=["participant", "response", "reaction_time_ms", "familiarisation", "catch_answer"])


def test_the_same_answer_on_every_analysed_trial_is_straight_lining():
    rows = [("a", "real", 600, False, "")] * 6 + [("b", "real", 600, False, "")] * 5 + [("b", "synthesised", 600, False, "")]
    rows += [("c", "synthesised", 600, True, "")] + [("c", "real", 600, False, "")] * 6  # familiarisation not counted
    out = stats.exclusions(table(rows), stats.ExclusionRules())
    assert out["straight-lining"].to_dict() == {"a": True, "b": False, "c": True}
    assert out.at["a", "exclusion_reason"] == "straight-lining: 'real' on all 6 analysed trials"
    off = stats.exclusions(table(rows), stats.ExclusionRules(straight_lining=False))
    assert not off["excluded"].any() and set(off["exclusion_reason"]) == {""}


def test_answers_faster_than_the_minimum_on_more_than_the_share_are_rushing():
    fast = [("f", ("real", "synthesised")[i % 2], 80 if i < 3 else 700, False, "") for i in range(10)]  # 30% rushed
    ok = [("o", ("real", "synthesised")[i % 2], 80 if i < 2 else 700, False, "") for i in range(10)]  # 20%
    unknown = [("u", ("real", "synthesised")[i % 2], None, False, "") for i in range(10)]  # no timing: not rushed
    out = stats.exclusions(table(fast + ok + unknown), stats.ExclusionRules())
    assert out["rushing"].to_dict() == {"f": True, "o": False, "u": False}
    assert out.at["f", "exclusion_reason"] == "rushing: 3 of 10 answers under 150 ms after the clip's end (tolerated 25%)"
    assert stats.exclusions(table(fast), stats.ExclusionRules(rushing_share=0.3))["rushing"].sum() == 0
    assert stats.exclusions(table(fast), stats.ExclusionRules(rushing_rt_ms=0))["rushing"].sum() == 0
    assert stats.exclusions(table(ok), stats.ExclusionRules(rushing_rt_ms=800))["rushing"].all()


@pytest.mark.django_db
def test_a_rushing_participant_finishes_is_exported_flagged_and_counted(make_study):
    study = make_study("rush", 3, familiarisation=2)
    hasty, careful = services.participant_start(study=study), services.participant_start(study=study)
    assert answer_all(hasty, rt=90).completed  # the completion code all the same
    answer_all(careful, rt=900)
    hasty.refresh_from_db()
    assert hasty.completion_code
    rows = list(csv.DictReader(io.StringIO(results_files(study)["responses.csv"].decode())))
    assert len(rows) == 18 and rows[0]["participant"] == hasty.public_id
    assert {(r["excluded"], r["exclusion_reason"]) for r in rows if r["participant"] == hasty.public_id} == \
        {("true", "rushing: 7 of 7 answers under 150 ms after the clip's end (tolerated 25%)")}
    per_condition = list(csv.DictReader(io.StringIO(results_files(study)["per_condition.csv"].decode())))
    assert sum(int(r["n"]) for r in per_condition) == 7  # the careful participant's analysed trials only


@pytest.mark.django_db
def test_import_sentence_set_sets_the_rules(tmp_path, media_root, capsys):
    bundle = write_bundle(tmp_path / "a.zip", manifest_for(2, catch=1))
    call_command("import_sentence_set", str(bundle), study="opts", catch_failures=2, straight_lining=False,
                 rushing_rt_ms=200, rushing_share=0.5, sound_check=False, screen_out_code="C0DE")
    s = Study.objects.get()
    assert (s.catch_failures, s.exclude_straight_lining, s.rushing_rt_ms, s.rushing_share, s.sound_check,
            s.screen_out_code) == (2, False, 200, 0.5, False, "C0DE")
    out = capsys.readouterr().out
    assert "1 catch trials" in out and "catch failures tolerated 2" in out and "sound check off" in out
    with pytest.raises(CommandError, match="rushing_share: Ensure this value is less than or equal to 1.0"):
        call_command("import_sentence_set", str(write_bundle(tmp_path / "b.zip", manifest_for(1, prefix="b"))),
                     study="other", rushing_share=3.0)
    assert not Study.objects.filter(slug="other").exists()  # nothing imported
