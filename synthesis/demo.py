"""``make demo``: the whole pipeline on the demo talker, from nothing to a serving study.

Each step is one of the project's own commands and is skipped when its output is already there and
newer than its inputs, so a second ``make demo`` goes straight to serving. Steps that are interrupted
resume (the corpus build, feature extraction and training are resumable themselves). Steps that do not
need each other's output run side by side: the database with the corpus build, the HMMI's training with
the SW-DNN's, the evaluation with the bundle. Each step's wall time and CPU time (its processes', all
threads) are printed at the end, with the load average, so that a run on a busy machine can be read.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

# 90 sentences: a test split of 12 (100/720 of the corpus, as the paper's). The synthesiser needs 8 to 11
# CPU s a sentence, so the corpus takes 6 to 8 of the 15 minutes a fresh clone has to reach a serving
# study on two idle cores (docs/performance.md); FULL=1 builds all 720 Harvard sentences.
DEMO_SENTENCES = 90
DEMO_SWDNN_EPOCHS = 40  # the paper's 200 are capped for the default demo; FULL=1 uses 200
DEMO_SWDNN_PATIENCE = 5  # the default demo stops after 5 epochs without a better validation MSE
# The paper's learning rate (1e-4, the `train swdnn` default) leaves a 150-sentence corpus's network at
# the training mean after 40 epochs (validation MSE 1.00, z-scored). On the 720-sentence corpus 0.1
# reaches in 4 epochs the validation MSE that 1e-2 reaches in 19, and stays stable (docs/results.md).
DEMO_SWDNN_LR = 0.1
# The any-voice SW-DNN (`train swdnn --any-voice`, with its training talker's network) for the live page; FULL=1:
# 200. At 15 epochs its network for any voice follows GRID's voice as at 20 (r 0.561 and 0.560 on 99 clips).
DEMO_ANY_VOICE_EPOCHS = 15
STUDY_SLUG = "demo"
EXPERIMENTER = "experimenter"


def _newer(target: Path, *sources: Path) -> bool:
    """True if ``target`` exists and is newer than every existing source."""
    if not target.exists():
        return False
    t = target.stat().st_mtime
    return all(not s.exists() or s.stat().st_mtime <= t for s in sources)


@dataclass
class _Step:
    name: str
    process: subprocess.Popen
    started: float
    log_path: Path | None
    wall: float | None = None  # seconds, set when it has ended
    cpu: float = 0.0  # CPU seconds of its processes and their children (wait4)


_RUNNING: dict[int, _Step] = {}  # pid -> a started step not yet reaped


def _start(step: str, argv: list[str], *, log_path: Path | None = None, env: dict | None = None) -> _Step:
    """Start one of the project's commands; with ``log_path`` its output goes there (a step run beside
    another, whose progress bars would tangle)."""
    print(f"\n=== {step}: {' '.join(argv)}" + (f"  (output in {log_path})" if log_path else ""), flush=True)
    out = open(log_path, "w") if log_path else None
    try:
        process = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT if out else None,
                                   env={**os.environ, **(env or {})})
    finally:
        if out:
            out.close()
    _RUNNING[process.pid] = _Step(step, process, time.time(), log_path)
    return _RUNNING[process.pid]


def _wait(*steps: _Step, log: list[tuple[str, float, float]]) -> None:
    """Wait for every step, reaping whichever of the started ones ends first so that each one's wall time
    is its own; record wall and CPU seconds; then raise for the first that failed."""
    while any(s.wall is None for s in steps):
        pid, status, usage = os.wait4(-1, 0)
        s = _RUNNING.pop(pid, None)
        if s is None:
            continue
        s.wall, s.cpu = time.time() - s.started, usage.ru_utime + usage.ru_stime
        s.process.returncode = os.waitstatus_to_exitcode(status)
        if s.log_path:
            tail = s.log_path.read_text(errors="replace").strip().splitlines()[-1:]
            print(f"=== {s.name} done: {tail[0] if tail else ''}", flush=True)
    log.extend((s.name, s.wall, s.cpu) for s in steps)
    failed = [s for s in steps if s.process.returncode]
    if failed:
        s = failed[0]
        where = f"; its output is in {s.log_path}" if s.log_path else ""
        raise subprocess.CalledProcessError(s.process.returncode, s.process.args, output=where)


def _run(step: str, argv: list[str], log: list) -> None:
    _wait(_start(step, argv), log=log)


def _skip(step: str, why: str, log: list) -> None:
    print(f"=== {step}: up to date ({why})", flush=True)
    log.append((step + " (skipped)", 0.0, 0.0))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def live_command(corpus: Path, any_voice: Path, paper: Path) -> str:
    """The live page with the any-voice model as its default and the paper's SW-DNN as the other choice."""
    script = Path(sys.executable).with_name("synthesis")  # the environment's console script
    command = str(script) if script.is_file() else f"{sys.executable} -m synthesis"
    return f"{command} live {corpus} {any_voice} --model paper={paper}"


