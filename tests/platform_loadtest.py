"""Bounded load test of the study site on loopback, against the production server (manage.py serve:
gunicorn + whitenoise), with SQLite and with PostgreSQL.

Each simulated participant is one thread with its own keep-alive connection and cookies: consent page,
consent, then for every trial the trial page and the answer (one answer in every 20 is sent twice, as a
double click would), then the completion page. Afterwards the database must hold exactly
participants x trials answers, every participant finished: none lost, none duplicated.

    .venv/bin/python tests/platform_loadtest.py [--participants 200] [--sentences 20] [--database sqlite postgres]
                                                [--backup]

With --backup, `manage.py backup` runs once half the answers are in, while the participants go on: the
answers in the copy must lie between the live counts just before and just after it, and the restored copy
must hold the rows backup.json counted in the live database at the moment of the copy; after the run a
second backup is restored into a fresh site, whose responses.csv must equal the live site's, byte for byte.

Not part of the test suite (it takes minutes); its numbers go in the README.
"""
from __future__ import annotations

import argparse
import http.client
import json
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import ExitStack
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

CSRF = re.compile(r'name="csrfmiddlewaretoken" value="([^"]+)"')
TRIAL = re.compile(r"Trial (\d+) of (\d+)")


class Participant(threading.Thread):
    def __init__(self, port: int, slug: str, start_gate: threading.Event):
        super().__init__(daemon=True)
        self.port, self.slug, self.gate = port, slug, start_gate
        self.cookies: dict[str, str] = {}
        self.submit_s: list[float] = []
        self.requests = 0
        self.error: str | None = None
        self.answered = 0

    def request(self, method: str, path: str, body: dict | None = None) -> tuple[int, str, dict]:
        headers = {"Cookie": "; ".join(f"{k}={v}" for k, v in self.cookies.items()), "Host": "127.0.0.1"}
        data = None
        if body is not None:
            from urllib.parse import urlencode

            data = urlencode(body)
            headers["Content-Type"] = "application/x-www-form-urlencoded"
        for attempt in range(3):
            try:
                self.conn.request(method, path, body=data, headers=headers)
                r = self.conn.getresponse()
                text = r.read().decode("utf-8", "replace")
                break
            except (ConnectionError, http.client.HTTPException, socket.timeout):
                self.conn.close()  # the server closed an idle keep-alive connection: reconnect
                self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
                if attempt == 2:
                    raise
        self.requests += 1
        for name, value in r.getheaders():
            if name.lower() == "set-cookie":
                k, v = value.split(";", 1)[0].split("=", 1)
                self.cookies[k] = v
        return r.status, text, dict(r.getheaders())

    def run(self):
        self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        self.gate.wait()
        try:
            status, page, _ = self.request("GET", f"/s/{self.slug}/")
            assert status == 200, f"consent page: {status}"
            token = CSRF.search(page).group(1)
            status, _, headers = self.request("POST", f"/s/{self.slug}/", {"csrfmiddlewaretoken": token, "consent": "yes"})
            assert status == 302, f"consent: {status}"
            while True:
                status, page, headers = self.request("GET", f"/s/{self.slug}/trial/")
                if status == 302 and headers.get("Location", "").endswith("/done/"):
                    break
                assert status == 200, f"trial page: {status}"
                number = int(TRIAL.search(page).group(1))
                form = {"csrfmiddlewaretoken": CSRF.search(page).group(1), "index": number,
                        "response": "real" if hash((id(self), number)) % 2 else "synthesised",
                        "rt_ms": 300 + number, "played": "1"}
                for _ in range(2 if number % 20 == 7 else 1):  # now and then a double click
                    t0 = time.perf_counter()
                    status, _, _ = self.request("POST", f"/s/{self.slug}/trial/", form)
                    self.submit_s.append(time.perf_counter() - t0)
                    assert status == 302, f"answer {number}: {status}"
                self.answered += 1
            status, page, _ = self.request("GET", f"/s/{self.slug}/done/")
            assert status == 200 and "completion-code" in page, f"done page: {status}"
        except Exception as exc:  # reported, and the run fails
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.conn.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def manage(env, *args, capture=True) -> str:
    run = subprocess.run([sys.executable, "manage.py", *args], cwd=ROOT, env=env, capture_output=capture, text=True)
    if run.returncode:
        raise SystemExit(f"manage.py {' '.join(args)} failed:\n{run.stdout}\n{run.stderr}")
    return run.stdout


