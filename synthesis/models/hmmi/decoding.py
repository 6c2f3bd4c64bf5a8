"""Transcript-free decoding: a phone-loop Viterbi over the audio marginals, its grammar tuned on validation."""
from __future__ import annotations

import numpy as np

from synthesis.corpus import Phone
from synthesis.models.hmmi.chains import viterbi
from synthesis.models.hmmi.config import LM_SCALES, NEG_INF, PHONE_PENALTIES, HMMIError
from synthesis.models.hmmi.features import audio_vectors, frame_ranges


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


class Decoding:
    """The decoding half of :class:`~synthesis.models.hmmi.model.HMMIModel` (a mixin)."""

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
        path = viterbi(log_b, trans, start, end)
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
