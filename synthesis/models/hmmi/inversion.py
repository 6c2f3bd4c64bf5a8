"""HMM inversion: the visual frames maximising the joint likelihood with the audio, by EM."""
from __future__ import annotations

import numpy as np

from synthesis.models.hmmi.chains import chain_forward_backward, pad_segments
from synthesis.models.hmmi.config import NEG_INF


class Inversion:
    """The inversion half of :class:`~synthesis.models.hmmi.model.HMMIModel` (a mixin)."""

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
        idx, valid, lengths = pad_segments(segs)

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
