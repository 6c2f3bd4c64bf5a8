"""Consistent copies of the site's data while it serves (``manage.py backup``), and their restore.

A backup is a folder::

    backup.json   what it holds: when, the database engine, the rows of every table and the answered
                  trials at the moment of the copy, the database file's SHA-256, and the clips' manifest (file, bytes, SHA-256,
                  study, sentence, condition of every clip the copied database names)
    db.sqlite3    SQLite: the copy made by SQLite's online backup API
    db.dump       PostgreSQL: ``pg_dump --format=custom`` of the same snapshot the rows were counted in
    clips/        the clip files (hard links where OUT shares the clips' file system: clips are never
                  changed in place, only added and removed)

The rows are counted in the very snapshot that is copied (SQLite: one read transaction that the backup
API copies from; PostgreSQL: ``pg_export_snapshot`` handed to ``pg_dump --snapshot``), so the counts are
the live database's at the moment of the copy. Participants keep answering meanwhile: SQLite in WAL mode
lets the writers go on past a reader, and PostgreSQL's snapshot blocks no one. The folder is built
beside OUT under a temporary name and renamed when complete: OUT is either whole or absent.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import tempfile
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from django.conf import settings
from django.db import connections

from .models import Clip, Sentence, Study, Trial

FORMAT = 1
DATABASE_FILES = {"sqlite": "db.sqlite3", "postgresql": "db.dump"}
# tables that `migrate` fills by itself: a database holding nothing else has no data to lose
MIGRATE_TABLES = {"django_migrations", "django_content_type", "auth_permission"}


class BackupError(Exception):
    """A backup or restore that cannot go on; the message names the problem and the file."""


@dataclass
class Snapshot:
    rows: dict[str, int]  # table -> rows at the moment of the copy
    answers: int  # answered trials at the same moment
    clips: list[dict]  # the clips' manifest


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _engine(alias: str = "default") -> str:
    vendor = connections[alias].vendor
    if vendor not in DATABASE_FILES:
        raise BackupError(f"the {vendor} database engine is not supported (SQLite or PostgreSQL)")
    return vendor


def _clips_query(q) -> str:
    """The clips with their sentence and study, in identifiers quoted by ``q``."""
    c, s, st = Clip._meta.db_table, Sentence._meta.db_table, Study._meta.db_table
    return (f"SELECT c.{q('token')}, c.{q('size_bytes')}, st.{q('slug')}, s.{q('key')}, c.{q('condition')} "
            f"FROM {q(c)} c JOIN {q(s)} s ON s.{q('id')} = c.{q('sentence_id')} "
            f"JOIN {q(st)} st ON st.{q('id')} = s.{q('study_id')} ORDER BY c.{q('id')}")


def _snapshot(cursor, tables: list[str], quote) -> Snapshot:
    rows = {}
    for table in tables:
        cursor.execute(f"SELECT count(*) FROM {quote(table)}")
        rows[table] = cursor.fetchone()[0]
    cursor.execute(f"SELECT count(*) FROM {quote(Trial._meta.db_table)} WHERE {quote('response')} != ''")
    answers = cursor.fetchone()[0]
    cursor.execute(_clips_query(quote))
    clips = [{"file": f"clips/{token}.mp4", "bytes": size, "study": slug, "sentence": key, "condition": cond}
             for token, size, slug, key, cond in cursor.fetchall()]
    return Snapshot(rows, answers, clips)


def _quote(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _sqlite_copy(source_path: Path, target_path: Path) -> Snapshot:
    """Count and copy one read snapshot of the live SQLite file: the backup API reads in the open transaction."""
    if not source_path.is_file():
        raise BackupError(f"{source_path}: no such database file")
    source = sqlite3.connect(source_path, timeout=30, isolation_level=None)
    target = sqlite3.connect(target_path)
    try:
        source.execute("BEGIN")  # deferred: a read transaction, writers (WAL) go on
        cursor = source.cursor()
        cursor.execute("SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%' ORDER BY name")
        snapshot = _snapshot(cursor, [r[0] for r in cursor.fetchall()], _quote)
        source.backup(target)  # one step, inside the read transaction: exactly the pages just counted
        source.execute("COMMIT")
    finally:
        source.close()
        target.close()
    return snapshot


def _pg_environment(db: dict) -> dict:
    """libpq's variables for the pg_dump/pg_restore of Django's connection ``db``."""
    env = {**os.environ, "PGDATABASE": str(db["NAME"]), "PGUSER": str(db.get("USER") or ""),
           "PGHOST": str(db.get("HOST") or ""), "PGPORT": str(db.get("PORT") or "")}
    if db.get("PASSWORD"):
        env["PGPASSWORD"] = str(db["PASSWORD"])
    if (db.get("OPTIONS") or {}).get("sslmode"):
        env["PGSSLMODE"] = db["OPTIONS"]["sslmode"]
    return {k: v for k, v in env.items() if v != ""}


def _run(command: list[str], env: dict, what: str) -> None:
    if shutil.which(command[0]) is None:
        raise BackupError(f"{command[0]} not found: install the PostgreSQL client programs")
    run = subprocess.run(command, env=env, capture_output=True, text=True)
    if run.returncode:
        raise BackupError(f"{what} failed ({command[0]} exit {run.returncode}): {run.stderr.strip()[-2000:]}")


def _postgres_copy(alias: str, target_path: Path) -> Snapshot:
    """Count in a REPEATABLE READ transaction and have pg_dump copy that same exported snapshot."""
    import psycopg

    connection = connections[alias]
    conn = psycopg.connect(**connection.get_connection_params())
    try:
        conn.isolation_level = psycopg.IsolationLevel.REPEATABLE_READ
        with conn.cursor() as cursor:
            cursor.execute("SELECT pg_export_snapshot()")
            snapshot_id = cursor.fetchone()[0]
            cursor.execute("SELECT tablename FROM pg_tables WHERE schemaname = current_schema() ORDER BY tablename")
            snapshot = _snapshot(cursor, [r[0] for r in cursor.fetchall()], _quote)
            _run(["pg_dump", "--format=custom", "--no-owner", f"--snapshot={snapshot_id}", "--file", str(target_path)],
                 _pg_environment(connection.settings_dict), "pg_dump")
        conn.rollback()
    finally:
        conn.close()
    return snapshot


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:  # another file system, or one without hard links
        shutil.copy2(source, target)


def backup(out: str | Path, *, alias: str = "default", progress: bool = True) -> dict:
    """Write the backup folder ``out`` (refused if it exists); returns its backup.json as a dict."""
    from tqdm import tqdm

    out = Path(out).resolve()
    if out.exists():
        raise BackupError(f"{out} already exists: name a new folder (backups never overwrite)")
    out.parent.mkdir(parents=True, exist_ok=True)
    engine = _engine(alias)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        database = work / DATABASE_FILES[engine]
        started = datetime.now(timezone.utc)
        if engine == "sqlite":
            snapshot = _sqlite_copy(Path(connections[alias].settings_dict["NAME"]), database)
        else:
            snapshot = _postgres_copy(alias, database)
        (work / "clips").mkdir()
        media = Path(settings.MEDIA_ROOT)
        for clip in tqdm(snapshot.clips, desc="clips", unit="clip", disable=not progress or not snapshot.clips):
            source = media / clip["file"]
            if not source.is_file():
                raise BackupError(f"{source}: clip named by the database is missing "
                                  f"({clip['study']} {clip['sentence']} {clip['condition']})")
            _link_or_copy(source, work / clip["file"])
            clip["sha256"] = sha256(work / clip["file"])
        manifest = {"format": FORMAT, "created_at": started.isoformat(timespec="seconds"), "engine": engine,
                    "database": database.name, "database_sha256": sha256(database),
                    "rows": snapshot.rows, "answers": snapshot.answers, "clips": snapshot.clips}
        (work / "backup.json").write_text(json.dumps(manifest, indent=1) + "\n")
        os.chmod(work, 0o700)  # the database holds the experimenters' password hashes
        os.rename(work, out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return manifest


def read_backup(folder: str | Path) -> dict:
    """backup.json of ``folder``, every file it names checked against its SHA-256."""
    folder = Path(folder)
    path = folder / "backup.json"
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise BackupError(f"{path}: no such file (not a backup folder)") from None
    except json.JSONDecodeError as exc:
        raise BackupError(f"{path}: not JSON: {exc}") from None
    if manifest.get("format") != FORMAT or manifest.get("engine") not in DATABASE_FILES:
        raise BackupError(f"{path}: format {manifest.get('format')!r}, engine {manifest.get('engine')!r}: not a backup "
                          f"this version reads (format {FORMAT}, engine sqlite or postgresql)")
    checks = [(manifest["database"], manifest["database_sha256"])] + [(c["file"], c["sha256"]) for c in manifest["clips"]]
    for name, digest in checks:
        file = folder / name
        if not file.is_file():
            raise BackupError(f"{file}: missing from the backup")
        if sha256(file) != digest:
            raise BackupError(f"{file}: SHA-256 differs from backup.json's: the backup is damaged")
    return manifest


def live_rows(alias: str = "default") -> dict[str, int]:
    """Rows per table of the site's database now."""
    connection = connections[alias]
    with connection.cursor() as cursor:
        tables = connection.introspection.table_names(cursor)
        counts = {}
        for table in tables:
            cursor.execute(f"SELECT count(*) FROM {connection.ops.quote_name(table)}")
            counts[table] = cursor.fetchone()[0]
    return counts


