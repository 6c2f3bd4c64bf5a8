"""The joint audio-visual feature vectors of HMMI at 100 Hz, and the phone segments in them."""
from __future__ import annotations

import numpy as np

from synthesis.corpus import Phone
from synthesis.models.hmmi.config import FEATURE_RATE, HMMIError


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
    visual : np.ndarray [shape=(video frames, dims)]; frame ``k`` shows time ``k / fps`` s (the corpus's
        one convention, as the SW-DNN's windows and the MFCC frames at ``i / 100`` s)
    fps : float > 0, Hz
    n_frames : int, feature frames wanted; frame ``i`` is at ``i / 100`` s

    Returns
    -------
    np.ndarray [shape=(n_frames, dims)], float64; before the first and after the last video frame's time
    the end values are held (no spline extrapolation).
    """
    from scipy.interpolate import CubicSpline

    visual = np.asarray(visual, dtype=np.float64)
    times = np.arange(len(visual)) / fps
    t = np.clip(np.arange(n_frames) / FEATURE_RATE, times[0], times[-1])
    if len(visual) < 2:
        return np.repeat(visual[:1], n_frames, axis=0)
    return CubicSpline(times, visual, axis=0)(t)


def feature_rate_to_video(v: np.ndarray, fps: float, n_out: int) -> np.ndarray:
    """Resample (frames at 100 Hz, dims) to ``n_out`` video frames; frame ``k`` is sampled at ``k / fps`` s."""
    t_in = np.arange(len(v)) / FEATURE_RATE
    t_out = np.arange(n_out) / fps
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
