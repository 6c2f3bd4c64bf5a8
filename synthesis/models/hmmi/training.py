"""Training the joint phone HMMs: initialisation from the phone segments, Baum-Welch, back-off, the bigram."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Self

import numpy as np

from synthesis.corpus import Corpus, CorpusError
from synthesis.models.hmmi.chains import chain_forward_backward, pad_segments
from synthesis.models.hmmi.config import BROAD_CLASSES, NEG_INF, PHONE_CLASS, HMMIError
from synthesis.models.hmmi.features import audio_vectors, frame_ranges, visual_to_feature_rate
from synthesis.models.hmmi.gaussians import floor_covariance, gaussian_logpdf, kmeans, logsumexp


@dataclass
class Unit:
    """One trained HMM: a phone, or a broad class a phone backed off to."""

    name: str
    n_mix: int
    log_self: np.ndarray  # (S,)
    log_next: np.ndarray  # (S,); the last entry is the exit probability
    log_weights: np.ndarray  # (S, M); -inf for mixtures this unit does not use
    means: np.ndarray  # (S, M, D)
    covars: np.ndarray  # (S, M, D, D)


class Training:
    """The training half of :class:`~synthesis.models.hmmi.model.HMMIModel` (a mixin)."""

    def fit(self, corpus: Corpus, *, progress: bool = True) -> Self:
        """Train on the corpus's training split (``mfcc.npy``, ``visual.npy``, ``phones.lab``)."""
        ids = corpus.ids("train")
        if not ids:
            raise CorpusError(f"{corpus.root}: the training split is empty")
        for utt in ids:
            for name in ("mfcc.npy", "visual.npy", "phones.lab"):
                if not corpus.path(utt, name).is_file():
                    raise CorpusError(f"{corpus.path(utt, name)}: missing (run `python -m synthesis features "
                                      f"{corpus.root}` first)")
        from synthesis.features.aam import aam_hash
        from synthesis.features.extract import corpus_frontend
        from synthesis.models.rest import corpus_rest

        self.frontend = self.frontend or corpus_frontend(corpus)
        self.aam_hash = aam_hash(corpus.aam_path) if corpus.aam_path.is_file() else ""
        self.rest_ = corpus_rest(corpus)
        utterances = [(corpus.mfcc(utt), corpus.visual(utt), corpus.phones(utt)) for utt in ids]
        validation = [(corpus.mfcc(utt), corpus.phones(utt)) for utt in corpus.ids("val")
                      if corpus.path(utt, "mfcc.npy").is_file()]
        return self.fit_features(utterances, fps=corpus.fps, validation=validation, progress=progress)

    def fit_features(self, utterances, *, fps: float, validation=None, progress: bool = True) -> Self:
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

        from synthesis.features.mfcc import FrontEnd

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

    def _init_unit(self, name: str, X: np.ndarray, segs, n_mix: int, rng) -> Unit:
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
            assign = kmeans(x, n_mix, rng)
            for k in range(n_mix):
                xk = x[assign == k] if np.sum(assign == k) >= 2 else x  # an empty cluster starts as the state
                means[j, k] = xk.mean(0)
                covars[j, k] = floor_covariance(np.cov(xk.T, bias=True).reshape(D, D), cfg.var_floor)
                log_w[j, k] = np.log(max(np.mean(assign == k), cfg.weight_floor))
            log_w[j, :n_mix] -= logsumexp(log_w[j, :n_mix], 0)
        means[:, n_mix:] = means[:, :1]  # unused mixtures: weight 0, a harmless copy of the first
        covars[:, n_mix:] = covars[:, :1]
        # the mean dwell d of a state gives its self-loop a = 1 - 1/d
        leave = 1.0 / np.maximum(dwell, 1.0)
        return Unit(name, n_mix, np.log1p(-np.minimum(leave, 1 - 1e-6)), np.log(leave), log_w, means, covars)

    def _unit_log_b(self, unit: Unit, x: np.ndarray, *, audio_only: bool = False) -> np.ndarray:
        """log p(x_t | state, mixture) + log weight: (frames, S, M)."""
        S, M = unit.log_weights.shape
        d = self.n_audio if audio_only else x.shape[1]
        lp = gaussian_logpdf(x[:, :d], unit.means[..., :d].reshape(S * M, d),
                             unit.covars[..., :d, :d].reshape(S * M, d, d))
        return lp.reshape(len(x), S, M) + unit.log_weights[None]

    def _reestimate(self, unit: Unit, X: np.ndarray, segs) -> float:
        """One Baum-Welch iteration of one unit on its segments; returns the total log-likelihood."""
        cfg = self.config
        S, M = unit.log_weights.shape
        idx, valid, lengths = pad_segments(segs)
        rows = idx[valid]  # the unit's frames, segment by segment
        x = X[rows]
        lbm = self._unit_log_b(unit, x)  # (n, S, M)
        lb = logsumexp(lbm, 2)  # (n, S)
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
