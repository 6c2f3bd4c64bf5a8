"""Settings come from the environment through helpers that refuse bad values; SQLite runs in WAL mode
with IMMEDIATE transactions; without SECRET_KEY (and DEBUG off) a random key is made once, private."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from django.core.exceptions import ImproperlyConfigured

from evaluation import settings as site_settings

ROOT = Path(__file__).resolve().parent.parent


def django_eval(env: dict, code: str) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "SECRET_KEY", "DEBUG")} | env
    return subprocess.run([sys.executable, "manage.py", "shell", "-v", "0", "-c", code], cwd=ROOT, env=full,
                          capture_output=True, text=True, timeout=120)


def test_env_helpers_refuse_bad_values(monkeypatch):
    monkeypatch.setenv("X_FLAG", "maybe")
    with pytest.raises(ImproperlyConfigured, match="X_FLAG='maybe' must be one of 1, true"):
        site_settings.env_bool("X_FLAG", False)
    monkeypatch.setenv("X_NUM", "ten")
    with pytest.raises(ImproperlyConfigured, match="X_NUM='ten' must be an integer"):
        site_settings.env_int("X_NUM", 1)
    monkeypatch.setenv("X_NUM", "0")
    with pytest.raises(ImproperlyConfigured, match="X_NUM=0 must be at least 1"):
        site_settings.env_int("X_NUM", 5, minimum=1)
    monkeypatch.setenv("X_LIST", " a.org, b.org ,")
    assert site_settings.env_list("X_LIST", []) == ["a.org", "b.org"]


def test_database_url_selects_postgresql():
    db = site_settings.database_from_url("postgres://ann:p%40ss@db.example:6543/study")
    assert (db["ENGINE"], db["NAME"], db["USER"], db["PASSWORD"], db["HOST"], db["PORT"]) == (
        "django.db.backends.postgresql", "study", "ann", "p@ss", "db.example", "6543")
    socket = site_settings.database_from_url("postgres://postgres@/study?host=/tmp/sock&port=5499")
    assert (socket["HOST"], socket["PORT"]) == ("/tmp/sock", "5499")
    assert (socket["CONN_MAX_AGE"], socket["CONN_HEALTH_CHECKS"], "OPTIONS" in socket) == (60, True, False)
    plain = site_settings.database_from_url("postgresql://ann@db.example/study?sslmode=require")
    assert (plain["HOST"], plain["PORT"], plain["OPTIONS"]) == ("db.example", "", {"sslmode": "require"})
    with pytest.raises(ImproperlyConfigured, match="scheme 'mysql' is not supported"):
        site_settings.database_from_url("mysql://x@y/z")
    with pytest.raises(ImproperlyConfigured, match="names no database"):
        site_settings.database_from_url("postgres://x@y/")


def test_database_url_accepts_sqlite_paths_and_keeps_the_sqlite_options():
    absolute = site_settings.database_from_url("sqlite:////srv/study/db.sqlite3")
    relative = site_settings.database_from_url("sqlite:///work/other.sqlite3")
    assert absolute["ENGINE"] == relative["ENGINE"] == "django.db.backends.sqlite3"
    assert (absolute["NAME"], relative["NAME"]) == (Path("/srv/study/db.sqlite3"),
                                                      site_settings.BASE_DIR / "work" / "other.sqlite3")
    assert absolute["OPTIONS"] == relative["OPTIONS"] == {
        "init_command": "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;", "transaction_mode": "IMMEDIATE",
        "timeout": 30}
    with pytest.raises(ImproperlyConfigured, match=r"names no database \(sqlite:////path/db.sqlite3\)"):
        site_settings.database_from_url("sqlite://")


def test_a_sqlite_database_url_opens_that_file_in_wal_mode(tmp_path):
    db = tmp_path / "elsewhere" / "study db.sqlite3"
    db.parent.mkdir()
    run = django_eval({"DATA_DIR": str(tmp_path / "site"), "DATABASE_URL": f"sqlite:///{db}"}, (
        "from django.db import connection; c = connection.cursor(); c.execute('PRAGMA journal_mode');"
        "print(c.fetchone()[0]); c.execute('PRAGMA busy_timeout'); print(c.fetchone()[0]);"
        "print(connection.settings_dict['OPTIONS']['transaction_mode'])"))
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["wal", "30000", "IMMEDIATE"]
    assert db.is_file() and not (tmp_path / "site" / "db.sqlite3").exists()


def test_a_bad_clip_accel_location_stops_the_site_with_its_name(tmp_path):
    run = django_eval({"DATA_DIR": str(tmp_path), "CLIP_ACCEL_REDIRECT": "protected-clips"},
                      "from django.conf import settings; settings.CLIP_ACCEL_REDIRECT")
    assert run.returncode != 0 and "CLIP_ACCEL_REDIRECT='protected-clips' must be a location path" in run.stderr


def test_sqlite_runs_in_wal_mode_with_immediate_transactions_and_a_private_key(tmp_path):
    run = django_eval({"DATA_DIR": str(tmp_path)}, (
        "from django.db import connection; from django.conf import settings;"
        "c = connection.cursor(); c.execute('PRAGMA journal_mode'); print(c.fetchone()[0]);"
        "c.execute('PRAGMA busy_timeout'); print(c.fetchone()[0]);"
        "print(settings.DATABASES['default']['OPTIONS']['transaction_mode'], settings.DEBUG)"))
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["wal", "30000", "IMMEDIATE", "False"]
    key = tmp_path / "secret_key"
    assert key.stat().st_mode & 0o777 == 0o600 and len(key.read_text()) > 40
    again = django_eval({"DATA_DIR": str(tmp_path)}, "from django.conf import settings; print(settings.SECRET_KEY)")
    assert again.stdout.strip() == key.read_text().strip()


def test_a_bad_debug_value_stops_the_site_with_its_name(tmp_path):
    run = django_eval({"DATA_DIR": str(tmp_path), "DEBUG": "perhaps"}, "from django.conf import settings; settings.DEBUG")
    assert run.returncode != 0 and "DEBUG='perhaps' must be one of" in run.stderr
