"""The paper's model-selection experiments (section 3.4): the window grid (Table 1), the number of MFCCs
(Figure 1) and the randomised hyper-parameter search.

Each experiment trains one SW-DNN per cell for ``--epochs`` epochs (default 20, the paper's selection
budget) on the corpus's training split and scores the best epoch's validation MSE (overlap-averaged
predictions over the speech frames) twice: in z-scored AAM units (``val_mse``, every parameter weighs
the same; the epoch is chosen on it) and in raw AAM units (``val_mse_raw``, the units of Table 2, where
the high-variance parameters dominate). A cell's result is appended to
``results.csv`` as soon as it finishes, and a cell in progress checkpoints every epoch, so an interrupted
experiment resumes where it stopped. ``settings.json`` records the experiment's settings; a folder
holding results of other settings is refused. ``--workers N`` trains N cells at once, each in its own
process at one torch thread.

Unless an experiment varies them, cells use the defaults of ``train swdnn``: 3 x 2000 ReLU units,
dropout 0.5, SGD with Nesterov momentum 0.9 at learning rate 1e-4, batch 128, 25 MFCCs, windows of 32
MFCC frames (340 ms) and 3 video frames (100 ms).
"""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from swdnn.network import SWDNNConfig, predict
from swdnn.train import TrainConfig, TrainError, default_device, fit, normaliser_for
from swdnn.windows import Recording, audio_window_ms, visual_window_ms

from synthesis.corpus import Corpus, CorpusError
from synthesis.models.swdnn import EpochBar, corpus_recordings

AUDIO_WINDOWS = (8, 16, 24, 32, 40)  # MFCC frames: 100 to 420 ms
VISUAL_WINDOWS = (1, 3, 5, 7, 9)  # video frames: 33 to 300 ms at 30 fps
N_MFCCS = (13, 20, 25, 30, 35, 40)
SEARCH_SPACE = {"layers": (1, 7), "hidden": (100, 4000), "dropout": (0.0, 0.9), "lr": (1e-5, 1e-2)}


UNITS = (("val_mse", "z-scored", ".4f"), ("val_mse_raw", "raw AAM units", ".0f"))  # column, name, format


class ExperimentError(ValueError):
    """An experiment folder or setting that cannot be used; the message names it and says why."""


# ------------------------------------------------------------------------------------- cell by cell
def _load(corpus: Corpus, n_mfcc: int = 40) -> tuple[list[Recording], list[Recording]]:
    train = corpus_recordings(corpus, "train", n_mfcc=n_mfcc)
    val = corpus_recordings(corpus, "val", n_mfcc=n_mfcc)
    if not train or not val:
        raise CorpusError(f"{corpus.root}: experiments need a training and a validation split "
                          f"(have {len(train)} and {len(val)} utterances)")
    return train, val


def mean_baseline(train: list[Recording], val: list[Recording]) -> tuple[float, float]:
    """Validation MSE of always predicting the training mean, over the speech frames: (z-scored, raw)."""
    norm = normaliser_for(train)
    speech = np.concatenate([r.visual[r.speech_rows] for r in val])
    z = norm.visual_z(speech).astype(np.float64)
    raw = speech.astype(np.float64) - norm.visual_mean
    return float(np.mean(np.square(z))), float(np.mean(np.square(raw)))


def raw_validation_mse(net, norm, val: list[Recording]) -> float:
    """MSE in raw AAM units over the validation speech frames (pooled), of overlap-averaged predictions."""
    err = [np.square(predict(net, norm, r.mfcc, r.n_frames).astype(np.float64) - r.visual)[r.speech_rows]
           for r in val]
    return float(np.mean(np.concatenate(err)))


def _first_mfccs(recs: list[Recording], n: int) -> list[Recording]:
    return [replace(r, mfcc=np.ascontiguousarray(r.mfcc[:, :n])) for r in recs]


