"""`manage.py backup OUT` and `restore`: a consistent copy of the database and the clips with their manifest,
taken while participants answer; a restored copy exports the same responses.csv. Each site here is its
own DATA_DIR driven through manage.py, as an experimenter would."""
from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from platform_helpers import manifest_for, write_bundle
from platform_pg import server_bin_dir, temporary_postgres

ROOT = Path(__file__).resolve().parent.parent
# ANSWER_PARTICIPANTS participants answering, one transaction per answer, until the file ANSWER_STOP appears
ANSWERING = """
import os, sys, pathlib
sys.path.insert(0, 'tests')
from platform_helpers import answer_all
from evaluation.study.models import Study
from evaluation.study.services import participant_start
study, stop = Study.objects.get(slug='bk'), pathlib.Path(os.environ.get('ANSWER_STOP', '/nonexistent'))
for k in range(int(os.environ['ANSWER_PARTICIPANTS'])):
    if stop.exists():
        break
    answer_all(participant_start(study=study), lambda t: 'real' if (t.index + k) % 2 else 'synthesised')
"""


def manage(env: dict, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "DEBUG")} | env
    run = subprocess.run([sys.executable, "manage.py", *args], cwd=ROOT, env=full, capture_output=True, text=True,
                         timeout=300)
    if check:
        assert run.returncode == 0, f"manage.py {' '.join(args)}:\n{run.stdout}\n{run.stderr}"
    return run


def site(root: Path, **extra) -> dict:
    return {"DATA_DIR": str(root), "SECRET_KEY": "backup-tests-only", **extra}


def study_site(tmp_path: Path, env: dict, participants: int = 3) -> dict:
    manage(env, "migrate", "-v", "0")
    bundle = write_bundle(tmp_path / "bk.zip", manifest_for(2, prefix="bk"))
    manage(env, "import_sentence_set", str(bundle), "--study", "bk", "--open")
    if participants:
        manage(env | {"ANSWER_PARTICIPANTS": str(participants)}, "shell", "-v", "0", "-c", ANSWERING)
    return env


def responses_csv(env: dict, out: Path) -> bytes:
    manage(env, "export_results", "bk", "--out", str(out))
    return (out / "responses.csv").read_bytes()


def test_a_restored_backup_exports_the_same_responses_csv(tmp_path):
    live = study_site(tmp_path, site(tmp_path / "live"))
    taken = manage(live, "backup", str(tmp_path / "backup"))
    assert "study_trial 18, study_participant 3), 18 answers, 6 clips" in taken.stdout
    manifest = json.loads((tmp_path / "backup" / "backup.json").read_text())
    assert len(manifest["clips"]) == 6 and all(len(c["sha256"]) == 64 for c in manifest["clips"])
    assert {c["condition"] for c in manifest["clips"]} == {"GT", "SW-DNN", "HMMI"}

    fresh = site(tmp_path / "fresh")
    restored = manage(fresh, "restore", str(tmp_path / "backup"))
    assert "6 clips" in restored.stdout
    assert responses_csv(fresh, tmp_path / "fresh-results") == responses_csv(live, tmp_path / "live-results")
    clips = sorted(p.name for p in (tmp_path / "fresh" / "media" / "clips").iterdir())
    assert clips == sorted(Path(c["file"]).name for c in manifest["clips"])


def answered_prefixes(db: Path) -> tuple[int, bool]:
    """Answered trials in ``db``, and whether every participant's answers are its first trials in order."""
    with sqlite3.connect(db) as c:
        answered = c.execute("SELECT count(*) FROM study_trial WHERE response != ''").fetchone()[0]
        rows = c.execute("SELECT participant_id, count(*), sum(response != ''), "
                         "coalesce(max(CASE WHEN response != '' THEN \"index\" END), -1) "
                         "FROM study_trial GROUP BY participant_id").fetchall()
    return answered, all(n_answered == last + 1 for _, _, n_answered, last in rows)


def test_a_backup_taken_while_participants_answer_is_one_moment_of_the_database(tmp_path):
    live = study_site(tmp_path, site(tmp_path / "live"), participants=0)
    db = tmp_path / "live" / "db.sqlite3"
    stop = tmp_path / "stop"
    writer = subprocess.Popen([sys.executable, "manage.py", "shell", "-v", "0", "-c", ANSWERING], cwd=ROOT,
                              env={**os.environ, **live, "ANSWER_PARTICIPANTS": "400", "ANSWER_STOP": str(stop)},
                              stderr=subprocess.PIPE, text=True)
    try:
        while answered_prefixes(db)[0] < 30:
            time.sleep(0.1)
        seen = []
        for k in range(3):
            before = answered_prefixes(db)[0]
            manage(live, "backup", str(tmp_path / f"backup-{k}"))
            after = answered_prefixes(db)[0]
            copy = tmp_path / f"backup-{k}" / "db.sqlite3"
            manifest = json.loads((tmp_path / f"backup-{k}" / "backup.json").read_text())
            with sqlite3.connect(copy) as c:
                assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
                rows = {t: c.execute(f'SELECT count(*) FROM "{t}"').fetchone()[0] for t in manifest["rows"]}
            assert rows == manifest["rows"]  # the copy is the snapshot the rows were counted in
            answered, prefixes = answered_prefixes(copy)
            assert answered == manifest["answers"] and before <= answered <= after and prefixes, (before, answered, after)
            seen.append(answered)
    finally:
        stop.touch()
        writer.wait(60)
    assert writer.returncode == 0, writer.stderr.read()
    assert seen[0] < seen[1] < seen[2]  # the participants went on answering between (and during) the copies
    assert not list(tmp_path.glob(".backup-*"))  # no partial folder left behind


