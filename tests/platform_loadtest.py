"""Load test of the study site on loopback, against the production stack, with SQLite and PostgreSQL.

Two modes:

closed  every participant asks for its next page the moment the last answer came back (no pause, no
        clips): the saturation figure. Run at several client counts to find the knee, the request rate
        past which more clients bring only longer waits.
paced   open loop, what the participants of a real study do: N arrive evenly over --arrival-s (60 s), and
        each answers one trial about every --period-s (4 s, jittered by an eighth): the trial page, its
        clip fetched in full (as the browser's <video preload="auto"> does), then the answer when its
        time comes, whether the server was quick or slow. One answer in 20 is sent twice (a double click).

The server is ``manage.py serve`` (gunicorn); with --front nginx (the default when nginx is installed)
nginx stands in front as docs/capacity.md deploys it: clips by X-Accel-Redirect, at most --max-inflight
requests in the app at once, the rest answered 503 with Retry-After at once. The client honours
Retry-After and retries (an answer is idempotent: the site keeps the first). Afterwards the database must
hold exactly the answers the server acknowledged, each once, and (when nothing gave up) every
participant finished: none lost, none duplicated.

With --backup, `manage.py backup` runs once half the answers are in, while the participants go on: the
answers in the copy must lie between the live counts just before and just after it, and the restored copy
must hold the rows backup.json counted in the live database at the moment of the copy; after the run a
second backup is restored into a fresh site, whose responses.csv must equal the live site's, byte for byte.

The client is one asyncio process with aiohttp: one session (cookie jar, keep-alive pool) per
participant, as a browser has, for a fraction of the CPU a thread per participant costs, so that the
load generator takes little from the server it measures; its CPU share is reported.

    .venv/bin/python tests/platform_loadtest.py paced --participants 200 1000 --database sqlite postgres
    .venv/bin/python tests/platform_loadtest.py closed --participants 10 25 50 100 200 --database sqlite

Not part of the test suite (it takes minutes); its numbers go in docs/capacity.md.
"""
from __future__ import annotations

import argparse
import asyncio
import collections
import json
import os
import random
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import aiohttp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))
from net import free_port, wait_for_port  # noqa: E402

CSRF = re.compile(r'name="csrfmiddlewaretoken" value="([^"]+)"')
TRIAL = re.compile(r"Trial (\d+) of (\d+)")
CLIP = re.compile(r'<video id="clip" src="([^"]+)"')
TRIES = 30  # a request is given up after this many 503s or failures (about a minute of retrying)
KINDS = ("page", "clip", "answer")


class GaveUp(Exception):
    pass


class Stats:
    """What the client saw: latencies of answered requests (s) by kind, and every other outcome."""

    def __init__(self):
        self.latency = collections.defaultdict(list)  # page, clip (first byte), clip_full, answer, consent
        self.outcomes = collections.Counter()  # "answer 503", "page ServerTimeoutError", ...
        self.lag = []  # how late each answer went out after its scheduled time (s)
        self.requests = 0
        self.consented = self.acknowledged = self.finished = 0
        self.errors = []


