"""The HMM-inversion baseline (HMMI) of the paper (section 3.6), after Choi, Luo and Hwang (2001).

Joint audio-visual phone HMMs are trained on the phone-aligned training split; for new audio the
visual half is recovered by *HMM inversion*: the visual frames that maximise the joint likelihood of
the audio and themselves under the models, found by EM (Baum-Welch with the visual frames as the
unknowns).

Features (what the paper's HMMI saw)
    ``o_t = [a_t; v_t]`` at 100 Hz: ``a_t`` the first ``n_mfcc`` MFCCs of frame ``t`` (frame ``t``
    centred at ``t * 10`` ms; deltas optional, off by default), ``v_t`` the AAM parameters upsampled from
    the video rate by a cubic spline. Both are z-scored with the training statistics.
Models
    One left-to-right HMM per phone (``sil`` and ``sp`` included), ``n_states`` emitting states with
    self-loops and no skips, each a mixture of ``n_mix`` full-covariance Gaussians over the joint vector
    (so audio and visual are coupled inside a mixture). Initialised from the phone segments (uniform
    state segmentation, k-means per state), then Baum-Welch re-estimated on the segments, each forced to
    start in the first state and leave from the last (as HTK's HRest). Covariance eigenvalues and
    mixture weights are floored. A phone with too few frames for ``n_mix`` full-covariance mixtures
    gets fewer; one with too few for one mixture backs off to a broad-class model (grouped by place of
    articulation, since the output is visual), and the training log says so.
Decoding (no transcript)
    Viterbi through a phone loop of the models' audio marginals (``a_t`` only), with phone bigram
    probabilities from the training labels.
Inversion
    The decoded phones, concatenated into one left-to-right sentence HMM, are inverted: the E-step gives
    state and mixture posteriors from the audio and the current visual estimate (at first from the audio
    alone); the M-step sets every visual frame to the maximiser of the expected joint log-likelihood,
    in closed form ``v_t = (sum_g gamma_tg P^vv_g)^-1 sum_g gamma_tg P^vv_g E_g[v | a_t]``, the
    precision-weighted average of the mixtures' conditional means. Repeated until the relative gain in
    likelihood falls under ``tol``. The 100 Hz estimate is resampled to the video rate.
Oracle mode
    ``predict(audio, rate, phones=[...])`` inverts with the true phone sequence and boundaries: one
    phone HMM per labelled segment.

The forward-backward, the Viterbi decoding and the inversion are vectorised numpy; ``hmmlearn`` is not
used (its HMMs have no exit state, which left-to-right phone models need); the tests check this
forward-backward against hmmlearn's.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from .corpus import Corpus, CorpusError, Phone
from .media import frame_count, mono

KIND = "hmmi"
FILE_FORMAT = 1
FEATURE_RATE = 100.0  # joint feature frames per second (the MFCC hop of 10 ms)
LOG_2PI = math.log(2 * math.pi)
NEG_INF = -np.inf
LM_SCALES = (1.0, 2.0, 4.0, 8.0)  # grammar scales tried on the validation split
PHONE_PENALTIES = (0.0, -5.0, -10.0)  # log-probability per decoded phone, tried with each scale

#: Broad classes a phone with too little data backs off to: grouped by place of articulation (visemes),
#: because what HMMI has to get right is the face.
BROAD_CLASSES = {
    "bilabial": ("p", "b", "m"),
    "labiodental": ("f", "v"),
    "dental": ("th", "dh"),
    "alveolar": ("t", "d", "n", "l", "s", "z"),
    "postalveolar": ("sh", "zh", "ch", "jh", "y"),
    "velar": ("k", "g", "ng", "hh"),
    "rounded": ("w", "r", "uw", "uh", "ow", "oy", "ao", "er"),
    "open": ("aa", "ae", "ah", "aw", "ay", "eh"),
    "close": ("ih", "iy", "ey"),
    "silence": ("sil", "sp"),
}
PHONE_CLASS = {p: c for c, ps in BROAD_CLASSES.items() for p in ps}


class HMMIError(ValueError):
    """Bad input to the HMMI baseline (settings, features, labels); the message names the value and why."""


@dataclass
class HMMIConfig:
    """Hyper-parameters of the HMMI baseline; saved in the model file and rebuilt with ``HMMIConfig(**d)``."""

    n_mfcc: int = 25  # MFCCs kept per frame, c0 .. c(n_mfcc-1), as the SW-DNN
    deltas: bool = False  # append delta MFCCs (regression over +-2 frames)
    n_states: int = 3  # emitting states per phone HMM, left to right, no skips
    n_mix: int = 3  # full-covariance Gaussian mixtures per state
    iterations: int = 10  # Baum-Welch re-estimation iterations
    var_floor: float = 1e-3  # floor on covariance eigenvalues, z-scored units (global variance = 1)
    weight_floor: float = 1e-3  # floor on mixture weights
    min_frames_per_gaussian: float = 3.0  # x feature dims: frames one full-covariance mixture needs
    bigram_smoothing: float = 1.0  # Dirichlet prior weight of the unigram in the phone bigram
    # decoding: grammar scale of the bigram and log-probability per decoded phone (chosen on the validation
    # split by fit when it has one; see tune_grammar)
    lm_scale: float = 1.0
    phone_penalty: float = 0.0
    max_inversion_iterations: int = 50
    tol: float = 1e-5  # stop inverting when the relative likelihood gain is below this
    seed: int = 0

    def __post_init__(self):
        def bad(name, why):
            raise HMMIError(f"{name}={getattr(self, name)!r} {why}")

        if not 1 <= self.n_mfcc <= 40:
            bad("n_mfcc", "must be in 1..40 (the front end gives 40 cepstra)")
        for name in ("n_states", "n_mix", "max_inversion_iterations"):
            if getattr(self, name) < 1:
                bad(name, "must be at least 1")
        if self.iterations < 0:
            bad("iterations", "must be >= 0")
        for name in ("var_floor", "weight_floor", "min_frames_per_gaussian", "bigram_smoothing", "lm_scale",
                     "tol"):
            if not getattr(self, name) > 0:
                bad(name, "must be positive")
        if self.weight_floor * self.n_mix >= 1:
            bad("weight_floor", f"must be below 1 / n_mix = {1 / self.n_mix:.3g}")


# --------------------------------------------------------------------------------------------- features
def deltas(x: np.ndarray, window: int = 2) -> np.ndarray:
    """HTK regression deltas of ``x`` (frames, dims) over +-``window`` frames, edges repeated."""
    padded = np.pad(x, ((window, window), (0, 0)), mode="edge")
    n = len(x)
    num = sum(k * (padded[window + k: window + k + n] - padded[window - k: window - k + n])
              for k in range(1, window + 1))
    return num / (2 * sum(k * k for k in range(1, window + 1)))


def audio_vectors(mfcc: np.ndarray, *, n_mfcc: int, use_deltas: bool) -> np.ndarray:
    """The audio half ``a_t`` of the joint vectors: (frames, n_mfcc [* 2]) from (frames, 40) cepstra."""
    mfcc = np.asarray(mfcc, dtype=np.float64)
    if mfcc.ndim != 2 or mfcc.shape[1] < n_mfcc:
        raise HMMIError(f"MFCCs must be (frames, >= {n_mfcc}), got shape {mfcc.shape}")
    a = mfcc[:, :n_mfcc]
    return np.hstack([a, deltas(a)]) if use_deltas else a


def visual_to_feature_rate(visual: np.ndarray, fps: float, n_frames: int) -> np.ndarray:
    """Cubic-spline upsampling of video-rate parameters to the 100 Hz feature frames.

    Parameters
    ----------
    visual : np.ndarray [shape=(video frames, dims)]; frame ``k`` covers ``[k/fps, (k+1)/fps)`` s
    fps : float > 0, Hz
    n_frames : int, feature frames wanted; frame ``i`` is at ``i / 100`` s

    Returns
    -------
    np.ndarray [shape=(n_frames, dims)], float64; outside the first and last video frame centres the
    end values are held (no spline extrapolation).
    """
    from scipy.interpolate import CubicSpline

    visual = np.asarray(visual, dtype=np.float64)
    centres = (np.arange(len(visual)) + 0.5) / fps
    t = np.clip(np.arange(n_frames) / FEATURE_RATE, centres[0], centres[-1])
    if len(visual) < 2:
        return np.repeat(visual[:1], n_frames, axis=0)
    return CubicSpline(centres, visual, axis=0)(t)


def feature_rate_to_video(v: np.ndarray, fps: float, n_out: int) -> np.ndarray:
    """Resample (frames at 100 Hz, dims) to ``n_out`` video frames, sampled at the frame centres."""
    t_in = np.arange(len(v)) / FEATURE_RATE
    t_out = (np.arange(n_out) + 0.5) / fps
    return np.stack([np.interp(t_out, t_in, v[:, j]) for j in range(v.shape[1])], axis=1)


def frame_ranges(phones: list[Phone], n_frames: int) -> list[tuple[str, int, int]]:
    """Feature-frame ranges ``(label, start, end)`` of labelled phones; frame ``i`` at ``i / 100`` s.

    Frame ``i`` belongs to the last phone starting at or before it (the first phone for frames before it),
    so the ranges tile ``[0, n_frames)``; phones that get no frame are dropped.
    """
    if not phones:
        raise HMMIError("no phones given")
    starts = np.array([p.start for p in phones])
    if np.any(np.diff(starts) < 0):
        raise HMMIError("phones must be in time order")
    owner = np.searchsorted(starts, np.arange(n_frames) / FEATURE_RATE + 1e-9, side="right") - 1
    owner = np.maximum(owner, 0)
    cuts = np.flatnonzero(np.diff(owner)) + 1
    begins = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [n_frames]])
    return [(phones[owner[b]].label, int(b), int(e)) for b, e in zip(begins, ends)]


# ------------------------------------------------------------------------------------------- Gaussians
class GaussianBank:
    """Full-covariance Gaussians prepared for evaluating many frames at once.

    ``log N(x; mu, Sigma) = -1/2 (x^T P x - 2 mu^T P x + mu^T P mu + log|Sigma| + d log 2 pi)`` with
    ``P = Sigma^-1``: the quadratic term of all Gaussians is one matrix product of the frames' outer
    products (upper triangle, (frames, d(d+1)/2)) with the stacked precisions, which BLAS does far faster
    than one small product per Gaussian.

    Parameters
    ----------
    means : np.ndarray [shape=(G, d)]
    covars : np.ndarray [shape=(G, d, d)], symmetric positive definite
    """

    def __init__(self, means: np.ndarray, covars: np.ndarray):
        G, d = means.shape
        chol = np.linalg.cholesky(covars)  # Sigma = L L^T; fails loudly if not positive definite
        eye = np.broadcast_to(np.eye(d), covars.shape)
        prec = np.linalg.solve(np.swapaxes(chol, 1, 2), np.linalg.solve(chol, eye))  # (G, d, d)
        self.iu = np.triu_indices(d)
        scale = np.where(self.iu[0] == self.iu[1], 1.0, 2.0)  # off-diagonal terms appear twice
        self.quad = (prec[:, self.iu[0], self.iu[1]] * scale).T  # (d(d+1)/2, G)
        self.lin = np.einsum("gij,gj->ig", prec, means)  # (d, G): P mu
        log_det = 2 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1)
        self.const = -0.5 * (np.einsum("gi,ig->g", means, self.lin) + log_det + d * LOG_2PI)  # (G,)

    def logpdf(self, x: np.ndarray, subset: np.ndarray | None = None) -> np.ndarray:
        """(frames, G) log-densities of frames ``x`` (frames, d), or (frames, len(subset)) of a subset."""
        quad, lin, const = self.quad, self.lin, self.const
        if subset is not None:
            quad, lin, const = quad[:, subset], lin[:, subset], const[subset]
        out = np.empty((len(x), quad.shape[1]))
        for s in range(0, len(x), 2048):  # bound the (chunk, d(d+1)/2) outer products
            xc = x[s: s + 2048]
            outer = xc[:, self.iu[0]] * xc[:, self.iu[1]]
            out[s: s + 2048] = -0.5 * (outer @ quad) + xc @ lin + const
        return out


def gaussian_logpdf(x: np.ndarray, means: np.ndarray, covars: np.ndarray) -> np.ndarray:
    """log N(x_t; mu_g, Sigma_g) for every frame and Gaussian.

    Parameters
    ----------
    x : np.ndarray [shape=(frames, d)]
    means : np.ndarray [shape=(G, d)]
    covars : np.ndarray [shape=(G, d, d)], symmetric positive definite

    Returns
    -------
    np.ndarray [shape=(frames, G)]
    """
    return GaussianBank(means, covars).logpdf(x)


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.squeeze(m, axis) + np.log(np.sum(np.exp(a - m), axis=axis))


def floor_covariance(cov: np.ndarray, floor: float) -> np.ndarray:
    """Raise the eigenvalues of symmetric ``cov`` (..., d, d) to at least ``floor``."""
    w, q = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    return (q * np.maximum(w, floor)[..., None, :]) @ np.swapaxes(q, -1, -2)


# --------------------------------------------------------------------------------- forward-backward
def chain_forward_backward(log_b: np.ndarray, lengths: np.ndarray, log_self: np.ndarray, log_next: np.ndarray,
                           log_end: np.ndarray, *, transitions: bool = False):
    """Forward-backward over batches of left-to-right chains (self-loops, no skips), in the log domain.

    Every sequence starts in state 0. Padded sequences and padded states are allowed: time steps at or
    after ``lengths[b]`` are ignored, and a padded state is one that ``log_next`` gives no way into.

    Parameters
    ----------
    log_b : np.ndarray [shape=(B, L, N)], log emission likelihood of frame t in state j
    lengths : np.ndarray [shape=(B,)], int, frames per sequence (1 .. L)
    log_self : np.ndarray [shape=(B, N)], log a_jj
    log_next : np.ndarray [shape=(B, N)], log a_j,j+1 (the last entry unused)
    log_end : np.ndarray [shape=(B, N)], log of ending in state j after the last frame (the exit
        probability; 0 everywhere for a sequence that may end anywhere)
    transitions : bool, also return the expected self and next transition counts

    Returns
    -------
    loglik : np.ndarray [shape=(B,)], log p(frames) per sequence
    gamma : np.ndarray [shape=(B, L, N)], state posteriors (0 after the end)
    counts : (self (B, N), next (B, N)) expected transition counts, only when ``transitions``
    """
    B, L, N = log_b.shape
    lengths = np.asarray(lengths)
    alpha = np.full((B, L, N), NEG_INF)
    alpha[:, 0, 0] = log_b[:, 0, 0]
    nxt = np.concatenate([np.full((B, 1), NEG_INF), log_next[:, :-1]], axis=1)  # into j from j-1
    move = np.full((B, N), NEG_INF)  # arriving from the previous state (none into state 0)
    for t in range(1, L):
        np.add(alpha[:, t - 1, :-1], nxt[:, 1:], out=move[:, 1:])
        alpha[:, t] = np.logaddexp(alpha[:, t - 1] + log_self, move) + log_b[:, t]
    rows = np.arange(B)
    loglik = _logsumexp(alpha[rows, lengths - 1] + log_end, axis=1)
    beta = np.full((B, L, N), NEG_INF)
    ends_at = lengths - 1
    inner = np.full((B, N), NEG_INF)
    ahead = np.full((B, N), NEG_INF)  # leaving to the next state (none from the last)
    for t in range(L - 1, -1, -1):
        if t < L - 1:
            e = log_b[:, t + 1] + beta[:, t + 1]  # (B, N)
            np.add(log_next[:, :-1], e[:, 1:], out=ahead[:, :-1])
            inner = np.logaddexp(log_self + e, ahead)
        beta[:, t] = np.where((t == ends_at)[:, None], log_end, inner)
    valid = (np.arange(L)[None, :] < lengths[:, None])[:, :, None]
    with np.errstate(invalid="ignore"):
        gamma = np.where(valid, np.exp(alpha + beta - loglik[:, None, None]), 0.0)
    if not transitions:
        return loglik, gamma
    e = log_b[:, 1:] + beta[:, 1:]  # (B, L-1, N)
    base = alpha[:, :-1] - loglik[:, None, None]
    step_ok = (np.arange(L - 1)[None, :] < (lengths - 1)[:, None])[:, :, None]
    with np.errstate(invalid="ignore"):
        xi_self = np.where(step_ok, np.exp(base + log_self[:, None] + e), 0.0).sum(1)
        e_next = np.concatenate([e[:, :, 1:], np.full((B, L - 1, 1), NEG_INF)], axis=2)
        xi_next = np.where(step_ok, np.exp(base + log_next[:, None] + e_next), 0.0).sum(1)
    return loglik, gamma, (xi_self, xi_next)


def _pad_segments(segments: list[tuple[int, int]]):
    """(B, L) frame indices and lengths of segments given as (start, end) rows of one frame array."""
    lengths = np.array([e - s for s, e in segments])
    L = int(lengths.max())
    idx = np.array([s for s, _ in segments])[:, None] + np.arange(L)[None, :]
    valid = np.arange(L)[None, :] < lengths[:, None]
    return np.where(valid, idx, 0), valid, lengths


def phone_scores(ref: list[str], hyp: list[str]) -> tuple[float, float]:
    """HTK's phone "Correct" and "Accuracy" of ``hyp`` against ``ref`` (N phones), after a minimum-edit
    alignment: correct = (N - substitutions - deletions) / N, accuracy = correct - insertions / N."""
    n, m = len(ref), len(hyp)
    if n == 0:
        raise HMMIError("no reference phones")
    cost = np.zeros((n + 1, m + 1), dtype=np.int64)  # edit distance
    hits = np.zeros((n + 1, m + 1), dtype=np.int64)  # matches on the best path
    cost[:, 0], cost[0, :] = np.arange(n + 1), np.arange(m + 1)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            same = ref[i - 1] == hyp[j - 1]
            options = [(cost[i - 1, j - 1] + (not same), -(hits[i - 1, j - 1] + same)),
                       (cost[i - 1, j] + 1, -hits[i - 1, j]), (cost[i, j - 1] + 1, -hits[i, j - 1])]
            c, h = min(options)
            cost[i, j], hits[i, j] = c, -h
    return float(hits[n, m] / n), float(1 - cost[n, m] / n)


# ------------------------------------------------------------------------------------------- the model
@dataclass
class _Unit:
    """One trained HMM: a phone, or a broad class a phone backed off to."""

    name: str
    n_mix: int
    log_self: np.ndarray  # (S,)
    log_next: np.ndarray  # (S,); the last entry is the exit probability
    log_weights: np.ndarray  # (S, M); -inf for mixtures this unit does not use
    means: np.ndarray  # (S, M, D)
    covars: np.ndarray  # (S, M, D, D)


class HMMIModel:
    """The HMM-inversion baseline behind the shared model interface (kind ``"hmmi"``).

    Learned state (after :meth:`fit` or :meth:`load`): ``units_`` (names of the trained HMMs),
    ``phone_unit_`` (phone -> unit name: itself or its broad class), ``mean_``/``std_`` (joint feature
    z-scoring, (D,)), the per-unit parameters, ``log_bigram_`` ((U + 1, U + 1): row/column ``U`` is the
    sentence boundary), ``training_log_`` (lines, including every back-off).
    """

    kind = KIND

    def __init__(self, config: HMMIConfig | None = None, *, frontend=None):
        self.config = config or HMMIConfig()
        self.frontend = frontend  # audio_features.FrontEnd; taken from the corpus at fit when None
        self.fps = 30
        self.aam_hash = ""
        self.last_inversion_: dict | None = None

    # ---------------------------------------------------------------------------------------- shapes
    @property
    def n_audio(self) -> int:
        """Audio dims of the joint vector."""
        return self.config.n_mfcc * (2 if self.config.deltas else 1)

    @property
    def n_visual(self) -> int:
        return len(self.mean_) - self.n_audio

    # --------------------------------------------------------------------------------------- training
    def fit(self, corpus: Corpus, *, progress: bool = True) -> "HMMIModel":
        """Train on the corpus's training split (``mfcc.npy``, ``visual.npy``, ``phones.lab``)."""
        ids = corpus.ids("train")
        if not ids:
            raise CorpusError(f"{corpus.root}: the training split is empty")
        for utt in ids:
            for name in ("mfcc.npy", "visual.npy", "phones.lab"):
                if not corpus.path(utt, name).is_file():
                    raise CorpusError(f"{corpus.path(utt, name)}: missing (run `python -m synthesis features "
                                      f"{corpus.root}` first)")
        from .aam import aam_hash
        from .features import corpus_frontend

        self.frontend = self.frontend or corpus_frontend(corpus)
        self.aam_hash = aam_hash(corpus.aam_path) if corpus.aam_path.is_file() else ""
        utterances = [(corpus.mfcc(utt), corpus.visual(utt), corpus.phones(utt)) for utt in ids]
        validation = [(corpus.mfcc(utt), corpus.phones(utt)) for utt in corpus.ids("val")
                      if corpus.path(utt, "mfcc.npy").is_file()]
        return self.fit_features(utterances, fps=corpus.fps, validation=validation, progress=progress)

    def fit_features(self, utterances, *, fps: float, validation=None, progress: bool = True) -> "HMMIModel":
        """Train on feature arrays.

        Parameters
        ----------
        utterances : list of (mfcc, visual, phones)
            mfcc (frames at 100 Hz, >= n_mfcc) cepstra; visual (video frames, dims) AAM parameters at
            ``fps``; phones the utterance's labels, seconds.
        fps : float, video rate of ``visual``, Hz
        validation : list of (mfcc, phones), optional
            Held-out sentences on which :meth:`tune_grammar` chooses the decoding's grammar scale.
        """
        from tqdm import tqdm

        from .audio_features import FrontEnd

        cfg = self.config
        self.frontend = self.frontend or FrontEnd()
        self.fps = int(round(fps))
        self.training_log_ = []
        rng = np.random.default_rng(cfg.seed)
        t0 = time.time()
        feats, labelled = [], []  # joint vectors per utterance; (label, global start, global end)
        offset = 0
        for mf, vis, phones in utterances:
            a = audio_vectors(mf, n_mfcc=cfg.n_mfcc, use_deltas=cfg.deltas)
            v = visual_to_feature_rate(vis, fps, len(a))
            feats.append(np.hstack([a, v]))
            labelled.append([(lab, s + offset, e + offset) for lab, s, e in frame_ranges(phones, len(a))])
            offset += len(a)
        X = np.concatenate(feats)  # (frames, D)
        self.mean_ = X.mean(0)
        self.std_ = np.maximum(X.std(0), 1e-8)
        X = (X - self.mean_) / self.std_
        D, S = X.shape[1], cfg.n_states
        self._log(f"{len(utterances)} utterances, {len(X)} frames at 100 Hz, joint vectors of {D} = "
                  f"{self.n_audio} audio + {D - self.n_audio} visual dims")

        # Which unit each phone is trained as: itself, or its broad class when it has too few frames.
        need = cfg.min_frames_per_gaussian * D  # frames one full-covariance Gaussian needs
        by_phone: dict[str, list[tuple[int, int]]] = {}
        for segs in labelled:
            for lab, s, e in segs:
                by_phone.setdefault(lab, []).append((s, e))
        unit_of, unit_segments = {}, {}
        for phone in sorted(by_phone):
            n = sum(e - s for s, e in by_phone[phone] if e - s >= S)
            if n / S >= need or phone not in PHONE_CLASS:
                unit_of[phone] = phone
            else:
                unit_of[phone] = PHONE_CLASS[phone]
                self._log(f"back-off: {phone!r} has {n} usable frames, fewer than {S} states x {need:.0f} "
                          f"for one full-covariance mixture; it shares the {PHONE_CLASS[phone]!r} class model")
        for phone, segs in by_phone.items():
            unit_segments.setdefault(unit_of[phone], []).extend(segs)
        for name in unit_of.values():  # a class model pools every phone of its class
            if name in BROAD_CLASSES:
                unit_segments[name] = [sg for p in BROAD_CLASSES[name] for sg in by_phone.get(p, [])]
        for name, segs in unit_segments.items():
            short = sum(1 for s, e in segs if e - s < S)
            if short:
                self._log(f"{name!r}: {short} of {len(segs)} segments are shorter than {S} frames; not used")
        self.phone_unit_ = unit_of
        self.units_ = sorted(unit_segments)
        self._units = {}
        for name in self.units_:
            segs = [(s, e) for s, e in unit_segments[name] if e - s >= S]
            if not segs:
                raise HMMIError(f"phone model {name!r}: no segment of at least {S} frames to train on")
            n = sum(e - s for s, e in segs)
            m = int(min(cfg.n_mix, max(1, n // S // need)))
            if m < cfg.n_mix:
                self._log(f"{name!r}: {n} frames support {m} of {cfg.n_mix} full-covariance mixtures per state")
            unit_segments[name] = segs
            self._units[name] = self._init_unit(name, X, segs, m, rng)

        bar = tqdm(total=cfg.iterations * len(self.units_), desc="HMMI Baum-Welch", unit="model",
                   disable=not progress)
        for it in range(cfg.iterations):
            total, frames = 0.0, 0
            for name in self.units_:
                ll = self._reestimate(self._units[name], X, unit_segments[name])
                total += ll
                frames += sum(e - s for s, e in unit_segments[name])
                bar.update()
            bar.set_postfix(loglik_per_frame=f"{total / frames:.2f}")
            self._log(f"Baum-Welch iteration {it + 1}: log-likelihood {total / frames:.3f} per frame")
        bar.close()

        self._fit_bigram([[lab for lab, _, _ in segs] for segs in labelled])
        self._log(f"{len(self.units_)} models ({len(by_phone)} phones) trained in {time.time() - t0:.1f} s")
        self._prepare()
        if validation:
            self.tune_grammar(validation)
        return self

    def _log(self, line: str) -> None:
        from tqdm import tqdm

        self.training_log_.append(line)
        tqdm.write(f"hmmi: {line}")

    def _init_unit(self, name: str, X: np.ndarray, segs, n_mix: int, rng) -> _Unit:
        """Uniform segmentation of every segment into the states, then k-means per state."""
        cfg = self.config
        S, M, D = cfg.n_states, cfg.n_mix, X.shape[1]
        log_w = np.full((S, M), NEG_INF)
        means = np.zeros((S, M, D))
        covars = np.tile(np.eye(D), (S, M, 1, 1))
        dwell = np.zeros(S)
        for j in range(S):
            rows = np.concatenate([np.arange(s + (e - s) * j // S, s + (e - s) * (j + 1) // S) for s, e in segs])
            dwell[j] = len(rows) / len(segs)
            x = X[rows]
            assign = _kmeans(x, n_mix, rng)
            for k in range(n_mix):
                xk = x[assign == k] if np.sum(assign == k) >= 2 else x  # an empty cluster starts as the state
                means[j, k] = xk.mean(0)
                covars[j, k] = floor_covariance(np.cov(xk.T, bias=True).reshape(D, D), cfg.var_floor)
                log_w[j, k] = np.log(max(np.mean(assign == k), cfg.weight_floor))
            log_w[j, :n_mix] -= _logsumexp(log_w[j, :n_mix], 0)
        means[:, n_mix:] = means[:, :1]  # unused mixtures: weight 0, a harmless copy of the first
        covars[:, n_mix:] = covars[:, :1]
        # the mean dwell d of a state gives its self-loop a = 1 - 1/d
        leave = 1.0 / np.maximum(dwell, 1.0)
        return _Unit(name, n_mix, np.log1p(-np.minimum(leave, 1 - 1e-6)), np.log(leave), log_w, means, covars)

    def _unit_log_b(self, unit: _Unit, x: np.ndarray, *, audio_only: bool = False) -> np.ndarray:
        """log p(x_t | state, mixture) + log weight: (frames, S, M)."""
        S, M = unit.log_weights.shape
        d = self.n_audio if audio_only else x.shape[1]
        lp = gaussian_logpdf(x[:, :d], unit.means[..., :d].reshape(S * M, d),
                             unit.covars[..., :d, :d].reshape(S * M, d, d))
        return lp.reshape(len(x), S, M) + unit.log_weights[None]

    def _reestimate(self, unit: _Unit, X: np.ndarray, segs) -> float:
        """One Baum-Welch iteration of one unit on its segments; returns the total log-likelihood."""
        cfg = self.config
        S, M = unit.log_weights.shape
        idx, valid, lengths = _pad_segments(segs)
        rows = idx[valid]  # the unit's frames, segment by segment
        x = X[rows]
        lbm = self._unit_log_b(unit, x)  # (n, S, M)
        lb = _logsumexp(lbm, 2)  # (n, S)
        log_b = np.full(idx.shape + (S,), NEG_INF)
        log_b[valid] = lb
        B = len(segs)
        log_end = np.full((B, S), NEG_INF)
        log_end[:, -1] = unit.log_next[-1]
        loglik, gamma, (xi_self, xi_next) = chain_forward_backward(
            log_b, lengths, np.tile(unit.log_self, (B, 1)), np.tile(unit.log_next, (B, 1)), log_end,
            transitions=True)
        g = gamma[valid][:, :, None] * np.exp(lbm - lb[:, :, None])  # (n, S, M) state-mixture posteriors
        occ = g.sum(0)  # (S, M)
        for j in range(S):
            for k in range(unit.n_mix):
                w = g[:, j, k]
                if occ[j, k] < 1e-6:
                    continue  # a starved mixture keeps its parameters; its weight is floored below
                mu = w @ x / occ[j, k]
                xc = x - mu
                unit.means[j, k] = mu
                unit.covars[j, k] = floor_covariance((xc * w[:, None]).T @ xc / occ[j, k], cfg.var_floor)
            wts = np.maximum(occ[j, :unit.n_mix] / occ[j, :unit.n_mix].sum(), cfg.weight_floor)
            unit.log_weights[j, :unit.n_mix] = np.log(wts / wts.sum())
        n_self, n_next = xi_self.sum(0), xi_next.sum(0)
        n_next[-1] = B  # every segment leaves from the last state once
        unit.log_self = np.log(np.maximum(n_self, 1e-10) / (n_self + n_next))
        unit.log_next = np.log(np.maximum(n_next, 1e-10) / (n_self + n_next))
        return float(loglik.sum())

    def _fit_bigram(self, sequences: list[list[str]]) -> None:
        """Phone (unit) bigram from the training labels, smoothed towards the unigram."""
        U = len(self.units_)
        index = {u: i for i, u in enumerate(self.units_)}
        counts = np.zeros((U + 1, U + 1))  # index U = sentence start (as a row) / end (as a column)
        for seq in sequences:
            ids = [U] + [index[self.phone_unit_[p]] for p in seq] + [U]
            np.add.at(counts, (ids[:-1], ids[1:]), 1)
        uni = counts.sum(0) + 1.0
        uni[U] = counts[:, U].sum() + 1.0
        uni /= uni.sum()
        k = self.config.bigram_smoothing
        probs = (counts + k * uni[None]) / (counts.sum(1, keepdims=True) + k)
        self.log_bigram_ = np.log(probs)

    # ------------------------------------------------------------------------------------ inference
    def _prepare(self) -> None:
        """Stack all units' Gaussians, with the precisions and audio marginals the inversion needs."""
        S, M = self.config.n_states, self.config.n_mix
        units = [self._units[u] for u in self.units_]
        self._means = np.stack([u.means for u in units]).reshape(-1, len(self.mean_))  # (U*S*M, D)
        self._covars = np.stack([u.covars for u in units]).reshape(-1, len(self.mean_), len(self.mean_))
        self._log_w = np.stack([u.log_weights for u in units])  # (U, S, M)
        self._log_self = np.stack([u.log_self for u in units])  # (U, S)
        self._log_next = np.stack([u.log_next for u in units])  # (U, S)
        Da = self.n_audio
        self._bank_joint = GaussianBank(self._means, self._covars)
        self._bank_audio = GaussianBank(self._means[:, :Da], self._covars[:, :Da, :Da])
        prec = np.linalg.inv(self._covars)
        self._p_vv = prec[:, Da:, Da:]  # (G, V, V)
        self._p_va = prec[:, Da:, :Da]  # (G, V, Da)
        # c_g = P_vv mu_v + P_va mu_a, so that P_vv E[v | a] = c_g - P_va a
        self._c = (np.einsum("gij,gj->gi", self._p_vv, self._means[:, Da:])
                   + np.einsum("gij,gj->gi", self._p_va, self._means[:, :Da]))
        self._index = {u: i for i, u in enumerate(self.units_)}
        assert self._log_w.shape[1:] == (S, M)

    def _state_log_b(self, x: np.ndarray, units: np.ndarray | None = None, *, audio_only: bool):
        """Per-frame state and mixture log-likelihoods of the given units (all when None).

        Returns (frames, U', S) state log-likelihoods and (frames, U', S, M) mixture terms.
        """
        U, S, M = self._log_w.shape
        units = np.arange(U) if units is None else units
        g = (units[:, None] * S * M + np.arange(S * M)[None]).ravel()
        if audio_only:
            lp = self._bank_audio.logpdf(x[:, :self.n_audio], g)
        else:
            lp = self._bank_joint.logpdf(x, g)
        lbm = lp.reshape(len(x), len(units), S, M) + self._log_w[units][None]
        return _logsumexp(lbm, 3), lbm

    def decode(self, a: np.ndarray, *, lm_scale: float | None = None, phone_penalty: float | None = None,
               log_b: np.ndarray | None = None) -> list[tuple[str, int, int]]:
        """Transcript-free phone-loop Viterbi on z-scored audio vectors ``a`` (frames, n_audio).

        ``lm_scale`` and ``phone_penalty`` default to the configured (validation-tuned) ones; ``log_b``
        ((frames, units * states) audio-marginal state log-likelihoods) may be passed to decode the same
        audio many times. Returns ``(unit, start, end)`` feature-frame ranges tiling the utterance.
        """
        cfg = self.config
        lm_scale = cfg.lm_scale if lm_scale is None else lm_scale
        phone_penalty = cfg.phone_penalty if phone_penalty is None else phone_penalty
        U, S, _ = self._log_w.shape
        T = len(a)
        if T < S:
            raise HMMIError(f"audio of {T} frames is shorter than one phone model ({S} frames, {S * 10} ms)")
        if log_b is None:
            log_b = self._audio_log_b(a)
        N = U * S
        trans = np.full((N, N), NEG_INF)
        j = np.arange(U)[:, None] * S + np.arange(S)[None]  # (U, S) network index
        trans[j.ravel(), j.ravel()] = self._log_self.ravel()
        trans[j[:, :-1].ravel(), j[:, 1:].ravel()] = self._log_next[:, :-1].ravel()
        lm = lm_scale * self.log_bigram_ + phone_penalty
        trans[np.ix_(j[:, -1], j[:, 0])] = self._log_next[:, -1][:, None] + lm[:U, :U]
        start = np.full(N, NEG_INF)
        start[j[:, 0]] = lm[U, :U]
        end = np.full(N, NEG_INF)
        end[j[:, -1]] = self._log_next[:, -1] + lm_scale * self.log_bigram_[:U, U]
        back = np.zeros((T, N), dtype=np.int32)
        delta = start + log_b[0]
        for t in range(1, T):
            cand = delta[:, None] + trans  # (from, to)
            back[t] = np.argmax(cand, axis=0)
            delta = cand[back[t], np.arange(N)] + log_b[t]
        path = np.empty(T, dtype=np.int64)
        path[-1] = int(np.argmax(delta + end))
        for t in range(T - 1, 0, -1):
            path[t - 1] = back[t, path[t]]
        new = np.concatenate([[True], (path[1:] != path[:-1]) & (path[1:] % S == 0)])
        begins = np.flatnonzero(new)
        ends = np.concatenate([begins[1:], [T]])
        return [(self.units_[path[b] // S], int(b), int(e)) for b, e in zip(begins, ends)]

    def _audio_log_b(self, a: np.ndarray) -> np.ndarray:
        """(frames, units * states) state log-likelihoods of the audio marginals."""
        return self._state_log_b(a, audio_only=True)[0].reshape(len(a), -1)

    def tune_grammar(self, validation: list[tuple[np.ndarray, list[Phone]]]) -> None:
        """Choose the grammar scale and phone penalty of decoding by phone accuracy on held-out sentences.

        ``validation``: (mfcc (frames at 100 Hz, >= n_mfcc), phones) per sentence. Sets
        ``config.lm_scale`` and ``config.phone_penalty``; the training log gives the grid.
        """
        from tqdm import tqdm

        Da = self.n_audio
        data = []
        for mf, phones in validation:
            a = (audio_vectors(mf, n_mfcc=self.config.n_mfcc, use_deltas=self.config.deltas)
                 - self.mean_[:Da]) / self.std_[:Da]
            ref = [self.phone_unit_.get(lab, lab) for lab, _, _ in frame_ranges(phones, len(a))]
            data.append((a, self._audio_log_b(a), ref))
        grid = [(s, p) for s in LM_SCALES for p in PHONE_PENALTIES]
        scores = {}
        for s, p in tqdm(grid, desc="HMMI grammar scale", unit="setting", leave=False):
            acc = [phone_scores(ref, [u for u, _, _ in self.decode(a, lm_scale=s, phone_penalty=p, log_b=lb)])
                   for a, lb, ref in data]
            scores[(s, p)] = tuple(np.mean(acc, axis=0))
        best = max(grid, key=lambda k: scores[k][1])
        self.config.lm_scale, self.config.phone_penalty = best
        self._log("decoding on validation (phone correct / accuracy): " + ", ".join(
            f"s={s:g} p={p:g}: {c:.2f}/{a:.2f}" for (s, p), (c, a) in scores.items()))
        self._log(f"grammar scale {best[0]:g}, phone penalty {best[1]:g} (best phone accuracy on "
                  f"{len(data)} validation sentences: correct {scores[best][0]:.2f}, accuracy {scores[best][1]:.2f})")

    def invert(self, a: np.ndarray, chains: list[tuple[list[str], int, int]]):
        """HMM inversion: the z-scored visual frames maximising the joint likelihood with audio ``a``.

        Parameters
        ----------
        a : np.ndarray [shape=(frames, n_audio)], z-scored audio vectors at 100 Hz
        chains : list of (units, start, end)
            Left-to-right sentence HMMs, each the concatenation of ``units`` over frames ``[start, end)``;
            together they tile the utterance. Transcript-free: one chain of the decoded units; oracle: one
            chain per labelled phone.

        Returns
        -------
        v : np.ndarray [shape=(frames, n_visual)], z-scored
        history : list of float, joint log-likelihood log p(a, v) after each inversion iteration
        """
        cfg = self.config
        T, Da = a.shape
        U, S, M = self._log_w.shape
        V = self.n_visual
        used = np.unique([self._index[u] for units, _, _ in chains for u in units])
        col = {int(u): i for i, u in enumerate(used)}
        B = len(chains)
        nmax = max(len(units) for units, _, _ in chains) * S
        state_unit = np.zeros((B, nmax), dtype=np.int64)  # column in `used` of each chain state
        state_of = np.tile(np.arange(S), nmax // S)[None].repeat(B, 0)
        log_self = np.full((B, nmax), NEG_INF)
        log_next = np.full((B, nmax), NEG_INF)
        log_end = np.full((B, nmax), NEG_INF)
        segs = []
        for b, (units, s, e) in enumerate(chains):
            ids = np.array([self._index[u] for u in units])
            n = len(ids) * S
            state_unit[b, :n] = np.repeat([col[int(i)] for i in ids], S)
            log_self[b, :n] = self._log_self[ids].ravel()
            log_next[b, :n] = self._log_next[ids].ravel()
            log_next[b, n - 1] = NEG_INF  # no way into padding
            if e - s >= n:
                log_end[b, n - 1] = self._log_next[ids[-1], -1]
            else:  # a labelled phone shorter than its model (oracle only): it may end in any state
                log_end[b, :n] = 0.0
            segs.append((s, e))
        idx, valid, lengths = _pad_segments(segs)

        def e_step(x, audio_only):
            lb, lbm = self._state_log_b(x, used, audio_only=audio_only)  # (T, U', S), (T, U', S, M)
            log_b = lb[idx[:, :, None], state_unit[:, None, :], state_of[:, None, :]]  # (B, L, nmax)
            loglik, gamma = chain_forward_backward(log_b, lengths, log_self, log_next, log_end)
            # posterior of every (used unit, state) per frame, then split over the mixtures
            shape = gamma.shape
            where = np.broadcast_to(valid[:, :, None], shape)
            occ = np.zeros((T, len(used), S))
            np.add.at(occ, (np.broadcast_to(idx[:, :, None], shape)[where],
                            np.broadcast_to(state_unit[:, None, :], shape)[where],
                            np.broadcast_to(state_of[:, None, :], shape)[where]), gamma[where])
            post = occ[..., None] * np.exp(lbm - lb[..., None])  # (T, U', S, M)
            return float(loglik.sum()), post.reshape(T, -1)

        g_all = (used[:, None] * S * M + np.arange(S * M)[None]).ravel()  # Gaussians of the used units
        p_vv, p_va, c = self._p_vv[g_all], self._p_va[g_all], self._c[g_all]

        def m_step(post):
            keep = np.flatnonzero(post.max(0) > 1e-12)
            w = post[:, keep]  # (T, G')
            lhs = np.tensordot(w, p_vv[keep], axes=1)  # (T, V, V)
            mix_p_va = (w @ p_va[keep].reshape(len(keep), -1)).reshape(T, V, Da)  # (T, V, Da)
            rhs = w @ c[keep] - np.einsum("tvd,td->tv", mix_p_va, a)
            return np.linalg.solve(lhs, rhs[..., None])[..., 0]

        _, post = e_step(a, audio_only=True)
        v = m_step(post)
        history = []
        for _ in range(cfg.max_inversion_iterations):
            ll, post = e_step(np.hstack([a, v]), audio_only=False)
            if history and ll - history[-1] <= cfg.tol * abs(history[-1]):
                history.append(ll)
                break
            history.append(ll)
            v = m_step(post)
        assert v.shape == (T, V)
        return v, history

    def predict_features(self, mfcc: np.ndarray, n_out: int, phones: list[Phone] | None = None) -> np.ndarray:
        """Visual parameters at the video rate from (frames at 100 Hz, >= n_mfcc) cepstra.

        Returns (n_out, dims) raw AAM units. With ``phones``, the oracle mode: inverted with the true
        phone sequence and boundaries instead of the decoded ones.
        """
        t0 = time.time()
        cfg = self.config
        a = audio_vectors(mfcc, n_mfcc=cfg.n_mfcc, use_deltas=cfg.deltas)
        Da = self.n_audio
        a = (a - self.mean_[:Da]) / self.std_[:Da]
        T = len(a)
        if T < cfg.n_states:
            raise HMMIError(f"audio of {T} frames ({T * 10} ms) is too short for HMMI (at least {cfg.n_states})")
        if phones is None:
            decoded = self.decode(a)
            chains = [([u for u, _, _ in decoded], 0, T)]
        else:
            decoded = []
            for lab, s, e in frame_ranges(phones, T):
                if lab not in self.phone_unit_ and lab not in PHONE_CLASS:
                    raise HMMIError(f"oracle label {lab!r} is not a phone of this model "
                                    f"(known: {' '.join(sorted(self.phone_unit_))})")
                unit = self.phone_unit_.get(lab) or PHONE_CLASS[lab]
                if unit not in self._index:
                    raise HMMIError(f"oracle label {lab!r}: neither it nor its class {unit!r} was trained")
                decoded.append((unit, s, e))
            chains = [([u], s, e) for u, s, e in decoded]
        vz, history = self.invert(a, chains)
        v = vz * self.std_[Da:] + self.mean_[Da:]
        self.last_inversion_ = {"phones": decoded, "loglik": history, "iterations": len(history),
                                "seconds": time.time() - t0, "frames": T}
        return feature_rate_to_video(v, self.fps, n_out).astype(np.float32)

    def predict(self, audio: np.ndarray, rate: int, phones: list[Phone] | None = None) -> np.ndarray:
        """AAM parameters (media.frame_count(len(audio) / rate, fps), dims) from audio, raw units.

        ``phones`` (labels in seconds) switches to the oracle mode.
        """
        from .audio_features import mfcc

        samples = mono(np.asarray(audio))
        mf = mfcc(samples, rate, frontend=self.frontend)
        return self.predict_features(mf, frame_count(len(samples) / rate, self.fps), phones)

    # ------------------------------------------------------------------------------------------ files
    def state_dict(self) -> dict:
        import torch

        t = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float64))  # noqa: E731
        return {
            "kind": KIND, "format": FILE_FORMAT, "config": asdict(self.config),
            "frontend": self.frontend.to_dict(), "fps": self.fps, "aam_hash": self.aam_hash,
            "units": list(self.units_), "phone_unit": dict(self.phone_unit_),
            "n_mix": [self._units[u].n_mix for u in self.units_],
            "mean": t(self.mean_), "std": t(self.std_),
            "log_self": t(self._log_self), "log_next": t(self._log_next), "log_weights": t(self._log_w),
            "means": t(self._means), "covars": t(self._covars), "log_bigram": t(self.log_bigram_),
            "training_log": list(self.training_log_),
        }

    def save(self, path: str | os.PathLike) -> None:
        from .models import write_model_file

        write_model_file(path, self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "HMMIModel":
        from .models import read_model_state

        return cls.from_state(read_model_state(path, kind=KIND, file_format=FILE_FORMAT))

    @classmethod
    def from_state(cls, state: dict) -> "HMMIModel":
        from .audio_features import FrontEnd

        known = {f.name for f in fields(HMMIConfig)}
        model = cls(HMMIConfig(**{k: v for k, v in state["config"].items() if k in known}),
                    frontend=FrontEnd.from_dict(state["frontend"]))
        model.fps, model.aam_hash = int(state["fps"]), str(state["aam_hash"])
        model.units_, model.phone_unit_ = list(state["units"]), dict(state["phone_unit"])
        model.training_log_ = list(state["training_log"])
        a = lambda k: state[k].numpy()  # noqa: E731
        model.mean_, model.std_, model.log_bigram_ = a("mean"), a("std"), a("log_bigram")
        U, S, M = a("log_weights").shape
        D = len(model.mean_)
        means, covars = a("means").reshape(U, S, M, D), a("covars").reshape(U, S, M, D, D)
        model._units = {u: _Unit(u, int(state["n_mix"][i]), a("log_self")[i], a("log_next")[i],
                                 a("log_weights")[i], means[i], covars[i]) for i, u in enumerate(model.units_)}
        model._prepare()
        return model


def _kmeans(x: np.ndarray, k: int, rng, iterations: int = 10) -> np.ndarray:
    """Cluster labels (n,) of k-means on ``x`` (n, d), started from quantiles along the first principal
    axis so that no cluster starts empty."""
    if k == 1 or len(x) < 2 * k:
        return np.zeros(len(x), dtype=np.int64)
    xc = x - x.mean(0)
    axis = np.linalg.svd(xc[rng.choice(len(x), min(len(x), 2000), replace=False)], full_matrices=False)[2][0]
    order = np.argsort(xc @ axis)
    assign = np.empty(len(x), dtype=np.int64)
    assign[order] = np.arange(len(x)) * k // len(x)
    for _ in range(iterations):
        centres = np.stack([x[assign == j].mean(0) if np.any(assign == j) else x[rng.integers(len(x))]
                            for j in range(k)])
        new = np.argmin(((x[:, None] - centres[None]) ** 2).sum(-1), axis=1)
        if np.array_equal(new, assign):
            break
        assign = new
    if np.bincount(assign, minlength=k).min() < 2:  # degenerate: fall back to the quantile split
        assign[order] = np.arange(len(x)) * k // len(x)
    return assign


# ------------------------------------------------------------------------------------------ command
def cmd_train(args) -> int:
    """``python -m synthesis train hmmi CORPUS --out MODEL``."""
    corpus = Corpus(args.corpus)
    config = HMMIConfig(n_mfcc=args.mfcc, deltas=args.deltas, n_states=args.states, n_mix=args.mixtures,
                        iterations=args.iterations, seed=args.seed)
    t0 = time.time()
    model = HMMIModel(config).fit(corpus)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    print(f"{args.out}: HMMI, {len(model.units_)} joint phone models ({config.n_states} states x <= "
          f"{config.n_mix} full-covariance mixtures over {len(model.mean_)} dims), trained on "
          f"{len(corpus.ids('train'))} sentences in {time.time() - t0:.0f} s")
    return 0


# ---------------------------------------------------------------------------------------- benchmark
def benchmark(corpus: Corpus, model: HMMIModel, out: Path, *, split: str = "test", figure_utt: str | None = None,
              progress: bool = True) -> dict:
    """HMMI on a split, transcript-free and oracle, against always predicting the training mean.

    Over each sentence's speech frames (``evaluate.speech_frames``), in raw AAM units: MSE and correlation
    per sentence (``evaluate.sentence_mse`` / ``sentence_correlation``), averaged over sentences; inversion
    iterations and seconds per second of audio; the decoding's phone correct and accuracy. Writes
    ``OUT/hmmi_benchmark.json`` and ``OUT/figure3.png`` (the first AAM parameter of ``figure_utt``, default
    the first sentence of the split: ground truth, HMMI and HMMI with oracle labels, phones on the axis).
    """
    from tqdm import tqdm

    from .evaluate import Sentence, figure3, mean_se, sentence_correlation, sentence_mse, speech_frames, training_mean

    out.mkdir(parents=True, exist_ok=True)
    mean = training_mean(corpus)
    rows, sentences = [], {}
    for utt in tqdm(corpus.ids(split), desc=f"HMMI on {split}", unit="sentence", disable=not progress):
        audio, rate = corpus.audio(utt)
        gt = corpus.visual(utt).astype(np.float64)
        phones = corpus.phones(utt)
        speech = speech_frames(phones, len(gt), corpus.fps)
        row = {"utt": utt, "seconds_audio": len(mono(audio)) / rate}
        preds = {}
        for mode, labels in (("decoded", None), ("oracle", phones)):
            pred = model.predict(audio, rate, phones=labels).astype(np.float64)
            info = model.last_inversion_
            preds[mode] = pred
            row[mode] = {"mse": sentence_mse(pred[speech], gt[speech]),
                         "cc": sentence_correlation(pred[speech], gt[speech]),
                         "iterations": info["iterations"], "seconds": info["seconds"]}
            if labels is None:
                ref = [model.phone_unit_.get(lab, lab) for lab, _, _ in frame_ranges(phones, info["frames"])]
                row[mode]["phone_correct"], row[mode]["phone_accuracy"] = phone_scores(
                    ref, [u for u, _, _ in info["phones"]])
        row["mean"] = {"mse": sentence_mse(np.broadcast_to(mean, gt[speech].shape), gt[speech])}
        rows.append(row)
        sentences[utt] = Sentence(utt, phones, gt, speech, {"HMMI": preds["decoded"], "HMMI, oracle labels": preds["oracle"]})
    seconds = sum(r["seconds_audio"] for r in rows)
    summary = {"corpus": str(corpus.root), "split": split, "sentences": len(rows), "audio_seconds": seconds,
               "config": asdict(model.config)}
    for mode in ("decoded", "oracle"):
        summary[mode] = {k: mean_se([r[mode][k] for r in rows]) for k in rows[0][mode]}
        summary[mode]["seconds_per_audio_second"] = sum(r[mode]["seconds"] for r in rows) / seconds
    summary["mean"] = {"mse": mean_se([r["mean"]["mse"] for r in rows])}
    s = sentences[figure_utt or rows[0]["utt"]]
    figure3(s, ["HMMI", "HMMI, oracle labels"], corpus.fps, out)
    (out / "hmmi_benchmark.json").write_text(json.dumps({"summary": summary, "sentences": rows}, indent=1))
    return summary


def cmd_bench(args) -> int:
    """``python -m synthesis bench hmmi CORPUS MODEL --out DIR``."""
    from .models import load_model

    model = load_model(args.model)
    if model.kind != KIND:
        raise HMMIError(f"{args.model} is a {model.kind!r} model; bench hmmi needs an HMMI model")
    s = benchmark(Corpus(args.corpus), model, Path(args.out), split=args.split, figure_utt=args.figure_sentence)
    print(f"HMMI on {s['sentences']} {s['split']} sentences ({s['audio_seconds']:.0f} s of audio), speech frames, "
          f"raw AAM units (mean +- s.e. over sentences):")
    for mode, name in (("decoded", "transcript-free"), ("oracle", "oracle labels")):
        r = s[mode]
        print(f"  {name:16s} MSE {r['mse'][0]:.2f} +- {r['mse'][1]:.2f}  CC {r['cc'][0]:.3f} +- {r['cc'][1]:.3f}  "
              f"iterations {r['iterations'][0]:.1f}  {r['seconds_per_audio_second']:.3f} s per s of audio"
              + (f"  phones correct {r['phone_correct'][0]:.2f} accuracy {r['phone_accuracy'][0]:.2f}"
                 if "phone_correct" in r else ""))
    print(f"  training mean    MSE {s['mean']['mse'][0]:.2f} +- {s['mean']['mse'][1]:.2f}")
    print(f"{args.out}/hmmi_benchmark.json, {args.out}/figure3.png")
    return 0
