"""The platform against a real PostgreSQL server started here: the behaviour tests run again with
DATABASE_URL pointing at it (answers, Latin square, pages, results, and the concurrency races)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from platform_pg import server_bin_dir, temporary_postgres

pytestmark = [pytest.mark.postgres, pytest.mark.slow,
              pytest.mark.skipif(server_bin_dir() is None,
                                 reason="no PostgreSQL server binary (apt-get install -y postgresql)")]
ROOT = Path(__file__).resolve().parent.parent
FILES = ["test_platform_answers.py", "test_platform_balanced_design.py", "test_platform_participant_pages.py",
         "test_platform_results.py", "test_platform_concurrency.py"]


def test_the_platform_works_on_postgresql(tmp_path):
    with temporary_postgres() as url:
        env = {**os.environ, "DATABASE_URL": url, "DATA_DIR": str(tmp_path / "site")}
        run = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs", *[f"tests/{f}" for f in FILES],
             "--override-ini", "addopts="],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        check = subprocess.run(
            [sys.executable, "-c", "import django, os; os.environ['DJANGO_SETTINGS_MODULE']='evaluation.settings';"
             "django.setup(); from django.db import connection; print(connection.vendor)"],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
    assert check.stdout.strip() == "postgresql", check.stderr
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert " passed" in run.stdout and "skipped" not in run.stdout, run.stdout[-2000:]