def _prepare(out: Path, settings: dict) -> list[dict]:
    """Create ``out`` or check it holds results of the same settings; the finished cells so far."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "settings.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old != settings:
            diff = {k: (old.get(k), settings.get(k)) for k in set(old) | set(settings) if old.get(k) != settings.get(k)}
            raise ExperimentError(f"{out} holds results of other settings ({', '.join(f'{k}: {a} there, {b} now' for k, (a, b) in diff.items())}); "
                                  "use another --out or delete it")
    else:
        path.write_text(json.dumps(settings, indent=1) + "\n")
    results = out / "results.csv"
    if not results.exists():
        return []
    with results.open(newline="") as f:
        return [_parse(row) for row in csv.DictReader(f)]


def _parse(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        try:
            out[k] = int(v)
        except ValueError:
            try:
                out[k] = float(v)
            except ValueError:
                out[k] = v
    return out


def _append(out: Path, row: dict) -> None:
    path = out / "results.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def run_cells(out: Path, settings: dict, cells: list[dict], train_cell, *, desc: str, workers: int = 1) -> list[dict]:
    """Run every cell not yet in ``out/results.csv``; return all finished rows in the order of ``cells``.

    ``cells`` are dicts of the cell's parameters (its key); ``train_cell(cell, checkpoint, progress)``
    returns the result columns. With ``workers`` > 1, that many cells train at once, each in a spawned
    process at one torch thread (``train_cell`` must then pickle, as :class:`CellTrainer` does); rows
    are appended here, in the order the cells finish.
    """
    from tqdm import tqdm

    from synthesis.workers import worker_results

    if workers < 1:
        raise ExperimentError(f"--workers {workers} must be at least 1")
    done = _prepare(out, settings)
    key = lambda c: tuple(str(c[k]) for k in cells[0])  # noqa: E731
    finished = {key(r): r for r in done}
    todo = [c for c in cells if key(c) not in finished]
    if finished:
        print(f"{out}: {len(finished)} of {len(cells)} cells done, resuming")

    def record(cell: dict, result: dict, seconds: float) -> None:
        row = {**cell, **result, "seconds": round(seconds, 1)}
        _append(out, row)
        _checkpoint(out, cell).unlink(missing_ok=True)
        finished[key(cell)] = row

    if workers > 1 and len(todo) > 1:
        jobs = [(cell, str(_checkpoint(out, cell))) for cell in todo]
        with worker_results(_cell_in_worker, jobs, workers=workers, initializer=_init_cell_worker,
                            initargs=(train_cell,)) as results:
            for cell, result, seconds in tqdm(results, total=len(jobs), desc=desc, unit="cell"):
                record(cell, result, seconds)
    else:
        for cell in tqdm(todo, desc=desc, unit="cell"):
            bar = EpochBar(desc="  " + _label(cell), leave=False)
            t0 = time.time()
            try:
                result = train_cell(cell, _checkpoint(out, cell), bar)
            finally:
                bar.close()
            record(cell, result, time.time() - t0)
    return [finished[key(c)] for c in cells]


def _checkpoint(out: Path, cell: dict) -> Path:
    return out / ("cell-" + "-".join(f"{k}{v}" for k, v in cell.items()) + ".ckpt")


def _label(cell: dict) -> str:
    return " ".join(f"{k}={v}" for k, v in cell.items())


_WORKER: dict = {}


def _init_cell_worker(train_cell) -> None:
    """A cell worker's set-up: one torch thread (two one-thread trainings on two cores finish sooner than
    one at two threads), and the trainer, sent once per worker rather than once per cell."""
    import torch

    torch.set_num_threads(1)
    _WORKER["train_cell"] = train_cell


def _cell_in_worker(job: tuple[dict, str]) -> tuple[dict, dict, float]:
    cell, ckpt = job
    t0 = time.time()
    result = _WORKER["train_cell"](cell, Path(ckpt), _EpochLines(_label(cell)))
    return cell, result, time.time() - t0


class _EpochLines:
    """A worker's progress: one line per epoch on stderr (bars of several processes would overwrite
    each other; the parent's bar counts the cells)."""

    def __init__(self, label: str):
        self.label = label

    def __call__(self, r: dict) -> None:
        import sys

        if r.get("val_mse") is not None:
            print(f"  {self.label}: epoch {r['epoch']}/{r['epochs']}, val {r['val_mse']:.4f} "
                  f"(best {r['best_val_mse']:.4f} @{r['best_epoch']})", file=sys.stderr, flush=True)