class Participant:
    def __init__(self, base: str, slug: str, stats: Stats, *, fetch_clip: bool, period_s: float, rng: random.Random):
        self.base, self.slug, self.stats = base, slug, stats
        self.fetch_clip, self.period_s, self.rng = fetch_clip, period_s, rng

    async def send(self, http: aiohttp.ClientSession, kind: str, method: str, path: str, data=None):
        """One request with the retries a well-behaved client makes; returns (status, text, headers)."""
        loop = asyncio.get_running_loop()
        for _ in range(TRIES):
            t0 = loop.time()
            try:
                async with http.request(method, self.base + path, data=data, allow_redirects=False) as r:
                    if r.status in (502, 503, 504):  # the front server says: not now, try again
                        self.stats.outcomes[f"{kind} {r.status}"] += 1
                        wait = float(r.headers.get("Retry-After", "1"))
                        await r.read()
                    elif kind == "clip":
                        first = await r.content.readany()
                        self.stats.latency["clip"].append(loop.time() - t0)
                        size = len(first) + len(await r.content.read())
                        self.stats.latency["clip_full"].append(loop.time() - t0)
                        if r.status != 200 or size != int(r.headers["Content-Length"]):
                            raise GaveUp(f"clip: {r.status}, {size} of {r.headers.get('Content-Length')} bytes")
                        return r.status, "", r.headers
                    else:
                        text = await r.text()
                        self.stats.latency[kind].append(loop.time() - t0)
                        return r.status, text, r.headers
            except (TimeoutError, aiohttp.ClientError) as exc:
                self.stats.outcomes[f"{kind} {type(exc).__name__}"] += 1
                wait = 1.0
            finally:
                self.stats.requests += 1
            await asyncio.sleep(wait * self.rng.uniform(0.5, 1.5))  # spread the retries out
        raise GaveUp(f"{kind} {path}: no answer after {TRIES} tries")

    async def run(self, start_at: float):
        loop = asyncio.get_running_loop()
        await asyncio.sleep(max(0.0, start_at - loop.time()))
        jar = aiohttp.CookieJar(unsafe=True)  # cookies for 127.0.0.1, an IP address
        async with aiohttp.ClientSession(cookie_jar=jar, connector=aiohttp.TCPConnector(limit=2),
                                         timeout=aiohttp.ClientTimeout(total=30)) as http:
            try:
                await self.session(http, loop)
            except Exception as exc:  # reported, and the run fails
                self.stats.errors.append(f"{type(exc).__name__}: {exc}")

    async def session(self, http, loop):
        status, page, _ = await self.send(http, "page", "GET", f"/s/{self.slug}/")
        assert status == 200, f"consent page: {status}"
        status, _, _ = await self.send(http, "consent", "POST", f"/s/{self.slug}/",
                                       {"csrfmiddlewaretoken": CSRF.search(page).group(1), "consent": "yes"})
        assert status == 302, f"consent: {status}"
        self.stats.consented += 1
        due = loop.time()
        while True:
            status, page, headers = await self.send(http, "page", "GET", f"/s/{self.slug}/trial/")
            if status == 302 and headers.get("Location", "").endswith("/done/"):
                break
            assert status == 200, f"trial page: {status}"
            number = int(TRIAL.search(page).group(1))
            if self.fetch_clip:
                await self.send(http, "clip", "GET", CLIP.search(page).group(1))
            form = {"csrfmiddlewaretoken": CSRF.search(page).group(1), "index": number,
                    "response": self.rng.choice(["real", "synthesised"]), "rt_ms": 300 + number, "played": "1"}
            if self.period_s:
                due += self.period_s * self.rng.uniform(0.875, 1.125)
                await asyncio.sleep(max(0.0, due - loop.time()))
                self.stats.lag.append(max(0.0, loop.time() - due))
            for click in range(2 if number % 20 == 7 else 1):  # now and then a double click
                status, _, _ = await self.send(http, "answer", "POST", f"/s/{self.slug}/trial/", form)
                assert status == 302, f"answer {number}: {status}"
                self.stats.acknowledged += click == 0
        status, page, _ = await self.send(http, "page", "GET", f"/s/{self.slug}/done/")
        assert status == 200 and "completion-code" in page, f"done page: {status}"
        self.stats.finished += 1


def manage(env, *args) -> str:
    run = subprocess.run([sys.executable, "manage.py", *args], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=False)
    if run.returncode:
        raise SystemExit(f"manage.py {' '.join(args)} failed:\n{run.stdout}\n{run.stderr}")
    return run.stdout


