"""The study's results as files: responses.csv, the aggregates, the tests, and the Figure 2 chart.

``results_files(study)`` returns them as bytes (the dashboard serves them); ``export_results`` writes
them into a folder, each file atomically.
"""
from __future__ import annotations

import csv
import io
import os
import tempfile
from pathlib import Path

from . import stats
from .models import Study
from .selectors import response_rows, study_sentences

RESULT_FILES = ("responses.csv", "per_sentence.csv", "per_condition.csv", "pairwise.csv",
                "per_participant.csv", "figure2.png", "figure2.svg")
RESPONSE_COLUMNS = ["participant", "trial_index", "sentence", "condition", "response", "real",
                    "reaction_time_ms", "played_to_end", "familiarisation", "answered_at"]


def _csv(header: list[str], rows) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue().encode("utf-8")


def _f(x: float) -> str:
    return f"{x:.6f}"


def results_files(study: Study) -> dict[str, bytes]:
    rows = response_rows(study)
    analysed = [stats.Response(r.participant, r.sentence, r.condition, r.real) for r in rows if not r.familiarisation]
    conditions, real = study.conditions(), study.real_condition()
    sentences = study_sentences(study)
    by_sentence = stats.per_sentence(analysed)
    by_condition = stats.per_condition(analysed)
    empty = stats.rate([])
    files = {
        "responses.csv": _csv(RESPONSE_COLUMNS, (
            [r.participant, r.trial_index, r.sentence, r.condition, r.response, r.real,
             "" if r.reaction_time_ms is None else r.reaction_time_ms, int(r.played_to_end),
             int(r.familiarisation), r.answered_at] for r in rows)),
        "per_sentence.csv": _csv(["sentence", "condition", "n", "real", "mean_real", "ci95_low", "ci95_high"], (
            [s, c, x.n, x.k, _f(x.mean) if x.n else "", _f(x.low), _f(x.high)]
            for s in sentences for c in conditions for x in [by_sentence.get((s, c), empty)])),
        "per_condition.csv": _csv(["condition", "n", "real", "mean_real", "ci95_low", "ci95_high"], (
            [c, x.n, x.k, _f(x.mean) if x.n else "", _f(x.low), _f(x.high)]
            for c in conditions for x in [by_condition.get(c, empty)])),
        "pairwise.csv": _csv(["condition_a", "condition_b", "test", "statistic", "p", "p_holm", "n"], (
            [t.a, t.b, t.test, _f(t.statistic), _f(t.p), _f(t.p_holm), t.n]
            for t in stats.pairwise(analysed, conditions))),
        "per_participant.csv": _csv(["participant", "synthetic_condition", "hit_rate", "false_alarm_rate",
                                     "d_prime", "criterion"], (
            [d.participant, d.synthetic, _f(d.hit_rate), _f(d.false_alarm_rate), _f(d.d_prime), _f(d.criterion)]
            for d in stats.detection(analysed, real_condition=real, conditions=conditions))),
    }
    files["figure2.png"], files["figure2.svg"] = figure2(study.title, sentences, conditions, by_sentence)
    return files


def figure2(title: str, sentences: list[str], conditions: list[str],
            by_sentence: dict[tuple[str, str], stats.Rate]) -> tuple[bytes, bytes]:
    """Bars per sentence for each condition with 95% Wilson intervals, like the paper's Figure 2."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    colours = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c"]
    width = 0.8 / max(1, len(conditions))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(sentences) * len(conditions) / 3 + 2), 3.6), dpi=150)
    x = np.arange(len(sentences))
    for j, condition in enumerate(conditions):
        rates = [by_sentence.get((s, condition)) for s in sentences]
        means = np.array([r.mean if r and r.n else 0.0 for r in rates])
        low = np.array([r.mean - r.low if r and r.n else 0.0 for r in rates])
        high = np.array([r.high - r.mean if r and r.n else 0.0 for r in rates])
        ax.bar(x + (j - (len(conditions) - 1) / 2) * width, means, width, label=condition,
               color=colours[j % len(colours)], yerr=[low, high], capsize=1.5,
               error_kw={"elinewidth": 0.6, "ecolor": "#333333"})
    longest = max((len(s) for s in sentences), default=0)
    rotation = 90 if len(sentences) > 16 else 35 if len(sentences) * longest > 60 else 0
    ax.set_xticks(x, sentences, rotation=rotation, ha="right" if rotation == 35 else "center",
                  rotation_mode="anchor" if rotation == 35 else "default", fontsize=7)
    ax.set_xlim(-0.6, len(sentences) - 0.4)
    ax.set_ylim(0, 1.15)  # headroom for the legend
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("judged real (mean, 95% CI)")
    ax.set_xlabel("sentence")
    ax.set_title(title, fontsize=9)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(ncols=len(conditions), fontsize=8, frameon=False, loc="upper center")
    fig.tight_layout()
    out = []
    for fmt in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, metadata={"Software": None} if fmt == "png" else {"Date": None})
        out.append(buf.getvalue())
    plt.close(fig)
    return out[0], out[1]


def export_results(study: Study, out_dir: str | Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in results_files(study).items():
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=out_dir)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, out_dir / name)
        written.append(out_dir / name)
    return written