def cmd_demo(args) -> int:
    py = sys.executable
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    name = "harvard720" if args.full else f"demo{DEMO_SENTENCES}"
    corpus = work / name
    models = work / f"{name}-models"
    swdnn, hmmi, any_voice = models / "swdnn.pt", models / "hmmi.pt", models / "any-voice.pt"
    report = work / f"{name}-evaluation"
    bundle = work / f"{name}-study.zip"
    log: list[tuple[str, float, float]] = []
    t0, load0 = time.time(), os.getloadavg()

    manage = [py, "manage.py"]
    database = _start("database", manage + ["migrate", "--no-input", "-v", "0"])  # needs nothing of the rest
    build = [py, "-m", "synthesis", "corpus", "build", str(corpus)]
    if not args.full:
        build += ["--sentences", str(DEMO_SENTENCES)]
    _run("corpus", build, log)  # resumes; finished utterances are not redone
    _run("features", [py, "-m", "synthesis", "features", str(corpus)], log)  # resumes likewise
    aam = corpus / "aam.npz"

    # The two models train side by side: the SW-DNN's small batches leave a core idle part of the time,
    # and the HMMI (one thread) takes it.
    training = []
    if _newer(swdnn, aam):
        _skip("train SW-DNN", str(swdnn), log)
    else:
        train = [py, "-m", "synthesis", "train", "swdnn", str(corpus), "--out", str(swdnn), "--lr", str(DEMO_SWDNN_LR)]
        train += ["--epochs", "200"] if args.full else ["--epochs", str(DEMO_SWDNN_EPOCHS),
                                                        "--patience", str(DEMO_SWDNN_PATIENCE)]
        training.append(_start("train SW-DNN", train))
    if _newer(hmmi, aam):
        _skip("train HMMI", str(hmmi), log)
    else:
        models.mkdir(parents=True, exist_ok=True)
        training.append(_start("train HMMI", [py, "-m", "synthesis", "train", "hmmi", str(corpus), "--out", str(hmmi)],
                               log_path=models / "hmmi-train.log", env={"OMP_NUM_THREADS": "1"}))
    _wait(*training, log=log)

    finishing = []
    if _newer(report / "report.md", swdnn, hmmi, aam):
        _skip("evaluate", str(report / "report.md"), log)
    else:
        finishing.append(_start("evaluate", [py, "-m", "synthesis", "evaluate", str(corpus), "--model",
                                             f"SW-DNN={swdnn}", "--model", f"HMMI={hmmi}", "--out", str(report)],
                                log_path=work / f"{name}-evaluate.log"))
    if _newer(bundle, swdnn, hmmi, aam):
        _skip("bundle", str(bundle), log)
    else:
        finishing.append(_start("bundle", [py, "-m", "synthesis", "bundle", str(corpus), "--model", f"SW-DNN={swdnn}",
                                           "--model", f"HMMI={hmmi}", "--sentences", "20", "--out", str(bundle),
                                           "--force"]))
    # the live page's model for any voice (docs/swdnn.md): not in the study, so it trains beside the above
    if _newer(any_voice, aam):
        _skip("train any-voice SW-DNN", str(any_voice), log)
    else:
        train = [py, "-m", "synthesis", "train", "swdnn", str(corpus), "--any-voice", "--out", str(any_voice),
                 "--lr", str(DEMO_SWDNN_LR)]
        train += ["--epochs", "200"] if args.full else ["--epochs", str(DEMO_ANY_VOICE_EPOCHS),
                                                        "--patience", str(DEMO_SWDNN_PATIENCE)]
        finishing.append(_start("train any-voice SW-DNN", train, log_path=models / "any-voice-train.log"))
    _wait(*finishing, log=log)
    _wait(database, log=log)

    stamp = work / f"{name}-imported.json"
    digest = _sha256(bundle)
    if stamp.exists() and json.loads(stamp.read_text()).get("bundle_sha256") == digest:
        _skip("import study", f"{bundle} already imported into study '{STUDY_SLUG}'", log)
    else:
        # a changed bundle replaces the study's earlier set (refused once participants have answered)
        replace = ["--replace"] if stamp.exists() else []
        _run("import study", manage + ["import_sentence_set", str(bundle), "--study", STUDY_SLUG, "--open",
                                       *replace], log)
        stamp.write_text(json.dumps({"bundle_sha256": digest, "study": STUDY_SLUG}))
    account_stamp = work / "experimenter-created"
    if account_stamp.exists() and not os.environ.get("EXPERIMENTER_PASSWORD"):
        _skip("experimenter account", f"'{EXPERIMENTER}' exists; set EXPERIMENTER_PASSWORD to reset it", log)
    else:
        _run("experimenter account", manage + ["create_experimenter", EXPERIMENTER], log)
        account_stamp.touch()

    print("\n=== steps (seconds; side-by-side steps overlap in wall time; CPU is all the step's threads)")
    print(f"  {'step':<32} {'wall':>8} {'CPU':>8}")
    for step, wall, cpu in log:
        print(f"  {step:<32} {wall:8.1f} {cpu:8.1f}")
    print(f"  {'total to a serving site':<32} {time.time() - t0:8.1f} {sum(c for _, _, c in log):8.1f}")
    print(f"  load average (1, 5, 15 min) at the start {', '.join(f'{x:.1f}' for x in load0)}; at the end "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs")
    host = os.environ.get("DEMO_BIND", "127.0.0.1:8000")
    print(f"\nParticipants: http://{host}/s/{STUDY_SLUG}/\nDashboard:    http://{host}/dashboard/ "
          f"(user '{EXPERIMENTER}')\nReport:       {report / 'report.html'}\n", flush=True)
    print(f"The face live, for your own voice (any voice; the paper's model knows only the demo talker's):\n"
          f"  {live_command(corpus, any_voice, swdnn)}\n", flush=True)
    if args.no_serve:
        return 0
    os.execv(py, manage + ["serve", "--bind", host])
    return 0