def restore(folder: str | Path, *, replace: bool = False, alias: str = "default", progress: bool = True) -> dict:
    """Put the backup ``folder`` back: its clips into MEDIA_ROOT, then its database in one transaction.

    Refused, before anything is written, when the backup is damaged, was taken from the other engine, or
    the site's database already holds data and ``replace`` is not given. Returns the backup's manifest.
    """
    from tqdm import tqdm

    folder = Path(folder)
    manifest = read_backup(folder)
    engine = _engine(alias)
    if manifest["engine"] != engine:
        raise BackupError(f"{folder}: a {manifest['engine']} backup cannot be restored into this {engine} database")
    held = {t: n for t, n in live_rows(alias).items() if n and t not in MIGRATE_TABLES}
    if held and not replace:
        listed = ", ".join(f"{t} {n}" for t, n in sorted(held.items()))
        raise BackupError(f"the site's database already holds data (rows: {listed}): restore --replace to overwrite it")
    clips = Path(settings.MEDIA_ROOT) / "clips"
    for clip in manifest["clips"]:
        target = Path(settings.MEDIA_ROOT) / clip["file"]
        if target.exists() and sha256(target) != clip["sha256"]:
            raise BackupError(f"{target}: differs from the backup's clip of the same name")
    clips.mkdir(parents=True, exist_ok=True)
    for clip in tqdm(manifest["clips"], desc="clips", unit="clip", disable=not progress or not manifest["clips"]):
        target = Path(settings.MEDIA_ROOT) / clip["file"]
        if not target.exists():
            part = target.with_name(target.name + ".part")
            shutil.copy2(folder / clip["file"], part)
            os.replace(part, target)
    connection = connections[alias]
    database = folder / manifest["database"]
    if engine == "sqlite":
        connection.close()
        source = sqlite3.connect(f"file:{database}?mode=ro", uri=True)
        target = sqlite3.connect(connection.settings_dict["NAME"], timeout=30)
        try:
            source.backup(target)  # one step: the target is rewritten in a single transaction
        finally:
            source.close()
            target.close()
    else:
        connection.close()
        _run(["pg_restore", "--clean", "--if-exists", "--no-owner", "--single-transaction", "--exit-on-error",
              "--dbname", str(connection.settings_dict["NAME"]), str(database)],
             _pg_environment(connection.settings_dict), "pg_restore")
    now = live_rows(alias)
    differ = {t: (n, now.get(t)) for t, n in manifest["rows"].items() if now.get(t) != n}
    answers = Trial.objects.using(alias).exclude(response="").count()
    if answers != manifest["answers"]:
        differ["answers"] = (manifest["answers"], answers)
    if differ:
        raise BackupError(f"{folder}: restored, but rows differ from backup.json (table: backup, now): {differ}")
    return manifest
