"""Make docs/figure2.png the way the site makes it, from a study with *simulated* participants.

A temporary site imports a generated bundle (12 sentences x GT, SW-DNN, HMMI), 30 simulated
participants answer every trial through the same services as the web pages, each judging a clip real
with a fixed probability per condition (GT 0.75, SW-DNN 0.6, HMMI 0.35, roughly the paper's pattern),
and ``manage.py export_results`` writes the files. It shows what the export looks like; it is not a
result of the project (the real study's figure comes from its own participants).

    .venv/bin/python tests/platform_figure2_demo.py work/figure2 && cp work/figure2/figure2.png docs/
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REALISM = {"GT": 0.75, "SW-DNN": 0.6, "HMMI": 0.35}

SIMULATE = f"""
import random
from evaluation.study import services
from evaluation.study.models import Study
study = services.study_update(Study.objects.get(slug="figure2"), title="Figure 2 (simulated participants)")
rng = random.Random(2016)
realism = {REALISM!r}
for _ in range(30):
    p = services.participant_start(study=study)
    for t in p.trials.select_related("clip").order_by("index"):
        response = "real" if rng.random() < realism[t.clip.condition] else "synthesised"
        services.trial_answer(participant=p, index=t.index, response=response,
                              reaction_time_ms=rng.randint(300, 1500), played_to_end=True)
"""


def main(out: str) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from platform_helpers import manifest_for, write_bundle

    with tempfile.TemporaryDirectory(prefix="figure2-") as tmp:
        env = {**os.environ, "DATA_DIR": tmp, "SECRET_KEY": "figure-only"}
        env.pop("DATABASE_URL", None)
        bundle = write_bundle(Path(tmp) / "bundle.zip", manifest_for(12, prefix="harvard"))

        def manage(*args):
            subprocess.run([sys.executable, "manage.py", *args], cwd=ROOT, env=env, check=True)

        manage("migrate", "-v", "0")
        manage("import_sentence_set", str(bundle), "--study", "figure2", "--open")
        manage("shell", "-v", "0", "-c", SIMULATE)
        manage("export_results", "figure2", "--out", out)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