def test_it_refuses_to_overwrite_and_a_damaged_or_foreign_backup(tmp_path):
    live = study_site(tmp_path, site(tmp_path / "live"), participants=1)
    manage(live, "backup", str(tmp_path / "backup"))
    again = manage(live, "backup", str(tmp_path / "backup"), check=False)
    assert again.returncode and "already exists: name a new folder" in again.stderr

    into_live = manage(live, "restore", str(tmp_path / "backup"), check=False)
    assert into_live.returncode and "already holds data" in into_live.stderr and "study_trial 6" in into_live.stderr
    assert "6 clips" in manage(live, "restore", str(tmp_path / "backup"), "--replace").stdout

    manifest = json.loads((tmp_path / "backup" / "backup.json").read_text())
    clip = tmp_path / "backup" / manifest["clips"][0]["file"]
    clip.unlink()  # a hard link to the live clip: damage a copy, not the site
    clip.write_bytes(b"not the clip")
    fresh = site(tmp_path / "fresh")
    damaged = manage(fresh, "restore", str(tmp_path / "backup"), check=False)
    assert damaged.returncode and f"{clip}: SHA-256 differs" in damaged.stderr
    assert not (tmp_path / "fresh" / "media" / "clips").exists() and not (tmp_path / "fresh" / "db.sqlite3").exists()


@pytest.mark.postgres
@pytest.mark.slow
@pytest.mark.skipif(server_bin_dir() is None, reason="no PostgreSQL server binary (apt-get install -y postgresql)")
def test_postgresql_is_backed_up_by_pg_dump_and_restored_by_pg_restore(tmp_path):
    import psycopg

    with temporary_postgres(port=54391) as url:
        base, query = url.split("?")
        with psycopg.connect(f"{base}?{query}".replace("postgres://", "postgresql://"), autocommit=True) as c:
            c.execute("CREATE DATABASE restored")
        live = study_site(tmp_path, site(tmp_path / "live", DATABASE_URL=url))
        taken = manage(live, "backup", str(tmp_path / "backup"))
        assert "postgresql database db.dump" in taken.stdout and "study_trial 18" in taken.stdout
        fresh = site(tmp_path / "fresh", DATABASE_URL=base.rsplit("/", 1)[0] + "/restored?" + query)
        sqlite_backup = manage(site(tmp_path / "other"), "restore", str(tmp_path / "backup"), check=False)
        assert "a postgresql backup cannot be restored into this sqlite database" in sqlite_backup.stderr
        manage(fresh, "restore", str(tmp_path / "backup"))
        assert responses_csv(fresh, tmp_path / "fresh-results") == responses_csv(live, tmp_path / "live-results")


def test_the_copy_is_the_snapshot_the_rows_were_counted_in(tmp_path, monkeypatch):
    """A write committed between the count and the copy is in neither: the copy reads the counting transaction."""
    from evaluation.study import backup

    live = tmp_path / "live.sqlite3"
    with sqlite3.connect(live) as c:
        c.execute("PRAGMA journal_mode=WAL")
        c.execute("CREATE TABLE answer (id INTEGER PRIMARY KEY)")
        c.executemany("INSERT INTO answer VALUES (?)", [(k,) for k in range(5)])

    def count_then_someone_answers(cursor, tables, quote):
        cursor.execute("SELECT count(*) FROM answer")
        rows = {"answer": cursor.fetchone()[0]}
        with sqlite3.connect(live) as other:  # a participant's answer, committed during the backup
            other.execute("INSERT INTO answer VALUES (99)")
        return backup.Snapshot(rows, 0, [])

    monkeypatch.setattr(backup, "_snapshot", count_then_someone_answers)
    snapshot = backup._sqlite_copy(live, tmp_path / "copy.sqlite3")
    with sqlite3.connect(tmp_path / "copy.sqlite3") as copy, sqlite3.connect(live) as now:
        assert (snapshot.rows["answer"], copy.execute("SELECT count(*) FROM answer").fetchone()[0],
                now.execute("SELECT count(*) FROM answer").fetchone()[0]) == (5, 5, 6)
