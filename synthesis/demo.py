"""``make demo``: the whole pipeline on the demo talker, from nothing to a serving study.

Each step is one of the project's own commands and is skipped when its output is already there and
newer than its inputs, so a second ``make demo`` goes straight to serving. Steps that are interrupted
resume (the corpus build, feature extraction and training are resumable themselves).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

DEMO_SENTENCES = 150  # enough for a test split of 20 (the paper's subjective-test size) at 100/720
DEMO_SWDNN_EPOCHS = 40  # the paper's 200 are capped for the default demo; FULL=1 uses 200
# The paper's learning rate (1e-4, the `train swdnn` default) leaves a 150-sentence corpus's network at
# the training mean after 40 epochs (validation MSE 1.00, z-scored). On the 720-sentence corpus 0.1
# reaches in 4 epochs the validation MSE that 1e-2 reaches in 19, and stays stable (docs/results.md).
DEMO_SWDNN_LR = 0.1
STUDY_SLUG = "demo"
EXPERIMENTER = "experimenter"


def _newer(target: Path, *sources: Path) -> bool:
    """True if ``target`` exists and is newer than every existing source."""
    if not target.exists():
        return False
    t = target.stat().st_mtime
    return all(not s.exists() or s.stat().st_mtime <= t for s in sources)


def _run(step: str, argv: list[str], log: list[tuple[str, float]]) -> None:
    print(f"\n=== {step}: {' '.join(argv)}", flush=True)
    t0 = time.time()
    subprocess.run(argv, check=True)
    log.append((step, time.time() - t0))


def _skip(step: str, why: str, log: list[tuple[str, float]]) -> None:
    print(f"=== {step}: up to date ({why})", flush=True)
    log.append((step + " (skipped)", 0.0))


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def cmd_demo(args) -> int:
    py = sys.executable
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    name = "harvard720" if args.full else f"demo{DEMO_SENTENCES}"
    corpus = work / name
    models = work / f"{name}-models"
    swdnn, hmmi = models / "swdnn.pt", models / "hmmi.pt"
    report = work / f"{name}-evaluation"
    bundle = work / f"{name}-study.zip"
    log: list[tuple[str, float]] = []
    t0 = time.time()

    build = [py, "-m", "synthesis", "corpus", "build", str(corpus)]
    if not args.full:
        build += ["--sentences", str(DEMO_SENTENCES)]
    _run("corpus", build, log)  # resumes; finished utterances are not redone
    _run("features", [py, "-m", "synthesis", "features", str(corpus)], log)  # resumes likewise
    aam = corpus / "aam.npz"

    epochs = 200 if args.full else DEMO_SWDNN_EPOCHS
    if _newer(swdnn, aam):
        _skip("train SW-DNN", str(swdnn), log)
    else:
        _run("train SW-DNN", [py, "-m", "synthesis", "train", "swdnn", str(corpus), "--out", str(swdnn),
                              "--epochs", str(epochs), "--lr", str(DEMO_SWDNN_LR)], log)
    if _newer(hmmi, aam):
        _skip("train HMMI", str(hmmi), log)
    else:
        _run("train HMMI", [py, "-m", "synthesis", "train", "hmmi", str(corpus), "--out", str(hmmi)], log)

    if _newer(report / "report.md", swdnn, hmmi, aam):
        _skip("evaluate", str(report / "report.md"), log)
    else:
        _run("evaluate", [py, "-m", "synthesis", "evaluate", str(corpus), "--model", f"SW-DNN={swdnn}",
                          "--model", f"HMMI={hmmi}", "--out", str(report)], log)
    if _newer(bundle, swdnn, hmmi, aam):
        _skip("bundle", str(bundle), log)
    else:
        _run("bundle", [py, "-m", "synthesis", "bundle", str(corpus), "--model", f"SW-DNN={swdnn}",
                        "--model", f"HMMI={hmmi}", "--sentences", "20", "--out", str(bundle), "--force"], log)

    manage = [py, "manage.py"]
    _run("database", manage + ["migrate", "--no-input", "-v", "0"], log)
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

    print("\n=== steps (seconds)")
    for step, seconds in log:
        print(f"  {step:<32} {seconds:8.1f}")
    print(f"  {'total to a serving site':<32} {time.time() - t0:8.1f}")
    host = os.environ.get("DEMO_BIND", "127.0.0.1:8000")
    print(f"\nParticipants: http://{host}/s/{STUDY_SLUG}/\nDashboard:    http://{host}/dashboard/ "
          f"(user '{EXPERIMENTER}')\nReport:       {report / 'report.html'}\n", flush=True)
    if args.no_serve:
        return 0
    os.execv(py, manage + ["serve", "--bind", host])
    return 0
