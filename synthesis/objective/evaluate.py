"""The paper's objective evaluation on the held-out sentences (section 4): Table 2, Figures 3, 4 and 5.

Everything is measured over the test split's speech frames (video frames from the start of the first
to the end of the last non-``sil`` phone), in raw AAM parameter units, as in the paper ("error was
computed in 47 dimensional visual feature space"), and in pixels, which mean the same in every AAM: the
lip landmark distance ``lmd_px`` between the lip points a condition's parameters place over the
recording (:meth:`~synthesis.features.aam.AAM.placed`) and the tracked ones, and ``lmd_mouth``, the same
per mean mouth width. Models are read through the shared interface of
:mod:`synthesis.models` only, so any model kind drops in.
"""
from __future__ import annotations

import html
import itertools
import json
import shlex
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from synthesis.corpus import Corpus, Phone, speech_span
from synthesis.media import atomic_path
from synthesis.objective.outside import fit_length

#: The paper's Table 2 (KB-2k corpus), for comparison.
PAPER_TABLE2 = {"SW-DNN": {"mse": 59.2, "cc": 0.83}, "HMMI": {"mse": 88.9, "cc": 0.74}}
MEAN_BASELINE = "training mean"
FRAMEWISE = "frame-wise DNN"  # the baseline of --framewise: a DNN with a visual window of 1
LIP_PREFIXES = ("outer_lip_", "inner_lip_")  # the landmarks lmd_px is measured on
LONG_PHONE_S = 0.330  # Figure 5 labels the phones longer than this


# ------------------------------------------------------------------------------------------ the arrays
def speech_frames(phones: list[Phone], n_frames: int, fps: float) -> np.ndarray:
    """Indices of the video frames k whose time k/fps lies in the speech span of ``phones``: the frames
    the SW-DNN trains on (:func:`swdnn.windows.speech_frames`), so that training and evaluation agree."""
    from swdnn.windows import speech_frames as frames_in_span

    start, end = speech_span(phones)
    return frames_in_span(start, end, n_frames=n_frames, fps=fps)


def frame_phones(phones: list[Phone], n_frames: int, fps: float) -> list[int]:
    """For each video frame, the index of the phone its time k/fps lies in (the last phone past the end)."""
    ends = np.array([p.end for p in phones])
    t = np.arange(n_frames) / fps
    return np.minimum(np.searchsorted(ends, t, side="right"), len(phones) - 1).tolist()


