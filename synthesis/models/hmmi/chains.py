"""Algorithms on left-to-right chains of HMM states: forward-backward and Viterbi, over padded batches."""
from __future__ import annotations

import numpy as np

from synthesis.models.hmmi.config import NEG_INF
from synthesis.models.hmmi.gaussians import logsumexp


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
    loglik = logsumexp(alpha[rows, lengths - 1] + log_end, axis=1)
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


def pad_segments(segments: list[tuple[int, int]]):
    """(B, L) frame indices and lengths of segments given as (start, end) rows of one frame array."""
    lengths = np.array([e - s for s, e in segments])
    L = int(lengths.max())
    idx = np.array([s for s, _ in segments])[:, None] + np.arange(L)[None, :]
    valid = np.arange(L)[None, :] < lengths[:, None]
    return np.where(valid, idx, 0), valid, lengths


def viterbi(log_b: np.ndarray, trans: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """The most likely state path through a network of N states, in the log domain.

    Parameters
    ----------
    log_b : np.ndarray [shape=(T, N)], log emission likelihood of frame t in state j
    trans : np.ndarray [shape=(N, N)], log transition probability from state i (row) to j (column)
    start : np.ndarray [shape=(N,)], log probability of starting in each state
    end : np.ndarray [shape=(N,)], log probability of ending in each state after the last frame

    Returns
    -------
    np.ndarray [shape=(T,)], int64 state per frame
    """
    T, N = log_b.shape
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
    return path