def answered_now(env: dict) -> int:
    """Answered trials in the site of ``env`` now, read straight from its database."""
    query = "SELECT count(*) FROM study_trial WHERE response != ''"
    if env.get("DATABASE_URL"):
        import psycopg

        with psycopg.connect(env["DATABASE_URL"].replace("postgres://", "postgresql://", 1)) as c:
            return c.execute(query).fetchone()[0]
    import sqlite3

    with sqlite3.connect(Path(env["DATA_DIR"]) / "db.sqlite3", timeout=30) as c:
        return c.execute(query).fetchone()[0]


def backup_during_load(env: dict, people: list, expected: int, out: Path, result: dict) -> None:
    """Once half the answers are in: the live count, `manage.py backup`, the live count again."""
    while sum(p.answered for p in people) < expected // 2 and any(p.is_alive() for p in people):
        time.sleep(0.05)
    result["answered_before"] = answered_now(env)
    t0 = time.perf_counter()
    result["stdout"] = manage(env, "backup", str(out), "-v", "0").strip()
    result["seconds"] = round(time.perf_counter() - t0, 2)
    result["answered_after"] = answered_now(env)


def restored_site(tmp: Path, env: dict, name: str) -> dict:
    """A fresh site for a restore: its own DATA_DIR, and for PostgreSQL its own database on the same server."""
    fresh = {**env, "DATA_DIR": str(tmp / name)}
    if env.get("DATABASE_URL"):
        import psycopg

        with psycopg.connect(env["DATABASE_URL"].replace("postgres://", "postgresql://", 1), autocommit=True) as c:
            c.execute(f'CREATE DATABASE "{name}"')
        fresh["DATABASE_URL"] = env["DATABASE_URL"].replace("/postgres?", f"/{name}?", 1)
    return fresh


def check_backups(tmp: Path, env: dict, during: dict) -> dict:
    """Restore the backup taken under load and one taken after it; compare counts and responses.csv."""
    mid = restored_site(tmp, env, "restored_mid")
    manage(mid, "restore", str(tmp / "backup-during"), "-v", "0")  # refuses if rows differ from backup.json's
    taken = json.loads((tmp / "backup-during" / "backup.json").read_text())
    in_copy = answered_now(mid)
    manage(env, "backup", str(tmp / "backup-after"), "-v", "0")
    after = restored_site(tmp, env, "restored_after")
    manage(after, "restore", str(tmp / "backup-after"), "-v", "0")
    manage(env, "export_results", "load", "--out", str(tmp / "results-live"))
    manage(after, "export_results", "load", "--out", str(tmp / "results-restored"))
    live_csv = (tmp / "results-live" / "responses.csv").read_bytes()
    same = live_csv == (tmp / "results-restored" / "responses.csv").read_bytes()
    return {**during, "answered_in_copy": in_copy, "answers_in_backup_json": taken["answers"],
            "rows_in_backup_json": {t: taken["rows"][t] for t in ("study_participant", "study_trial")},
            "restored_rows_equal_backup_json": True, "responses_csv_rows": live_csv.count(b"\n") - 1,
            "restored_responses_csv_identical": same,
            "ok": same and in_copy == taken["answers"] and during["answered_before"] <= in_copy <= during["answered_after"]}


