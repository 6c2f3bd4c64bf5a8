"""The management commands: import_sentence_set, export_results, create_experimenter."""
from __future__ import annotations

import pytest
from django.contrib.auth import get_user_model
from django.core.management import CommandError, call_command

from evaluation.study import services
from evaluation.study.models import Study
from platform_helpers import answer_all, manifest_for, media_root, write_bundle  # noqa: F401

pytestmark = pytest.mark.django_db


def test_import_creates_a_closed_study_unless_open_is_given(tmp_path, media_root, capsys):
    call_command("import_sentence_set", str(write_bundle(tmp_path / "a.zip", manifest_for(2, prefix="a"))), study="x")
    assert not Study.objects.get(slug="x").is_open
    call_command("import_sentence_set", str(write_bundle(tmp_path / "b.zip", manifest_for(1, prefix="b"))),
                 study="x", open=True)
    study = Study.objects.get(slug="x")
    assert study.is_open and study.sentences.count() == 3 and study.sentence_sets.count() == 2
    assert "study x: added 'test set b': 1 sentences (0 practice) x 3 conditions" in capsys.readouterr().out


def test_import_refuses_with_the_reason(tmp_path, media_root):
    with pytest.raises(CommandError, match="refused: manifest format 9 is not supported"):
        call_command("import_sentence_set", str(write_bundle(tmp_path / "a.zip", manifest_for(1) | {"format": 9})),
                     study="x")
    with pytest.raises(CommandError, match="no such file"):
        call_command("import_sentence_set", str(tmp_path / "missing.zip"), study="x")
    assert not Study.objects.exists()


def test_export_writes_every_file(tmp_path, media_root, capsys):
    call_command("import_sentence_set", str(write_bundle(tmp_path / "a.zip", manifest_for(2))), study="x", open=True)
    answer_all(services.participant_start(study=Study.objects.get()))
    call_command("export_results", "x", out=str(tmp_path / "out"))
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted([
        "responses.csv", "per_sentence.csv", "per_condition.csv", "pairwise.csv", "per_participant.csv",
        "mixed_effects.csv", "figure2.png", "figure2.svg"])
    assert "1 participants (1 finished), 6 responses, 1 analysed" in capsys.readouterr().out
    with pytest.raises(CommandError, match=r"no study 'nope' \(studies: x\)"):
        call_command("export_results", "nope", out=str(tmp_path / "out"))


def test_create_experimenter_takes_the_password_from_the_environment(monkeypatch, capsys):
    monkeypatch.setenv("EXPERIMENTER_PASSWORD", "s3cret-pass")
    call_command("create_experimenter", "ada")
    user = get_user_model().objects.get(username="ada")
    assert user.is_staff and user.check_password("s3cret-pass")
    monkeypatch.delenv("EXPERIMENTER_PASSWORD")
    call_command("create_experimenter", "ada")
    out = capsys.readouterr().out
    assert "updated experimenter 'ada'" in out
    printed = out.rsplit("password: ", 1)[1].strip()
    user.refresh_from_db()
    assert user.check_password(printed) and get_user_model().objects.count() == 1


def test_replace_swaps_the_sentences_until_participants_arrive(tmp_path, media_root, django_capture_on_commit_callbacks):
    first = write_bundle(tmp_path / "a.zip", manifest_for(2, prefix="v1"))
    second = write_bundle(tmp_path / "b.zip", manifest_for(3, prefix="v1"))  # same ids, a new build
    call_command("import_sentence_set", str(first), study="x", open=True)
    old_clips = set((media_root / "clips").iterdir())
    with pytest.raises(CommandError, match=r"already has sentences \['v1-001', 'v1-002'\]"):
        call_command("import_sentence_set", str(second), study="x")
    with django_capture_on_commit_callbacks(execute=True):
        call_command("import_sentence_set", str(second), study="x", replace=True)
    study = Study.objects.get()
    assert study.sentences.count() == 3 and study.sentence_sets.count() == 1
    new_clips = set((media_root / "clips").iterdir())
    assert len(new_clips) == 9 and not (old_clips & new_clips)  # the old files are gone
    services.participant_start(study=study)
    with pytest.raises(CommandError, match="has 1 participants; its sentences cannot be replaced"):
        call_command("import_sentence_set", str(first), study="x", replace=True)
    assert set((media_root / "clips").iterdir()) == new_clips and study.sentences.count() == 3