def sentence_mse(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean over frames and dimensions of the squared error; ``pred``, ``gt``: (frames, dims)."""
    return float(np.mean((pred - gt) ** 2))


def sentence_correlation(pred: np.ndarray, gt: np.ndarray) -> float:
    """Pearson correlation per dimension over the frames, averaged over dimensions (NaN if constant)."""
    p = pred - pred.mean(axis=0)
    g = gt - gt.mean(axis=0)
    denom = np.sqrt((p**2).sum(axis=0) * (g**2).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = (p * g).sum(axis=0) / denom
    r = r[np.isfinite(r)]
    return float(r.mean()) if len(r) else float("nan")


def flat_correlation(pred: np.ndarray, gt: np.ndarray) -> float:
    """Correlation of the flattened trajectories (frames x dims as one vector)."""
    p, g = pred.ravel(), gt.ravel()
    if np.std(p) == 0 or np.std(g) == 0:
        return float("nan")
    return float(np.corrcoef(p, g)[0, 1])


def mean_abs_delta(traj: np.ndarray) -> float:
    """Smoothness: mean absolute frame-to-frame difference of a (frames, dims) trajectory."""
    return float(np.mean(np.abs(np.diff(traj, axis=0)))) if len(traj) > 1 else float("nan")


def change_error(pred: np.ndarray, gt: np.ndarray) -> float:
    """Dynamics: mean absolute difference between the predicted and the true frame-to-frame changes.
    Zero for a trajectory that moves exactly as the ground truth does (whatever its offset); both
    jitter and over-smoothing raise it."""
    if len(pred) < 2:
        return float("nan")
    return float(np.mean(np.abs(np.diff(pred, axis=0) - np.diff(gt, axis=0))))


def lip_distance(pred: np.ndarray, tracked: np.ndarray) -> float:
    """Mean Euclidean distance, px, between predicted and tracked points (frames, points, 2)."""
    return float(np.mean(np.linalg.norm(pred - tracked, axis=-1)))


def mouth_width(tracked: np.ndarray, names: list[str]) -> float:
    """Mean distance, px, between the outer lip corners of (frames, points, 2) tracked landmarks."""
    a, b = names.index("outer_lip_left_corner"), names.index("outer_lip_right_corner")
    return float(np.mean(np.linalg.norm(tracked[:, a] - tracked[:, b], axis=-1)))


def mean_se(values) -> tuple[float, float]:
    """Mean and standard error (sample standard deviation / sqrt(n)) of finite values."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    if len(v) == 0:
        return float("nan"), float("nan")
    se = float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan")
    return float(v.mean()), se


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the given order."""
    m = len(pvalues)
    order = np.argsort(pvalues)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted.tolist()


# ------------------------------------------------------------------------------------------ the data
@dataclass
class Sentence:
    utt: str
    phones: list[Phone]
    gt: np.ndarray  # (frames, dims), raw AAM units
    speech: np.ndarray  # speech frame indices
    preds: dict[str, np.ndarray] = field(default_factory=dict)  # condition -> (frames, dims)
    landmarks: np.ndarray | None = None  # (frames, points, 2) px: the recording's tracked points
    reference: object = None  # the sentence's AAM Reference (None: an AAM of whole faces)
    # an outside condition given as landmarks or video -> its points (frames, points, 2) in the recording's
    # px; its ``preds`` are then parameters fitted to them (outside.ShapeFit), for rendering and figures only
    lips: dict[str, np.ndarray] = field(default_factory=dict)


def training_mean(corpus: Corpus) -> np.ndarray:
    """Mean AAM vector over the training split's speech frames: the "always the mean" baseline."""
    total, count = 0.0, 0
    for utt in corpus.ids("train"):
        v = corpus.visual(utt)
        idx = speech_frames(corpus.phones(utt), len(v), corpus.fps)
        total = total + v[idx].sum(axis=0)
        count += len(idx)
    return np.asarray(total / count, dtype=np.float64)


def split_sentences(corpus: Corpus) -> list[Sentence]:
    """The test split as :class:`Sentence` records: ground truth, speech frames, tracked landmarks (one row
    per video frame) and the sentence's reference; no predictions yet."""
    from synthesis.render import sentence_reference

    sentences = []
    for utt in corpus.ids("test"):
        gt = corpus.visual(utt).astype(np.float64)
        phones = corpus.phones(utt)
        lm = fit_length(corpus.landmarks(utt), len(gt))  # video and landmarks may be a frame short
        sentences.append(Sentence(utt, phones, gt, speech_frames(phones, len(gt), corpus.fps), landmarks=lm,
                                  reference=sentence_reference(corpus, utt)))
    return sentences


def predict_test_split(corpus: Corpus, models: dict[str, object], cache: Path) -> list[Sentence]:
    """Ground truth and every model's prediction for each test sentence; predictions cached as .npy."""
    from tqdm import tqdm

    sentences = split_sentences(corpus)
    for name, model in models.items():
        folder = cache / _safe(name)
        folder.mkdir(parents=True, exist_ok=True)
        for s in tqdm(sentences, desc=f"predict {name}", unit="sentence"):
            path = folder / f"{s.utt}.npy"
            if not path.exists():
                audio, rate = corpus.audio(s.utt)
                pred = np.asarray(model.predict(audio, rate), dtype=np.float32)
                if pred.shape != s.gt.shape:
                    raise ValueError(f"{name} predicted {pred.shape} for {s.utt}, ground truth is {s.gt.shape}")
                with atomic_path(path) as tmp:
                    np.save(tmp, pred)
            s.preds[name] = np.load(path).astype(np.float64)
    return sentences


def add_outside(sentences: list[Sentence], o, corpus: Corpus, aam, fit, *, workers: int = 1,
                scale: bool = False) -> None:
    """Read outside condition ``o`` (:mod:`synthesis.objective.outside`) into every sentence: its parameters
    into ``preds``; its landmarks (given, or tracked in its videos) into ``lips``, with parameters fitted to
    them into ``preds``. All files are read and checked before any sentence changes: an
    :class:`~synthesis.objective.outside.OutsideError` leaves the sentences as they were."""
    from synthesis.objective import outside

    files = outside.utterance_files(o, [s.utt for s in sentences])
    size = corpus_frame_size(corpus)
    if o.kind == "params":
        params = {s.utt: outside.read_params(files[s.utt], aam=aam, n_frames=len(s.gt)) for s in sentences}
        for s in sentences:
            s.preds[o.name] = params[s.utt]
        return
    if o.kind == "landmarks":
        points = {s.utt: outside.read_landmarks(files[s.utt], aam=aam, tracked=s.landmarks, size=size,
                                                  reference=s.reference)
                  for s in sentences}
    else:
        points = outside.track_videos(files, fps=corpus.fps, frames={s.utt: len(s.gt) for s in sentences},
                                      size=size, scale=scale, workers=workers, desc=f"track {o.name}")
    for s in sentences:
        s.lips[o.name] = points[s.utt].astype(np.float64)
        s.preds[o.name] = fit.params(aam, points[s.utt], s.reference).astype(np.float64)


def corpus_frame_size(corpus: Corpus) -> tuple[int, int]:
    """(height, width) of the corpus's recordings, px (its first utterance's video)."""
    from synthesis.media import probe_mp4

    info = probe_mp4(corpus.path(corpus.ids()[0], "video.mp4"), count_frames=False)
    return info.height, info.width


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


# ------------------------------------------------------------------------------------------ Table 2
def lip_distances(sentences: list[Sentence], name: str, aam, names: list[str]) -> tuple[list[float], list[float]]:
    """Per sentence: (lmd_px, lmd_mouth) of condition ``name`` over its speech frames."""
    lips = [i for i, n in enumerate(names) if n.startswith(LIP_PREFIXES)]
    px, mouth = [], []
    for s in sentences:
        k = s.speech
        if name in s.lips:  # an outside system's own points, given or tracked
            pred = s.lips[name][k][:, lips]
        else:
            pred = aam.placed(s.preds[name][k].astype(np.float32), s.landmarks[k], s.reference)[:, lips]
        px.append(lip_distance(pred, s.landmarks[k][:, lips]))
        mouth.append(px[-1] / mouth_width(s.landmarks[k], names))
    return px, mouth


def table2(sentences: list[Sentence], conditions: list[str], aam=None, names: list[str] | None = None) -> list[dict]:
    """One row per condition; ``lmd_px``/``lmd_mouth`` with the corpus's ``aam`` and landmark ``names``.
    A condition given as landmarks or video (``Sentence.lips``) has no parameters of its own: its MSE,
    correlation and smoothness columns are NaN, its ``lmd_px`` is measured on its own points."""
    rows = []
    for name in conditions:
        if sentences and name in sentences[0].lips:
            px, mouth = lip_distances(sentences, name, aam, names)
            nan = float("nan")
            rows.append({"condition": name, "sentences": len(sentences), "mse": nan, "mse_se": nan, "cc": nan,
                         "cc_se": nan, "cc_flat": nan, "lmd_px": mean_se(px)[0], "lmd_px_se": mean_se(px)[1],
                         "lmd_mouth": mean_se(mouth)[0], "lmd_mouth_se": mean_se(mouth)[1], "delta": nan,
                         "change_error": nan, "paper_mse": "", "paper_cc": "",
                         "_per_sentence_mse": [nan] * len(sentences), "_per_sentence_lmd_px": px})
            continue
        mse = [sentence_mse(s.preds[name][s.speech], s.gt[s.speech]) for s in sentences]
        cc = [sentence_correlation(s.preds[name][s.speech], s.gt[s.speech]) for s in sentences]
        px, mouth = lip_distances(sentences, name, aam, names) if aam is not None else ([np.nan], [np.nan])
        pred_all = np.concatenate([s.preds[name][s.speech] for s in sentences])
        gt_all = np.concatenate([s.gt[s.speech] for s in sentences])
        m, m_se = mean_se(mse)
        c, c_se = mean_se(cc)
        paper = PAPER_TABLE2.get(name, {})
        rows.append({"condition": name, "sentences": len(sentences), "mse": m, "mse_se": m_se,
                     "cc": c, "cc_se": c_se, "cc_flat": flat_correlation(pred_all, gt_all),
                     "lmd_px": mean_se(px)[0], "lmd_px_se": mean_se(px)[1],
                     "lmd_mouth": mean_se(mouth)[0], "lmd_mouth_se": mean_se(mouth)[1],
                     "delta": float(np.mean([mean_abs_delta(s.preds[name][s.speech]) for s in sentences])),
                     "change_error": float(np.mean([change_error(s.preds[name][s.speech], s.gt[s.speech])
                                                    for s in sentences])),
                     "paper_mse": paper.get("mse", ""), "paper_cc": paper.get("cc", ""),
                     "_per_sentence_mse": mse, "_per_sentence_lmd_px": px})
    return rows


def significance(rows: list[dict], anova_conditions: list[str], measure: str = "mse") -> dict:
    """One-way ANOVA over the per-sentence ``measure`` (``mse`` or ``lmd_px``) of the models, and
    Holm-corrected paired t-tests between every two conditions that have the measure (a condition given
    as landmarks has no MSE)."""
    from scipy import stats

    per = {r["condition"]: np.asarray(r[f"_per_sentence_{measure}"]) for r in rows}
    per = {c: v for c, v in per.items() if len(v) and np.isfinite(v).all()}
    out: dict = {"measure": measure, "anova": None, "pairs": []}
    tested = [c for c in anova_conditions if c in per]
    groups = [per[c] for c in tested]
    if len(groups) >= 2 and all(len(g) >= 2 for g in groups):
        f, p = stats.f_oneway(*groups)
        dof = (len(groups) - 1, sum(len(g) for g in groups) - len(groups))
        out["anova"] = {"conditions": tested, "F": float(f), "p": float(p), "df": dof}
    pairs = list(itertools.combinations(per, 2))
    if pairs and all(len(per[a]) >= 2 for a in per):
        tests = [stats.ttest_rel(per[a], per[b]) for a, b in pairs]
        adjusted = holm([float(t.pvalue) for t in tests])
        out["pairs"] = [{"a": a, "b": b, "t": float(t.statistic), "p": float(t.pvalue), "p_holm": q,
                         "mean_diff": float(np.mean(per[a] - per[b]))}
                        for (a, b), t, q in zip(pairs, tests, adjusted)]
    return out


# ------------------------------------------------------------------------------------------ the judge
RECORDING = "recording"  # the recording itself: its tracked points and its own sound, judged as any condition
JUDGE_COLUMNS = ["sync_offset_ms", "lse_c", "lse_d", "judged"]


def condition_points(s: Sentence, name: str, aam) -> np.ndarray:
    """A condition's lower-face points (frames, points, 2) in the recording's pixels: the recording's own
    (``recording``), an outside system's (``lips``), or its parameters placed at the recording's pose."""
    if name == RECORDING:
        return s.landmarks
    if name in s.lips:
        return s.lips[name]
    return aam.placed(np.asarray(s.preds[name], np.float32), s.landmarks, s.reference)


def judge_scores(sentences: list[Sentence], conditions: list[str], judge, corpus: Corpus, aam) -> dict[str, dict]:
    """Per condition, the sync judge's median offset (ms), mean LSE-C and mean LSE-D over the test sentences,
    each sentence's points (:func:`condition_points`) scored against its own sound; ``judged``: the sentences
    the judge could score (a sentence too short for its windows is left out, and counted);
    ``_per_sentence_lse_c`` for the paired tests (NaN where not judged)."""
    from tqdm import tqdm

    from synthesis.judge import JudgeError

    names = list(corpus.meta["landmark_names"])
    out = {}
    sounds = {s.utt: corpus.audio(s.utt) for s in sentences}
    for name in tqdm(conditions, desc="judge", unit="condition"):
        scores, lse_c = [], []
        for s in sentences:
            audio, rate = sounds[s.utt]
            try:
                scores.append(judge.offset(condition_points(s, name, aam), audio, rate, corpus.fps,
                                           landmark_names=names, where=f"{s.utt} ({name})"))
                lse_c.append(scores[-1].confidence)
            except JudgeError:
                lse_c.append(float("nan"))
        out[name] = {"_per_sentence_lse_c": lse_c,
                     "sync_offset_ms": float(np.median([x.offset_ms for x in scores])) if scores else float("nan"),
                     "lse_c": float(np.mean([x.confidence for x in scores])) if scores else float("nan"),
                     "lse_d": float(np.mean([x.distance for x in scores])) if scores else float("nan"),
                     "judged": len(scores)}
    return out


def figure_judge(rows: list[dict], out: Path) -> list[str]:
    """LSE-C and the median offset per condition, as the judge scores them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    judged = [r for r in rows if np.isfinite(r.get("lse_c", np.nan))]
    names = [r["condition"] for r in judged]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    a.bar(names, [r["lse_c"] for r in judged], color="#4c72b0")
    a.set_ylabel("LSE-C (mean over sentences)")
    a.set_title("Sync confidence (higher: surer the sound belongs to the lips)")
    offsets = [r["sync_offset_ms"] for r in judged]
    b.plot(names, offsets, "o", color="#dd8452", ms=8)  # points: an offset of 0, the usual answer, stays visible
    for x, y in enumerate(offsets):
        b.annotate(f"{y:+.0f}", (x, y), xytext=(0, 7), textcoords="offset points", ha="center", fontsize=8)
    b.set_ylim(min(-150, min(offsets) - 40), max(150, max(offsets) + 40))
    b.axhline(0, color="black", lw=0.8)
    b.axhspan(-45, 125, color="0.9", zorder=0, label="ITU-R BT.1359: undetectable")
    b.set_ylabel("median offset, ms (> 0: sound late)")
    b.set_title("Offset")
    b.legend(fontsize=8, loc="upper right")
    for ax in (a, b):
        ax.tick_params(axis="x", rotation=30)
        ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    names = _save(fig, out, "judge")
    plt.close(fig)
    return names


# ------------------------------------------------------------------------------------------ per phone
def phone_errors(sentences: list[Sentence], name: str, fps: float) -> list[dict]:
    """One row per phone instance inside the speech span: label, duration (s), its frames' MSE."""
    rows = []
    for s in sentences:
        err = np.mean((s.preds[name] - s.gt) ** 2, axis=1)  # (frames,)
        owner = np.asarray(frame_phones(s.phones, len(s.gt), fps))
        speech = np.zeros(len(s.gt), bool)
        speech[s.speech] = True
        for i, p in enumerate(s.phones):
            frames = np.flatnonzero((owner == i) & speech)
            if len(frames):
                rows.append({"utt": s.utt, "phone": p.label, "duration": p.duration,
                             "mse": float(err[frames].mean()), "frames": len(frames),
                             "_frame_errors": err[frames]})
    return rows


def per_phoneme(instances: list[dict]) -> list[dict]:
    """MSE per phoneme over all frames assigned to it, with the standard error over those frames."""
    by: dict[str, list[np.ndarray]] = {}
    for r in instances:
        by.setdefault(r["phone"], []).append(r["_frame_errors"])
    rows = []
    for phone, chunks in by.items():
        e = np.concatenate(chunks)
        m, se = mean_se(e)
        rows.append({"phone": phone, "mse": m, "se": se, "frames": len(e), "instances": len(chunks)})
    return sorted(rows, key=lambda r: r["mse"])


# ------------------------------------------------------------------------------------------ figures
def _save(fig, out: Path, stem: str) -> list[str]:
    names = []
    for ext in ("png", "svg"):
        fig.savefig(out / f"{stem}.{ext}", dpi=130, bbox_inches="tight")
        names.append(f"{stem}.{ext}")
    return names


def figure3(s: Sentence, conditions: list[str], fps: float, out: Path, param: int = 0) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(len(s.gt)) / fps
    fig, ax = plt.subplots(figsize=(11, 3.8))
    ax.plot(t, s.gt[:, param], color="black", lw=2.2, label="ground truth")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, name in enumerate(conditions):
        ax.plot(t, s.preds[name][:, param], lw=1.6, color=colours[i % len(colours)], label=name)
    lo, hi = ax.get_ylim()
    for p in s.phones:
        ax.axvline(p.start, color="0.85", lw=0.8, zorder=0)
        ax.text((p.start + p.end) / 2, lo + 0.02 * (hi - lo), p.label, ha="center", va="bottom", fontsize=8,
                color="0.3")
    ax.set_xlim(0, t[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"AAM parameter {param + 1}")
    ax.set_title(f"Figure 3: AAM parameter {param + 1}, test sentence {s.utt}")
    ax.legend(loc="upper right", fontsize=9)
    names = _save(fig, out, "figure3")
    plt.close(fig)
    return names


def figure4(per_model: dict[str, list[dict]], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next(iter(per_model))
    order = [r["phone"] for r in per_model[first]]  # ranked by the first model's MSE
    x = np.arange(len(order))
    width = 0.8 / len(per_model)
    fig, ax = plt.subplots(figsize=(max(10, len(order) * 0.32), 4))
    for i, (name, rows) in enumerate(per_model.items()):
        by = {r["phone"]: r for r in rows}
        ax.bar(x + (i - (len(per_model) - 1) / 2) * width, [by[p]["mse"] if p in by else np.nan for p in order],
               width, yerr=[by[p]["se"] if p in by else 0 for p in order], capsize=1.5, label=name)
    ax.set_xticks(x, order, rotation=90)
    ax.set_ylabel("MSE (AAM units)")
    ax.set_title(f"Figure 4: MSE per phoneme (ranked by {first}), standard error over frames")
    ax.legend(fontsize=9)
    names = _save(fig, out, "figure4")
    plt.close(fig)
    return names


def figure5(instances: list[dict], name: str, out: Path) -> tuple[list[str], float]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.array([r["duration"] * 1000 for r in instances])
    e = np.array([r["mse"] for r in instances])
    r = float(np.corrcoef(d, e)[0, 1]) if len(d) > 2 else float("nan")
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.scatter(d, e, s=8, alpha=0.45)
    for row, di, ei in zip(instances, d, e):
        if row["duration"] > LONG_PHONE_S:
            ax.annotate(row["phone"], (di, ei), fontsize=8, xytext=(3, 3), textcoords="offset points")
    ax.set_xlabel("phoneme duration (ms)")
    ax.set_ylabel("MSE (AAM units)")
    ax.set_title(f"Figure 5: {name} MSE against phoneme duration (r = {r:.2f}; phones > 330 ms labelled)")
    names = _save(fig, out, "figure5")
    plt.close(fig)
    return names, r


def figure_smoothness(sentences: list[Sentence], conditions: list[str], out: Path) -> list[str]:
    """Mean absolute frame-to-frame change per AAM parameter over the speech frames, ground truth and
    each condition: where a model is jittery (above the ground truth) or over-smoothed (below)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def per_param(trajs):
        d = np.concatenate([np.abs(np.diff(t, axis=0)) for t in trajs if len(t) > 1])
        return d.mean(axis=0)

    gt = per_param([s.gt[s.speech] for s in sentences])
    x = np.arange(1, len(gt) + 1)
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(x, gt, color="black", lw=2.2, marker="o", ms=3, label="ground truth")
    for name in conditions:
        ax.plot(x, per_param([s.preds[name][s.speech] for s in sentences]), lw=1.4, marker=".", label=name)
    ax.set_yscale("log")
    ax.set_xlabel("AAM parameter (by variance, highest first)")
    ax.set_ylabel("mean |frame-to-frame change|")
    ax.set_title("Smoothness per AAM parameter over the test speech frames")
    ax.legend(fontsize=9)
    names = _save(fig, out, "smoothness")
    plt.close(fig)
    return names


def side_by_side(corpus: Corpus, s: Sentence, conditions: list[str], out_path: Path) -> None:
    """One clip, GT | model | model ..., each panel labelled, with the sentence's own audio."""
    import cv2

    from synthesis.features.aam import AAM
    from synthesis.media import write_mp4
    from synthesis.render import recorded_frames

    aam = AAM.load(corpus.aam_path)
    audio, rate = corpus.audio(s.utt)
    video, landmarks, reference = recorded_frames(corpus, s.utt)  # every panel over the sentence's own frames
    panels = [("GT", s.gt)] + [(c, s.preds[c]) for c in conditions]

    def frames():
        streams = [aam.render_many(params.astype(np.float32), frames=video, landmarks=landmarks, reference=reference)
                   for _, params in panels]
        for row in zip(*streams):
            row = [np.ascontiguousarray(img) for img in row]
            for img, (label, _) in zip(row, panels):
                cv2.putText(img, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 3, cv2.LINE_AA)
                cv2.putText(img, label, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (20, 20, 20), 1, cv2.LINE_AA)
            yield np.concatenate(row, axis=1)

    write_mp4(out_path, frames(), fps=corpus.fps, audio=audio, rate=rate)


# ------------------------------------------------------------------------------------------ the report
def _fmt(x, digits=2) -> str:
    if isinstance(x, str):
        return x
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


TABLE2_COLUMNS = ["condition", "sentences", "mse", "mse_se", "cc", "cc_se", "cc_flat", "lmd_px", "lmd_px_se",
                  "lmd_mouth", "lmd_mouth_se", "delta", "change_error", "paper_mse", "paper_cc"]


def write_csv(table: pd.DataFrame, path: Path) -> None:
    """RFC 4180 CSV (CRLF line ends), a missing value as ``nan``, as the files have always been."""
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, na_rep="nan", lineterminator="\r\n")


def table2_markdown(rows: list[dict], gt_delta: float) -> str:
    lines = ["| condition | MSE (± SE) | correlation (± SE) | flattened r | lmd_px (± SE) | lmd_mouth | "
             "mean abs frame-to-frame change | error of the change | paper MSE | paper r |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['condition']} | {_fmt(r['mse'], 1)} ± {_fmt(r['mse_se'], 1)} | "
                     f"{_fmt(r['cc'])} ± {_fmt(r['cc_se'], 3)} | {_fmt(r['cc_flat'])} | "
                     f"{_fmt(r['lmd_px'])} ± {_fmt(r['lmd_px_se'])} | {_fmt(r['lmd_mouth'], 3)} | {_fmt(r['delta'], 1)} | "
                     f"{_fmt(r['change_error'], 1)} | {_fmt(r['paper_mse'], 1)} | {_fmt(r['paper_cc'])} |")
    lines.append(f"| ground truth | | | | | | {_fmt(gt_delta, 1)} | 0 | | |")
    return "\n".join(lines)


def judge_markdown(rows: list[dict]) -> str:
    """The sync judge's columns of Table 2, or "" when there was no judge."""
    if not rows or "lse_c" not in rows[0]:
        return ""
    lines = ["## Lip sync, by the judge", "",
             "The sync judge (docs/judge.md) over each test sentence: the condition's lower-face points against "
             "the sentence's own sound; the median offset (ms, > 0: the sound is late against the picture), "
             "the mean LSE-C (confidence: higher, surer the sound belongs to these lips) and LSE-D (the lowest "
             "mean distance). The recording's points are the tracked ones.", "",
             "| condition | median offset (ms) | LSE-C | LSE-D | sentences judged |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['condition']} | {_fmt(r['sync_offset_ms'], 0)} | {_fmt(r['lse_c'], 3)} | "
                     f"{_fmt(r['lse_d'], 3)} | {r['judged']} |")
    return "\n".join(lines + ["", "![The judge's LSE-C and offset per condition](judge.png)", ""])


def significance_markdown(sig: dict) -> str:
    lines = []
    what = {"lmd_px": "lmd_px", "lse_c": "LSE-C"}.get(sig.get("measure"), "MSE")
    if sig["anova"]:
        a = sig["anova"]
        lines.append(f"One-way ANOVA over per-sentence {what} ({', '.join(a['conditions'])}): "
                     f"F({a['df'][0]}, {a['df'][1]}) = {a['F']:.2f}, p = {a['p']:.3g}.")
    if sig["pairs"]:
        lines += ["", f"| pair | mean {what} difference | t | p | p (Holm) |", "|---|---|---|---|---|"]
        for p in sig["pairs"]:
            lines.append(f"| {p['a']} vs {p['b']} | {p['mean_diff']:.2f} | {p['t']:.2f} | {p['p']:.3g} | "
                         f"{p['p_holm']:.3g} |")
    return "\n".join(lines)


def markdown_to_html(md: str, title: str) -> str:
    """Just enough Markdown (headings, tables, images, code blocks, paragraphs) for report.md."""
    out, table, code = [], [], False

    def flush_table():
        if table:
            head, *body = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            cells = lambda r, tag: "".join(f"<{tag}>{html.escape(c.strip())}</{tag}>" for c in r.strip("|").split("|"))
            out.append("<table><tr>" + cells(head, "th") + "</tr>" + "".join("<tr>" + cells(r, "td") + "</tr>" for r in body) + "</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("```"):
            flush_table()
            out.append("</pre>" if code else "<pre>")
            code = not code
        elif code:
            out.append(html.escape(line))
        elif line.startswith("|"):
            table.append(line)
        else:
            flush_table()
            if line.startswith("#"):
                level = len(line) - len(line.lstrip("#"))
                out.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
            elif line.startswith("!["):
                alt, src = line[2:].split("](")
                out.append(f'<p><img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}"></p>')
            elif line.strip():
                out.append(f"<p>{html.escape(line)}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px}"
             "img{max-width:100%}pre{background:#f4f4f4;padding:1em;overflow-x:auto}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(out) + "\n</body></html>\n")


# ------------------------------------------------------------------------------------------ command
def evaluate(corpus: Corpus, named_models: list[tuple[str | None, str]], out: Path, *,
             framewise: str | None = None, command: str = "", outside: list | None = None, workers: int = 1,
             scale_videos: bool = False, judge: str | None = None) -> dict:
    """Run the whole evaluation; write table2.csv, the figures, the side-by-side clip and report.md/html.

    ``outside``: other systems' conditions (:class:`synthesis.objective.outside.Outside`), read beside the
    models'. One that is refused costs only itself: its message is in the summary's ``refused`` and the
    rest are evaluated."""
    from synthesis.features.aam import AAM
    from synthesis.models import load_models_for
    from synthesis.objective import outside as outside_systems

    t0 = time.time()
    outside = outside or []
    extra = [(FRAMEWISE, framewise)] if framewise else []
    models = load_models_for(corpus.aam_path, named_models + extra,
                             taken=(MEAN_BASELINE, *(r for r in outside_systems.RESERVED if r != FRAMEWISE),
                                    *(o.name for o in outside)))
    if not models and not outside:
        raise ValueError("nothing to evaluate: give --model, --params, --landmarks or --videos")
    out.mkdir(parents=True, exist_ok=True)
    names = list(models)

    sentences = predict_test_split(corpus, models, out / "predictions")
    aam = AAM.load(corpus.aam_path)
    refused = []
    fit = outside_systems.ShapeFit().fit(corpus, aam) if any(o.kind != "params" for o in outside) else None
    for o in outside:
        try:
            add_outside(sentences, o, corpus, aam, fit, workers=workers, scale=scale_videos)
            names.append(o.name)
        except outside_systems.OutsideError as exc:
            refused.append(str(exc))
            print(f"refused: {exc}", file=sys.stderr)
    if not names:
        raise outside_systems.OutsideError("nothing left to evaluate: " + "; ".join(refused))
    model_names = [n for n in names if n != FRAMEWISE]
    fitted = {n for n in names if sentences and n in sentences[0].lips}  # parameters fitted to landmarks
    mean = training_mean(corpus)
    for s in sentences:
        s.preds[MEAN_BASELINE] = np.broadcast_to(mean, s.gt.shape)
    conditions = names + [MEAN_BASELINE]

    rows = table2(sentences, conditions, aam, list(corpus.meta["landmark_names"]))
    columns = list(TABLE2_COLUMNS)
    if judge:  # the judge scores the recording and GT too, as rows of their own
        from synthesis.judge import Judge

        sync_judge = Judge.load(judge)
        sync_judge.check_aam(aam, f"{judge} for {corpus.root}")
        for s in sentences:
            s.preds["GT"] = s.gt
            s.lips[RECORDING] = s.landmarks.astype(np.float64)
        rows = table2(sentences, [RECORDING, "GT"], aam, list(corpus.meta["landmark_names"])) + rows
        scores = judge_scores(sentences, [r["condition"] for r in rows], sync_judge, corpus, aam)
        for r in rows:
            r.update(scores[r["condition"]])
        columns += JUDGE_COLUMNS
        for s in sentences:  # out of the figures, which show the models against GT
            del s.preds["GT"], s.lips[RECORDING]
    model_rows = [r for r in rows if r["condition"] not in (RECORDING, "GT")]
    sig = significance(model_rows, model_names)
    sig_lmd = significance(model_rows, model_names, "lmd_px")
    sig_lse = significance(rows, model_names, "lse_c") if judge else None
    write_csv(pd.DataFrame(rows, columns=columns), out / "table2.csv")

    # Figure 3 on the test sentence with the most phones, so that there is something to see
    shown = max(sentences, key=lambda s: len(s.phones))
    labels = {n: f"{n} (fitted)" if n in fitted else n for n in model_names}  # figures: landmarks' fitted params
    for s in sentences:
        s.preds.update({labels[n]: s.preds[n] for n in fitted})
    files = figure3(shown, list(labels.values()), corpus.fps, out)
    instances = {labels[n]: phone_errors(sentences, labels[n], corpus.fps) for n in model_names}
    phonemes = {labels[n]: per_phoneme(instances[labels[n]]) for n in model_names}
    write_csv(pd.concat([pd.DataFrame(rws).assign(model=n) for n, rws in phonemes.items()])
              [["model", "phone", "mse", "se", "frames", "instances"]], out / "per_phoneme.csv")
    files += figure4(phonemes, out)
    first = labels[model_names[0]]
    f5, r5 = figure5(instances[first], first, out)
    files += f5
    files += figure_smoothness(sentences, [r["condition"] for r in rows
                                           if r["condition"] not in (MEAN_BASELINE, RECORDING, "GT")], out)
    side_by_side(corpus, shown, list(labels.values()), out / "side_by_side.mp4")
    if judge:
        files += figure_judge(rows, out)

    summary = {"table2": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows],
               "outside": {o.name: o.kind for o in outside if o.name in names}, "refused": refused,
               "judge": judge, "significance_lse_c": sig_lse,
               "significance": sig, "significance_lmd_px": sig_lmd, "figure5_r": r5, "figure3_sentence": shown.utt,
               "test_sentences": len(sentences), "speech_frames": int(sum(len(s.speech) for s in sentences)),
               "gt_delta": float(np.mean([mean_abs_delta(s.gt[s.speech]) for s in sentences])),
               "seconds": time.time() - t0}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    md = report_markdown(corpus, summary, rows, sig, sig_lmd, phonemes, first, r5, command)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(markdown_to_html(md, f"Objective evaluation: {corpus.name}"))
    return summary


def report_markdown(corpus, summary, rows, sig, sig_lmd, phonemes, first, r5, command) -> str:
    lowest = ", ".join(r["phone"] for r in phonemes[first][:5])
    highest = ", ".join(r["phone"] for r in phonemes[first][-5:][::-1])
    return f"""# Objective evaluation: {corpus.name}

{summary['test_sentences']} test sentences, {summary['speech_frames']} speech frames; errors in raw AAM
parameter units over the speech frames, as in the paper.

## Table 2

{table2_markdown(rows, summary['gt_delta'])}

MSE: mean over frames and dimensions per sentence, then mean and standard error over sentences.
Correlation: per sentence and dimension, averaged over dimensions, then over sentences; "flattened r"
correlates all test speech frames and dimensions as one vector (so it also rewards getting each
dimension's mean right: the constant training mean scores well above zero on it). `lmd_px`: the lip
landmark distance, the mean Euclidean distance in pixels between the lip points (outer and inner) that a
condition's parameters place over the recording and the tracked ones, over the speech frames, per
sentence, then mean and standard error over sentences; `lmd_mouth` is the same per the sentence's mean
mouth width (the distance between the outer lip corners). Unlike the MSE they mean the same in every AAM,
so talkers and systems compare on them; GT's is the AAM's own error on the lips. Then two columns
on smoothness: the mean absolute frame-to-frame change (the ground truth's is the target), and the
error of the change, the mean absolute difference between predicted and true frame-to-frame changes
(zero when a trajectory moves as the ground truth does; jitter and over-smoothing both raise it). The
paper's figures are for KB-2k, in its own AAM's units.

{significance_markdown(sig)}

The same tests over per-sentence `lmd_px`:

{significance_markdown(sig_lmd)}

Smoothness per AAM parameter (above the ground truth: jitter; below: over-smoothing):

![Smoothness per parameter](smoothness.png)

{judge_markdown(rows)}
{significance_markdown(summary["significance_lse_c"]) if summary.get("significance_lse_c") else ""}

## Figure 3: a trajectory

![Figure 3](figure3.png)

## Figure 4: MSE per phoneme

Lowest for {first}: {lowest}. Highest: {highest}. (The paper: sibilants /zh z sh s/ lowest, then
/jh ch/; velars /g k ng/ and `sp` highest.)

![Figure 4](figure4.png)

## Figure 5: MSE against phoneme duration

Correlation between a phone instance's duration and its MSE for {first}: r = {r5:.2f} (the paper: 0.09).

![Figure 5](figure5.png)

## Side by side

`side_by_side.mp4`: GT | {' | '.join(r['condition'] for r in rows if r['condition'] not in (MEAN_BASELINE, FRAMEWISE))}, sentence {summary['figure3_sentence']}.

## Command

```
{command}
```

Took {summary['seconds']:.0f} s.
"""


def cmd_evaluate(args) -> int:
    from synthesis.models import parse_named_models
    from synthesis.objective.outside import parse_outside

    corpus = Corpus(args.corpus)
    command = "python -m synthesis " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    outside = parse_outside({"params": args.params, "landmarks": args.landmarks, "videos": args.videos})
    summary = evaluate(corpus, parse_named_models(args.model or []), Path(args.out), framewise=args.framewise,
                       command=command, outside=outside, workers=args.workers or 1, scale_videos=args.scale_videos,
                       judge=args.judge)
    rows = summary["table2"]
    print(f"Table 2 ({summary['test_sentences']} test sentences, {summary['speech_frames']} speech frames, raw AAM units)")
    print(f"{'condition':>16} {'MSE':>9} {'SE':>7} {'CC':>6} {'SE':>6} {'flat r':>7} {'lmd_px':>7} {'lmd_mouth':>9} "
          f"{'|delta|':>8} {'d-error':>8} {'paper MSE':>10} {'paper CC':>9}")
    for r in rows:
        print(f"{r['condition']:>16} {_fmt(r['mse'], 2):>9} {_fmt(r['mse_se'], 2):>7} {_fmt(r['cc']):>6} "
              f"{_fmt(r['cc_se'], 3):>6} {_fmt(r['cc_flat']):>7} {_fmt(r['lmd_px']):>7} {_fmt(r['lmd_mouth'], 3):>9} "
              f"{_fmt(r['delta'], 1):>8} {_fmt(r['change_error'], 1):>8} {_fmt(r['paper_mse'], 1):>10} "
              f"{_fmt(r['paper_cc']):>9}")
    print(f"{'ground truth':>16} {'':>9} {'':>7} {'':>6} {'':>6} {'':>7} {'':>7} {'':>9} {_fmt(summary['gt_delta'], 1):>8} {'0':>8}")
    print(significance_markdown(summary["significance"]))
    print(significance_markdown(summary["significance_lmd_px"]))
    if args.judge:
        print(f"{'condition':>16} {'offset ms':>10} {'LSE-C':>7} {'LSE-D':>7}")
        for r in rows:
            print(f"{r['condition']:>16} {_fmt(r['sync_offset_ms'], 0):>10} {_fmt(r['lse_c'], 3):>7} "
                  f"{_fmt(r['lse_d'], 3):>7}")
        print(significance_markdown(summary["significance_lse_c"]))
    print(f"Figure 5 correlation: {summary['figure5_r']:.3f}")
    print(f"report: {Path(args.out) / 'report.md'}")
    for refusal in summary["refused"]:
        print(f"refused: {refusal}", file=sys.stderr)
    return 1 if summary["refused"] else 0