def busy_jiffies() -> tuple[int, int]:
    """(busy, total) CPU jiffies of the whole machine since boot, all cores."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = fields[3] + fields[4]  # idle + iowait
    return sum(fields) - idle, sum(fields)


def tree_cpu_s(pids: list[int]) -> float:
    """CPU seconds (user + system) of these processes and all their descendants, living ones only."""
    parent, cpu = {}, {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(stat.parent.name)
        parent[pid], cpu[pid] = int(fields[1]), int(fields[11]) + int(fields[12])
    total, todo = 0, list(pids)
    while todo:
        pid = todo.pop()
        total += cpu.get(pid, 0)
        todo += [child for child, p in parent.items() if p == pid]
    return total / os.sysconf("SC_CLK_TCK")


def background_busy(seconds: float = 5.0) -> float:
    """The share of the machine's CPU (all cores) used by others while we do nothing."""
    b0, t0 = busy_jiffies()
    time.sleep(seconds)
    b1, t1 = busy_jiffies()
    return (b1 - b0) / max(1, t1 - t0)


@contextmanager
def study_site(database: str, sentences: int, front: str, *, workers: int, threads: int, max_inflight: int,
               clip_seconds: float):
    """A fresh site with open studies ``warm`` and ``load`` (trials only: no sound check); yields (base URL,
    env, the server side's pids: gunicorn, nginx, PostgreSQL; its temporary folder)."""
    from platform_helpers import manifest_for, write_bundle
    from platform_nginx import ACCEL_LOCATION, temporary_nginx
    from platform_pg import temporary_postgres

    with ExitStack() as stack:
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="loadtest-")))
        os.chmod(tmp, 0o755)  # nginx's worker reads the clips
        env = {**os.environ, "DATA_DIR": str(tmp / "site"), "SECRET_KEY": "load-test-only", "DEBUG": "0",
               "ALLOWED_HOSTS": "127.0.0.1"}
        env.pop("DATABASE_URL", None)
        if front == "nginx":
            env["CLIP_ACCEL_REDIRECT"] = ACCEL_LOCATION
        pids = []
        if database == "postgres":
            env["DATABASE_URL"] = stack.enter_context(temporary_postgres(port=free_port()))
            socket_dir = Path(parse_qs(urlsplit(env["DATABASE_URL"]).query)["host"][0])
            pids.append(int((socket_dir.parent / "data" / "postmaster.pid").read_text().split()[0]))
        bundle = write_bundle(tmp / "bundle.zip", manifest_for(sentences, prefix="load"), seconds=clip_seconds, size=256)
        manage(env, "migrate", "-v", "0")
        for slug in ("warm", "load"):  # "warm" takes the warm-up participants, away from the counts
            manage(env, "import_sentence_set", str(bundle), "--study", slug, "--open", "--no-sound-check")
        port = free_port()
        server = subprocess.Popen([sys.executable, "manage.py", "serve", "--bind", f"127.0.0.1:{port}",
                                   "--workers", str(workers), "--threads", str(threads)],
                                  cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
        stack.callback(lambda: (os.killpg(server.pid, signal.SIGTERM), server.wait(20)))
        wait_for_port(port)
        pids.append(server.pid)
        if front == "nginx":
            front_port = free_port()
            pids.append(stack.enter_context(temporary_nginx(port=front_port, app_port=port, max_inflight=max_inflight,
                                                            clips_dir=tmp / "site" / "media" / "clips")))
            port = front_port
        yield f"http://127.0.0.1:{port}", env, pids, tmp


def database_counts(env) -> dict:
    return json.loads(manage(env, "shell", "-v", "0", "-c", (
        "import json; from evaluation.study.models import Trial, Participant;"
        "from django.db.models import Count;"
        "answered = Trial.objects.filter(participant__study__slug='load').exclude(response='');"
        "per = list(answered.values('participant').annotate(n=Count('id')).values_list('n', flat=True));"
        "people = Participant.objects.filter(study__slug='load');"
        "print(json.dumps({'participants': people.count(),"
        " 'finished': people.filter(completed_at__isnull=False).count(), 'answered': answered.count(),"
        " 'trials': Trial.objects.filter(participant__study__slug='load').count(), 'per_participant': sorted(set(per))}))"))
        .strip().splitlines()[-1])


def percentiles_ms(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    values = sorted(values)
    at = lambda q: round(1000 * values[min(len(values) - 1, int(q * len(values)))], 1)
    return {"n": len(values), "p50": at(0.50), "p95": at(0.95), "p99": at(0.99), "max": round(1000 * values[-1], 1)}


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


async def backup_during_load(env: dict, stats: Stats, expected: int, out: Path, result: dict) -> None:
    """Once half the answers are in: the live count, `manage.py backup`, the live count again."""
    while stats.acknowledged < expected // 2:
        await asyncio.sleep(0.05)
    result["answered_before"] = await asyncio.to_thread(answered_now, env)
    t0 = time.perf_counter()
    result["stdout"] = (await asyncio.to_thread(manage, env, "backup", str(out), "-v", "0")).strip()
    result["seconds"] = round(time.perf_counter() - t0, 2)
    result["answered_after"] = await asyncio.to_thread(answered_now, env)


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
            "ok": same and in_copy == taken["answers"]
            and during["answered_before"] <= in_copy <= during["answered_after"]}


async def drive(base: str, slug: str, n: int, *, arrival_s: float, period_s: float, fetch_clip: bool, seed: int,
                backup=None) -> Stats:
    """``backup``: (env, expected answers, out folder, result dict) for a backup once half are in."""
    stats = Stats()
    loop = asyncio.get_running_loop()
    t0 = loop.time() + 0.5
    rng = random.Random(seed)
    people = [Participant(base, slug, stats, fetch_clip=fetch_clip, period_s=period_s,
                          rng=random.Random(rng.random())) for _ in range(n)]
    extra = [backup_during_load(backup[0], stats, *backup[1:])] if backup else []
    await asyncio.gather(*(p.run(t0 + i * arrival_s / n) for i, p in enumerate(people)), *extra)
    return stats


def run_once(mode: str, database: str, participants: int, args) -> dict:
    paced = mode == "paced"
    with study_site(database, args.sentences, args.front, workers=args.workers, threads=args.threads,
                    max_inflight=args.max_inflight, clip_seconds=args.clip_seconds) as (base, env, server_pids, tmp):
        # every worker past its first requests (imports, templates, connections) before anything is measured
        asyncio.run(drive(base, "warm", 4 * args.workers, arrival_s=0, period_s=0, fetch_clip=True, seed=0))
        others, loadavg = background_busy(), os.getloadavg()[0]
        b0, c0 = busy_jiffies()
        me0, server0, w0 = resource.getrusage(resource.RUSAGE_SELF), tree_cpu_s(server_pids), time.perf_counter()
        during: dict = {}
        backup = (env, participants * args.sentences * 3, tmp / "backup-during", during) if args.backup else None
        stats = asyncio.run(drive(base, "load", participants, arrival_s=args.arrival_s if paced else 0,
                                  period_s=args.period_s if paced else 0, fetch_clip=paced, seed=participants,
                                  backup=backup))
        wall = time.perf_counter() - w0
        me1, server1, (b1, c1) = resource.getrusage(resource.RUSAGE_SELF), tree_cpu_s(server_pids), busy_jiffies()
        backup_result = check_backups(tmp, env, during) if args.backup else None
        db = database_counts(env)
    client_cpu = (me1.ru_utime + me1.ru_stime) - (me0.ru_utime + me0.ru_stime)
    machine_cpu = (b1 - b0) / os.sysconf("SC_CLK_TCK")
    # requests the app answered (nginx answers the 503s itself): the CPU each cost is the figure that
    # other jobs on the machine do not change much, unlike the latencies
    answered = sum(len(v) for k, v in stats.latency.items() if k != "clip_full")
    trials = args.sentences * 3
    expected = {"participants": stats.consented, "answered": stats.acknowledged}
    nothing_lost = db["participants"] == stats.consented and db["answered"] == stats.acknowledged
    everyone_done = (not stats.errors and stats.finished == participants and db["finished"] == participants
                     and db["per_participant"] == [trials])
    return {
        "mode": mode, "database": database, "front": args.front, "participants": participants, "trials_each": trials,
        "seconds": round(wall, 1), "requests": stats.requests, "requests_per_s": round(stats.requests / wall, 1),
        **{kind: percentiles_ms(stats.latency[kind]) for kind in (*KINDS, "clip_full")},
        "answer_lag": percentiles_ms(stats.lag), "outcomes": dict(stats.outcomes),
        "gave_up": len(stats.errors), "errors": stats.errors[:5],
        "error_kinds": dict(collections.Counter(e.split(":")[0] + ": " + e.split(":")[1].split()[0] for e in stats.errors)),
        "cpu": {"cores": os.cpu_count(), "others_before_pct": round(100 * others, 1), "loadavg_before": loadavg,
                "machine_busy_pct": round(100 * (b1 - b0) / max(1, c1 - c0), 1),
                "client_pct_of_core": round(100 * client_cpu / wall, 1),
                "client_share_pct": round(100 * client_cpu / max(machine_cpu, 1e-9), 1),
                "server_share_pct": round(100 * (server1 - server0) / max(machine_cpu, 1e-9), 1),
                "server_cpu_ms_per_request": round(1000 * (server1 - server0) / max(1, answered), 2)},
        "db": db, "acknowledged": expected, "nothing_lost_or_duplicated": nothing_lost,
        "everyone_finished": everyone_done, "ok": nothing_lost and everyone_done,
        **({"backup": backup_result} if backup_result else {}),
    }


def summary(r: dict) -> str:
    lat = " ".join(f"{k} p50/p95/p99 {r[k].get('p50')}/{r[k].get('p95')}/{r[k].get('p99')} ms" for k in KINDS if r[k]["n"])
    shed = sum(v for k, v in r["outcomes"].items() if k.endswith(" 503"))
    return (f"{r['mode']} {r['database']} via {r['front']}: {r['participants']} participants x {r['trials_each']} trials "
            f"in {r['seconds']} s, {r['requests_per_s']} req/s; {lat}; 503s {shed}, other failures "
            f"{sum(r['outcomes'].values()) - shed}, gave up {r['gave_up']}; answers stored {r['db']['answered']} of "
            f"{r['acknowledged']['answered']} acknowledged; client {r['cpu']['client_pct_of_core']}% of a core "
            f"({r['cpu']['client_share_pct']}% of the CPU used), others {r['cpu']['others_before_pct']}% before "
            f"(load average {r['cpu']['loadavg_before']:.1f}); "
            f"{'OK' if r['ok'] else 'NOT OK' if not r['nothing_lost_or_duplicated'] else 'nothing lost, not all finished'}")


def markdown_tables(results: list[dict]) -> str:
    """The tables of docs/capacity.md from the JSON lines of --json."""
    cell = lambda d: f"{d.get('p50')} / {d.get('p95')} / {d.get('p99')}" if d.get("n") else "-"
    paced = [("| database | participants | page p50 / p95 / p99 ms | clip first byte | answer | 503 (retried) "
              "| gave up | answers stored / acknowledged | client CPU (% of a core; of all used) | app + nginx share "
              "| load avg before |"), "|---|---|---|---|---|---|---|---|---|---|---|"]
    closed = [("| database | clients | requests/s answered (all, with 503s) | page p50 / p95 ms | answer p50 / p95 ms "
               "| app + nginx share | load avg before |"), "|---|---|---|---|---|---|---|"]
    for r in results:
        shed = sum(v for k, v in r["outcomes"].items() if k.endswith(" 503"))
        if r["mode"] == "paced":
            paced.append(f"| {r['database']} | {r['participants']} x {r['trials_each']} | {cell(r['page'])} | "
                         f"{cell(r['clip'])} | {cell(r['answer'])} | {shed} | {r['gave_up']} | "
                         f"{r['db']['answered']} / {r['acknowledged']['answered']} | {r['cpu']['client_pct_of_core']}%; "
                         f"{r['cpu']['client_share_pct']}% | {r['cpu']['server_share_pct']}% | {r['cpu']['loadavg_before']:.1f} |")
        else:
            served = (sum(r[k]["n"] for k in KINDS) + r["db"]["participants"]) / r["seconds"]  # + the consents
            closed.append(f"| {r['database']} | {r['participants']} | {served:.1f} ({r['requests_per_s']}) | "
                          f"{r['page'].get('p50')} / {r['page'].get('p95')} | {r['answer'].get('p50')} / "
                          f"{r['answer'].get('p95')} | {r['cpu']['server_share_pct']}% | {r['cpu']['loadavg_before']:.1f} |")
    return "\n".join(paced) + "\n\n" + "\n".join(closed)


def main() -> int:
    from platform_nginx import nginx_binary

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", nargs="?", default="closed", choices=["paced", "closed", "report"],
                    help="report: print the Markdown tables of the results in --json")
    ap.add_argument("--participants", type=int, nargs="+", default=[200])
    ap.add_argument("--sentences", type=int, default=10, help="sentences x 3 conditions = trials each (default 30)")
    ap.add_argument("--database", nargs="+", default=["sqlite", "postgres"], choices=["sqlite", "postgres"])
    ap.add_argument("--front", choices=["nginx", "gunicorn"], default="nginx" if nginx_binary() else "gunicorn")
    ap.add_argument("--workers", type=int, default=3)
    ap.add_argument("--threads", type=int, default=8)
    ap.add_argument("--max-inflight", type=int, help="requests nginx lets into the app at once "
                    "(default workers x threads: beyond that a request would only queue)")
    ap.add_argument("--arrival-s", type=float, default=60.0, help="paced: participants arrive over this time")
    ap.add_argument("--period-s", type=float, default=4.0, help="paced: seconds between one participant's answers")
    ap.add_argument("--clip-seconds", type=float, default=3.0)
    ap.add_argument("--backup", action="store_true", help="take a backup under load, restore it and compare")
    ap.add_argument("--json", type=Path, help="append each result as one JSON line to this file")
    args = ap.parse_args()
    if args.mode == "report":
        print(markdown_tables([json.loads(line) for line in args.json.read_text().splitlines() if line.strip()]))
        return 0
    args.max_inflight = args.max_inflight or args.workers * args.threads
    signal.signal(signal.SIGTERM, lambda *_: sys.exit("stopped"))  # so that the servers are stopped too
    ok = True
    for database in args.database:
        for n in args.participants:
            result = run_once(args.mode, database, n, args)
            ok &= result["nothing_lost_or_duplicated"] and result.get("backup", {}).get("ok", True)
            print(json.dumps(result), flush=True)
            print(summary(result), flush=True)
            if args.backup:
                b = result["backup"]
                print(f"{database}: backup under load in {b['seconds']} s: answers live before {b['answered_before']}, "
                      f"counted live at the copy {b['answers_in_backup_json']}, in the restored copy "
                      f"{b['answered_in_copy']}, live after {b['answered_after']}; restored rows equal backup.json's "
                      f"{b['rows_in_backup_json']}; after the run, restored responses.csv ({b['responses_csv_rows']} "
                      f"rows) {'identical' if b['restored_responses_csv_identical'] else 'DIFFERENT'}", flush=True)
            if args.json:
                with args.json.open("a") as f:
                    f.write(json.dumps(result) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