class CellTrainer:
    """A ``train_cell`` that trains ``base`` with the cell's fields replaced; a class, not a closure, so
    that it pickles into worker processes."""

    def __init__(self, train: list[Recording], val: list[Recording], base: SWDNNConfig, train_config: TrainConfig,
                 device: str | None):
        self.train, self.val, self.base, self.train_config, self.device = train, val, base, train_config, device

    def __call__(self, cell: dict, ckpt: Path, progress) -> dict:
        model_fields = {k: v for k, v in cell.items() if k in SWDNNConfig.__dataclass_fields__}
        train_fields = {k: v for k, v in cell.items() if k in TrainConfig.__dataclass_fields__}
        cfg = replace(self.base, visual_dims=self.train[0].visual.shape[1], **model_fields)
        tcfg = replace(self.train_config, **train_fields)
        n = cfg.n_mfcc
        try:
            r = fit(cfg, _first_mfccs(self.train, n), _first_mfccs(self.val, n), tcfg,
                    device=self.device or default_device(), checkpoint=ckpt, progress=progress)
        except TrainError as exc:  # a diverging trial of the search is a result, not a failure
            if "diverged" not in str(exc):
                raise
            return {"val_mse": math.inf, "val_mse_raw": math.inf, "best_epoch": 0, "epochs": 0}
        return {"val_mse": round(r.best_val_mse, 6),
                "val_mse_raw": round(raw_validation_mse(r.net, r.normaliser, _first_mfccs(self.val, n)), 1),
                "best_epoch": r.best_epoch, "epochs": len(r.history)}


def _settings(name: str, corpus: Corpus, epochs: int, seed: int, base: SWDNNConfig, **more) -> dict:
    return {"experiment": name, "corpus": str(corpus.root.resolve()), "epochs": epochs, "seed": seed,
            "base": base.to_dict(), **more}


# ------------------------------------------------------------------------------------- the experiments
def window_cells(audio_windows=AUDIO_WINDOWS, visual_windows=VISUAL_WINDOWS, fps: float = 30) -> list[dict]:
    """The Table 1 grid: every audio x visual window with the visual window no longer than the audio one."""
    return [{"audio_window": a, "visual_window": v} for v in visual_windows for a in audio_windows
            if visual_window_ms(v, fps) <= audio_window_ms(a) + 1e-9]


def experiment_windows(corpus: Corpus, out: Path, *, epochs: int = 20, seed: int = 0, lr: float = 1e-4,
                       base: SWDNNConfig = SWDNNConfig(), audio_windows=AUDIO_WINDOWS,
                       visual_windows=VISUAL_WINDOWS, device: str | None = None, workers: int = 1) -> list[dict]:
    """Table 1: validation MSE for each audio x visual window; writes results.csv, table1.csv, table1.png."""
    train, val = _load(corpus)
    base = replace(base, fps=corpus.fps)
    cells = window_cells(audio_windows, visual_windows, corpus.fps)
    rows = run_cells(out, _settings("windows", corpus, epochs, seed, base, lr=lr, audio_windows=list(audio_windows),
                                    visual_windows=list(visual_windows)),
                     cells, CellTrainer(train, val, base, TrainConfig(epochs=epochs, seed=seed, lr=lr), device),
                     desc="Table 1 cells", workers=workers)
    baselines = mean_baseline(train, val)
    with (out / "table1.csv").open("w", newline="") as f:
        w = csv.writer(f)
        for i, (col, units, fmt) in enumerate(UNITS):
            best = min(rows, key=lambda r: r[col])
            if i:
                w.writerow([])
            w.writerow([f"{units}: visual_window \\ audio_window"] +
                       [f"{a} ({audio_window_ms(a)} ms)" for a in audio_windows])
            for v in visual_windows:
                cell = {r["audio_window"]: r for r in rows if r["visual_window"] == v}
                w.writerow([f"{v} ({visual_window_ms(v, corpus.fps):.0f} ms)"] +
                           [(f"{cell[a][col]:{fmt}}" + (" *" if cell[a] is best else "")) if a in cell else ""
                            for a in audio_windows])
    _plot_table1(rows, audio_windows, visual_windows, baselines, out / "table1.png",
                 title=f"Table 1: validation MSE, {corpus.name}, {epochs} epochs per cell, lr {lr:g}", fps=corpus.fps)
    print((out / "table1.csv").read_text().replace(",", "\t"))
    for (col, units, fmt), baseline in zip(UNITS, baselines):
        best = min(rows, key=lambda r: r[col])
        print(f"best in {units}: audio window {best['audio_window']} frames ({audio_window_ms(best['audio_window'])} "
              f"ms), visual window {best['visual_window']} frames "
              f"({visual_window_ms(best['visual_window'], corpus.fps):.0f} ms): validation MSE {best[col]:{fmt}}; "
              f"always predicting the training mean: {baseline:{fmt}}")
    return rows


