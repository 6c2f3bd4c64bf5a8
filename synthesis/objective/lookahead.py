"""``python -m synthesis experiment lookahead CORPUS --lookahead-ms 0,40,80,120,160,198``: what a shorter
look-ahead costs.

One SW-DNN per look-ahead (``train swdnn --lookahead-ms``: the audio window moved into the past, and
below a centred visual window's floor the visual window a frame ahead of its frame; the same windows'
lengths, so the same context), all at the same budget (default 5 epochs at lr 0.1, as Table 1's cells),
each scored on the test split's speech frames as Table 2 scores a model: MSE and correlation in raw AAM
units, and ``lmd_px`` / ``lmd_mouth`` over the recording. A requested look-ahead below what any frame
needs (the sound must reach half a frame past it, plus half an analysis window) is trained at that floor,
and the table gives both. ``--model NAME=MODEL`` adds reference rows (the frame-wise DNN, the HMMI) scored
the same way, drawn as lines in the figure. Cells are resumable as in the other experiments
(``results.csv``); ``lookahead.csv`` and ``lookahead.png`` are the table and the figure.
"""
from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from swdnn.network import SWDNNConfig, predict
from swdnn.stream import lookahead_ms, shifts_for, shortest_lookahead_ms
from swdnn.train import TrainConfig, default_device, fit

from synthesis.corpus import Corpus
from synthesis.objective.evaluate import Sentence, split_sentences, table2
from synthesis.objective.experiments import ExperimentError, _first_mfccs, _load, _settings, run_cells

DEFAULT_LOOKAHEADS = (0, 40, 80, 120, 160, 198)


def scores(sentences: list[Sentence], name: str, aam, names: list[str]) -> dict:
    """Table 2's measures (:func:`~synthesis.objective.evaluate.table2`) of the predictions ``s.preds[name]``."""
    r = table2(sentences, [name], aam, names)[0]
    return {"test_mse": round(r["mse"], 2), "test_mse_se": round(r["mse_se"], 2), "test_cc": round(r["cc"], 4),
            "lmd_px": round(r["lmd_px"], 4), "lmd_mouth": round(r["lmd_mouth"], 5)}