def run_once(database: str, participants: int, sentences: int, workers: int, threads: int,
             with_backup: bool = False) -> dict:
    from platform_helpers import manifest_for, write_bundle
    from platform_pg import temporary_postgres

    with ExitStack() as stack:
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="loadtest-")))
        env = {**os.environ, "DATA_DIR": str(tmp / "site"), "SECRET_KEY": "load-test-only", "DEBUG": "0",
               "ALLOWED_HOSTS": "127.0.0.1"}
        env.pop("DATABASE_URL", None)
        if database == "postgres":
            env["DATABASE_URL"] = stack.enter_context(temporary_postgres(port=free_port()))
        bundle = write_bundle(tmp / "bundle.zip", manifest_for(sentences, prefix="load"))
        manage(env, "migrate", "-v", "0")
        manage(env, "import_sentence_set", str(bundle), "--study", "load", "--open", "--no-sound-check")  # trials only
        port = free_port()
        server = subprocess.Popen([sys.executable, "manage.py", "serve", "--bind", f"127.0.0.1:{port}",
                                   "--workers", str(workers), "--threads", str(threads)],
                                  cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  start_new_session=True)
        stack.callback(lambda: (os.killpg(server.pid, signal.SIGTERM), server.wait(20)))
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.1)
        gate = threading.Event()
        people = [Participant(port, "load", gate) for _ in range(participants)]
        for p in people:
            p.start()
        during: dict = {}
        backup_thread = threading.Thread(target=backup_during_load, daemon=True, args=(
            env, people, participants * sentences * 3, tmp / "backup-during", during))
        t0 = time.perf_counter()
        gate.set()
        if with_backup:
            backup_thread.start()
        for p in people:
            p.join()
        elapsed = time.perf_counter() - t0
        if with_backup:
            backup_thread.join()
            backup = check_backups(tmp, env, during)
        counts = json.loads(manage(env, "shell", "-v", "0", "-c", (
            "import json; from evaluation.study.models import Trial, Participant;"
            "from django.db.models import Count;"
            "answered = Trial.objects.exclude(response='');"
            "per = list(answered.values('participant').annotate(n=Count('id')).values_list('n', flat=True));"
            "print(json.dumps({'participants': Participant.objects.count(),"
            " 'finished': Participant.objects.filter(completed_at__isnull=False).count(),"
            " 'answered': answered.count(), 'trials': Trial.objects.count(), 'per_participant': sorted(set(per))}))"))
                            .strip().splitlines()[-1])
    lat = sorted(x for p in people for x in p.submit_s)
    errors = [p.error for p in people if p.error]
    result = {
        "database": database, "participants": participants, "trials_each": sentences * 3,
        "seconds": round(elapsed, 1), "requests": sum(p.requests for p in people),
        "requests_per_s": round(sum(p.requests for p in people) / elapsed, 1),
        "submits": len(lat), "submit_p50_ms": round(1000 * statistics.median(lat), 1) if lat else None,
        "submit_p95_ms": round(1000 * lat[int(0.95 * (len(lat) - 1))], 1) if lat else None,
        "submit_max_ms": round(1000 * lat[-1], 1) if lat else None,
        "errors": errors[:5], "n_errors": len(errors), "db": counts,
        "ok": (not errors and counts["participants"] == participants and counts["finished"] == participants
               and counts["answered"] == participants * sentences * 3 and counts["per_participant"] == [sentences * 3]),
    }
    if with_backup:
        result["backup"] = backup
        result["ok"] &= backup["ok"]
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", type=int, default=200)
    ap.add_argument("--sentences", type=int, default=20, help="sentences x 3 conditions = trials each (default 60)")
    ap.add_argument("--database", nargs="+", default=["sqlite", "postgres"], choices=["sqlite", "postgres"])
    ap.add_argument("--workers", type=int, default=3)
    ap.add_argument("--threads", type=int, default=8)
    ap.add_argument("--backup", action="store_true", help="take a backup under load, restore it and compare")
    args = ap.parse_args()
    ok = True
    for database in args.database:
        result = run_once(database, args.participants, args.sentences, args.workers, args.threads, args.backup)
        ok &= result["ok"]
        print(json.dumps(result), flush=True)
        print(f"{database}: {result['participants']} participants x {result['trials_each']} trials in "
              f"{result['seconds']} s; submit p50 {result['submit_p50_ms']} ms, p95 {result['submit_p95_ms']} ms; "
              f"{result['requests_per_s']} req/s; answers stored {result['db']['answered']} "
              f"(expected {result['participants'] * result['trials_each']}); "
              f"{'OK' if result['ok'] else 'FAILED'}", flush=True)
        if args.backup:
            b = result["backup"]
            print(f"{database}: backup under load in {b['seconds']} s: answers live before {b['answered_before']}, "
                  f"counted live at the copy {b['answers_in_backup_json']}, in the restored copy {b['answered_in_copy']}, "
                  f"live after {b['answered_after']}; restored rows equal backup.json's {b['rows_in_backup_json']}; "
                  f"after the run, restored responses.csv "
                  f"({b['responses_csv_rows']} rows) {'identical' if b['restored_responses_csv_identical'] else 'DIFFERENT'}",
                  flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