def experiment_mfcc(corpus: Corpus, out: Path, *, epochs: int = 20, seed: int = 0, lr: float = 1e-4,
                    base: SWDNNConfig = SWDNNConfig(), n_mfccs=N_MFCCS, device: str | None = None,
                    workers: int = 1) -> list[dict]:
    """Figure 1: validation MSE against the number of MFCCs (340 ms / 100 ms windows by default)."""
    train, val = _load(corpus)
    base = replace(base, fps=corpus.fps)
    cells = [{"n_mfcc": n} for n in n_mfccs]
    rows = run_cells(out, _settings("mfcc", corpus, epochs, seed, base, lr=lr, n_mfccs=list(n_mfccs)), cells,
                     CellTrainer(train, val, base, TrainConfig(epochs=epochs, seed=seed, lr=lr), device),
                     desc="Figure 1 cells", workers=workers)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    baselines = mean_baseline(train, val)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=120)
    for ax, (col, units, fmt), baseline in zip(axes, UNITS, baselines):
        best = min(rows, key=lambda r: r[col])
        ax.plot([r["n_mfcc"] for r in rows], [r[col] for r in rows], "o-", color="tab:blue")
        ax.plot([best["n_mfcc"]], [best[col]], "o", ms=12, mfc="none", mec="tab:red", mew=2,
                label=f"best: {best['n_mfcc']} MFCCs")
        ax.set_xlabel("number of MFCCs N")
        ax.set_ylabel(f"validation MSE ({units})")
        ax.set_xticks([r["n_mfcc"] for r in rows])
        ax.set_title(f"{units} (training mean: {baseline:{fmt}})", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"Figure 1: {corpus.name}, windows {base.audio_window}/{base.visual_window}, {epochs} epochs, "
                 f"lr {lr:g}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "figure1.png")
    plt.close(fig)
    best = {col: min(rows, key=lambda r: r[col]) for col, _, _ in UNITS}
    for r in rows:
        print(f"N = {r['n_mfcc']:2d}: validation MSE {r['val_mse']:.4f} z-scored"
              + ("  <- best" if r is best["val_mse"] else "      ")
              + f", {r['val_mse_raw']:.0f} raw" + ("  <- best" if r is best["val_mse_raw"] else ""))
    print(f"always predicting the training mean: {baselines[0]:.4f} z-scored, {baselines[1]:.0f} raw")
    return rows


def search_trials(trials: int, seed: int) -> list[dict]:
    """The randomised search's trials: 1 to 7 hidden layers, 100 to 4000 units, dropout 0 to 0.9,
    learning rate 1e-5 to 1e-2 log-uniform; trial ``i`` depends only on ``(seed, i)``."""
    out = []
    for i in range(trials):
        rng = np.random.default_rng([seed, i])
        lo, hi = np.log10(SEARCH_SPACE["lr"])
        out.append({"trial": i + 1,
                    "layers": int(rng.integers(SEARCH_SPACE["layers"][0], SEARCH_SPACE["layers"][1] + 1)),
                    "hidden": int(rng.integers(SEARCH_SPACE["hidden"][0], SEARCH_SPACE["hidden"][1] + 1)),
                    "dropout": round(float(rng.uniform(*SEARCH_SPACE["dropout"])), 3),
                    "lr": float(f"{10 ** rng.uniform(lo, hi):.3g}")})
    return out


def experiment_search(corpus: Corpus, out: Path, *, trials: int = 20, epochs: int = 20, seed: int = 0,
                      base: SWDNNConfig = SWDNNConfig(audio_window=24, n_mfcc=40, visual_window=3),
                      device: str | None = None, workers: int = 1) -> list[dict]:
    """The paper's randomised search (24-frame audio window, 40 MFCCs, 3 visual frames); trials ranked."""
    if trials < 1:
        raise ExperimentError(f"--trials {trials} must be at least 1")
    train, val = _load(corpus)
    base = replace(base, fps=corpus.fps)
    cells = search_trials(trials, seed)
    # the trial count is not a setting: more trials later extend the same search
    rows = run_cells(out, _settings("search", corpus, epochs, seed, base), cells,
                     CellTrainer(train, val, base, TrainConfig(epochs=epochs, seed=seed), device), desc="search trials",
                     workers=workers)
    ranked = sorted(rows, key=lambda r: r["val_mse"])
    pd.DataFrame(ranked).rename(lambda i: i + 1).rename_axis("rank").to_csv(out / "ranked.csv", lineterminator="\r\n")
    _plot_search(ranked, out / "search.png", title=f"randomised search: {corpus.name}, {epochs} epochs per trial")
    print(f"{'rank':>4s} {'trial':>5s} {'layers':>6s} {'hidden':>6s} {'dropout':>7s} {'lr':>9s} {'val MSE':>9s}")
    for i, r in enumerate(ranked, 1):
        print(f"{i:4d} {r['trial']:5d} {r['layers']:6d} {r['hidden']:6d} {r['dropout']:7.3f} {r['lr']:9.2e} "
              f"{r['val_mse']:9.4f}")
    return ranked


# ------------------------------------------------------------------------------------------- figures
def _plot_table1(rows, audio_windows, visual_windows, baselines, path: Path, *, title: str, fps: float) -> None:
    """Two heat maps side by side, z-scored and raw units, each with its best cell outlined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.4), dpi=120)
    for ax, (col, units, fmt), baseline in zip(axes, UNITS, baselines):
        best = min(rows, key=lambda r: r[col])
        grid = np.full((len(visual_windows), len(audio_windows)), np.nan)
        for r in rows:
            grid[visual_windows.index(r["visual_window"]), audio_windows.index(r["audio_window"])] = r[col]
        im = ax.imshow(grid, cmap="viridis_r", aspect="auto")
        for i, v in enumerate(visual_windows):
            for j, a in enumerate(audio_windows):
                if np.isnan(grid[i, j]):
                    ax.text(j, i, "-", ha="center", va="center", color="0.5")
                    continue
                is_best = v == best["visual_window"] and a == best["audio_window"]
                ax.text(j, i, f"{grid[i, j]:{fmt}}", ha="center", va="center", fontsize=9,
                        fontweight="bold" if is_best else "normal",
                        color="white" if grid[i, j] > np.nanmean(grid) else "black")
                if is_best:
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=2.5))
        ax.set_xticks(range(len(audio_windows)), [f"{a}\n{audio_window_ms(a)} ms" for a in audio_windows])
        ax.set_yticks(range(len(visual_windows)), [f"{v} ({visual_window_ms(v, fps):.0f} ms)" for v in visual_windows])
        ax.set_xlabel("audio window (MFCC frames)")
        ax.set_ylabel("visual window (video frames)")
        ax.set_title(f"{units} (training mean: {baseline:{fmt}})", fontsize=9)
        fig.colorbar(im, ax=ax, label=f"validation MSE, {units}")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _plot_search(ranked, path: Path, *, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ok = [r for r in ranked if math.isfinite(r["val_mse"])]
    fig, axes = plt.subplots(1, 4, figsize=(11, 3), dpi=110, sharey=True)
    for ax, name in zip(axes, ("layers", "hidden", "dropout", "lr")):
        ax.scatter([r[name] for r in ok], [r["val_mse"] for r in ok], s=18, color="tab:blue")
        if ok:
            ax.scatter([ok[0][name]], [ok[0]["val_mse"]], s=80, facecolors="none", edgecolors="red", lw=2,
                       label="best")
        ax.set_xlabel(name)
        if name in ("lr", "hidden"):
            ax.set_xscale("log")
        if name == "layers":
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("validation MSE (z-scored)")
    axes[0].legend(fontsize=8)
    n_bad = len(ranked) - len(ok)
    fig.suptitle(title + (f" ({n_bad} diverged, not shown)" if n_bad else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ------------------------------------------------------------------------------------------ commands
def _out(args, name: str) -> Path:
    return Path(args.out) if args.out else Path(args.corpus) / "experiments" / name


def _check_args(args) -> None:
    if args.epochs < 1:
        raise ExperimentError(f"--epochs {args.epochs} must be at least 1")
    if args.workers < 1:
        raise ExperimentError(f"--workers {args.workers} must be at least 1")


def cmd_windows(args) -> int:
    _check_args(args)
    t0 = time.time()
    experiment_windows(Corpus(args.corpus), _out(args, "windows"), epochs=args.epochs, seed=args.seed, lr=args.lr,
                       workers=args.workers)
    print(f"{time.time() - t0:.0f} s; results in {_out(args, 'windows')}")
    return 0


def cmd_mfcc(args) -> int:
    _check_args(args)
    t0 = time.time()
    experiment_mfcc(Corpus(args.corpus), _out(args, "mfcc"), epochs=args.epochs, seed=args.seed, lr=args.lr,
                    workers=args.workers)
    print(f"{time.time() - t0:.0f} s; results in {_out(args, 'mfcc')}")
    return 0


def cmd_search(args) -> int:
    _check_args(args)
    t0 = time.time()
    experiment_search(Corpus(args.corpus), _out(args, "search"), trials=args.trials, epochs=args.epochs,
                      seed=args.seed, workers=args.workers)
    print(f"{time.time() - t0:.0f} s; results in {_out(args, 'search')}")
    return 0