def experiment_lookahead(corpus: Corpus, out: Path, *, lookaheads=DEFAULT_LOOKAHEADS, epochs: int = 5,
                         lr: float = 0.1, seed: int = 0, base: SWDNNConfig = SWDNNConfig(),
                         references: dict | None = None, device: str | None = None) -> list[dict]:
    """Train and score one SW-DNN per look-ahead (see the module); returns the table's rows."""
    from synthesis.features.aam import AAM
    from synthesis.features.extract import corpus_frontend
    from synthesis.models.swdnn import corpus_recordings

    train, val = _load(corpus)
    base = replace(base, fps=corpus.fps, visual_dims=train[0].visual.shape[1])
    analysis_ms = corpus_frontend(corpus).frame_ms / 2
    floor = shortest_lookahead_ms(visual_window=base.visual_window, fps=corpus.fps,
                                  visual_shift=(base.visual_window - 1) // 2) + analysis_ms
    aam, names = AAM.load(corpus.aam_path), list(corpus.meta["landmark_names"])
    sentences = split_sentences(corpus)
    test = {r_utt: rec for r_utt, rec in zip(corpus.ids("test"), corpus_recordings(corpus, "test", n_mfcc=base.n_mfcc))}
    tcfg = TrainConfig(epochs=epochs, lr=lr, seed=seed)

    def train_cell(cell: dict, ckpt: Path, progress) -> dict:
        target = max(float(cell["lookahead_ms"]), floor)
        shift, vshift = shifts_for(target, audio_window=base.audio_window, visual_window=base.visual_window,
                                   fps=corpus.fps, analysis_ms=analysis_ms)
        cfg = replace(base, audio_shift=shift, visual_shift=vshift)
        n = cfg.n_mfcc
        r = fit(cfg, _first_mfccs(train, n), _first_mfccs(val, n), tcfg, device=device or default_device(),
                checkpoint=ckpt, progress=progress)
        name = f"look-ahead {cell['lookahead_ms']}"
        net = r.net.cpu().eval()
        for s in sentences:
            rec = test[s.utt]
            s.preds[name] = predict(net, r.normaliser, rec.mfcc[:, :n], rec.n_frames).astype(np.float64)
        true = lookahead_ms(audio_window=cfg.audio_window, visual_window=cfg.visual_window, fps=cfg.fps,
                            audio_shift=shift, visual_shift=vshift) + analysis_ms
        return {"true_lookahead_ms": round(true, 1), "audio_shift": shift, "visual_shift": vshift,
                "val_mse": round(r.best_val_mse, 6), "best_epoch": r.best_epoch, **scores(sentences, name, aam, names)}

    settings = _settings("lookahead", corpus, epochs, seed, base, lr=lr)
    cells = [{"lookahead_ms": int(v) if float(v).is_integer() else float(v)} for v in lookaheads]
    rows = run_cells(out, settings, cells, train_cell, desc="look-ahead cells")
    refs = []
    for name, model in (references or {}).items():
        for s in sentences:
            audio, rate = corpus.audio(s.utt)
            s.preds[name] = np.asarray(model.predict(audio, rate), np.float64)
        refs.append({"model": name, "true_lookahead_ms": round(getattr(model, "lookahead_ms", float("nan")), 1),
                     **scores(sentences, name, aam, names)})
    table = pd.DataFrame([{"model": "SW-DNN", **r} for r in rows] + refs)
    table.to_csv(out / "lookahead.csv", index=False, lineterminator="\r\n")
    _plot(rows, refs, out / "lookahead.png", title=f"{corpus.name}: the SW-DNN against its look-ahead "
                                                   f"({epochs} epochs per model, lr {lr:g})")
    return table.to_dict("records")


def _plot(rows: list[dict], refs: list[dict], path: Path, *, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=120)
    x = [r["true_lookahead_ms"] for r in rows]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"][1:]
    for ax, (col, label) in zip(axes, (("test_mse", "test MSE (raw AAM units)"), ("test_cc", "test correlation"),
                                       ("lmd_px", "lmd_px (px)"))):
        ax.plot(x, [r[col] for r in rows], "o-", color="tab:blue", label="SW-DNN")
        for ref, c in zip(refs, colours):
            ax.axhline(ref[col], color=c, ls="--", lw=1.2, label=ref["model"])
        ax.set_xlabel("look-ahead (ms of sound after a frame's time)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def cmd_lookahead(args) -> int:
    from synthesis.models import load_models_for, parse_named_models

    if args.epochs < 1:
        raise ExperimentError(f"--epochs {args.epochs} must be at least 1")
    try:
        lookaheads = [float(v) for v in args.lookahead_ms.split(",") if v.strip()]
    except ValueError:
        raise ExperimentError(f"--lookahead-ms {args.lookahead_ms!r}: expected numbers, e.g. 0,40,80,120,160,198") from None
    if not lookaheads or min(lookaheads) < 0:
        raise ExperimentError(f"--lookahead-ms {args.lookahead_ms!r}: expected look-aheads of 0 ms or more")
    corpus = Corpus(args.corpus)
    out = Path(args.out) if args.out else corpus.root / "experiments" / "lookahead"
    refs = load_models_for(corpus.aam_path, parse_named_models(args.model or []), taken=("SW-DNN",))
    rows = experiment_lookahead(corpus, out, lookaheads=lookaheads, epochs=args.epochs, lr=args.lr, seed=args.seed,
                                references=refs)
    print(f"{'model':>16} {'asked':>6} {'look-ahead':>10} {'test MSE':>10} {'r':>6} {'lmd_px':>7} {'lmd_mouth':>9}")
    for r in rows:
        asked = r.get("lookahead_ms", float("nan"))
        print(f"{r['model']:>16} {asked:6.0f} {r['true_lookahead_ms']:8.1f} ms {r['test_mse']:10.1f} "
              f"{r['test_cc']:6.3f} {r['lmd_px']:7.3f} {r['lmd_mouth']:9.4f}")
    print(f"{out / 'lookahead.csv'}, {out / 'lookahead.png'}; live, the page adds its own share on top (docs/live.md)",
          file=sys.stderr)
    return 0
