"""The MFCC front end of the paper (section 3.2, after the Aurora standard).

Audio at any rate, mono or stereo (mixed down), is resampled to one analysis rate (16 kHz by default) so
that a model sees the same features whatever the file's rate. Then: pre-emphasis, 20 ms Hamming-windowed
frames every 10 ms, the power spectrum, a 40-channel mel filterbank on the HTK/Aurora mel scale over a
fixed band (64 Hz to 8 kHz), the natural log with a stated floor, and a DCT-II. All 40 cepstra (c0 to
c39) are returned; a model keeps the first N of them.

Timing contract: MFCC frame ``i`` is centred at ``i * hop_ms`` ms (the signal is zero-padded by half a
frame at both ends), and a recording of ``d`` seconds has ``n_mfcc_frames(d)`` =
``floor(d * 1000 / hop_ms + 0.5)`` frames: the same rounding as :func:`synthesis.media.frame_count` for
video, so 100 MFCC frames always span what 30 video frames span.

The filterbank is librosa's (``htk=True``, unnormalised triangles of peak 1), the resampler scipy's
polyphase ``resample_poly`` and the transform scipy's orthonormal DCT-II; the test compares the result
with ``python_speech_features``, an independent implementation.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from math import gcd

import numpy as np

from synthesis.media import frame_count, mono


class FrontEndError(ValueError):
    """Bad front-end settings or audio; the message carries the value and what was expected."""


@dataclass(frozen=True)
class FrontEnd:
    """Settings of the MFCC front end; models store :meth:`to_dict` and rebuild it with :meth:`from_dict`."""

    rate: int = 16000  # analysis rate, Hz: every input is resampled to it
    frame_ms: float = 20.0  # analysis window length, ms (Hamming)
    hop_ms: float = 10.0  # frame hop, ms: 100 frames per second
    # FFT length, samples at `rate`. Longer than the 320-sample window (zero-padded) because the lowest
    # of 40 channels from 64 Hz are only ~45 Hz wide: 7.8 Hz bins sample each triangle at >= 5 points,
    # where a 512-point FFT (31 Hz bins) gives them one or two and the result depends on the rounding.
    n_fft: int = 2048
    n_mels: int = 40  # mel filterbank channels
    fmin: float = 64.0  # lowest filterbank edge, Hz (Aurora)
    fmax: float = 8000.0  # highest filterbank edge, Hz (at most rate / 2)
    n_ceps: int = 40  # cepstra kept, c0 .. c(n_ceps - 1)
    preemphasis: float = 0.97  # first-order pre-emphasis coefficient (Aurora); 0 turns it off
    log_floor: float = 1e-10  # filterbank energies below this are floored before the log (full scale = 1)

    def __post_init__(self):
        def bad(name, why):
            raise FrontEndError(f"{name}={getattr(self, name)!r} {why}")

        for name in ("rate", "frame_ms", "hop_ms", "n_fft", "n_mels", "n_ceps", "log_floor"):
            if not getattr(self, name) > 0:
                bad(name, "must be positive")
        if self.frame_len > self.n_fft:
            bad("n_fft", f"must be at least the window length ({self.frame_len} samples)")
        if not 0 <= self.fmin < self.fmax <= self.rate / 2:
            bad("fmax", f"must satisfy 0 <= fmin ({self.fmin}) < fmax <= rate / 2 ({self.rate / 2})")
        if self.n_ceps > self.n_mels:
            bad("n_ceps", f"must be at most n_mels ({self.n_mels})")
        if not 0 <= self.preemphasis < 1:
            bad("preemphasis", "must be in [0, 1)")

    @property
    def frame_len(self) -> int:
        """Window length, samples at :attr:`rate`."""
        return int(round(self.frame_ms * self.rate / 1000))

    @property
    def hop(self) -> int:
        """Frame hop, samples at :attr:`rate`."""
        return int(round(self.hop_ms * self.rate / 1000))

    @property
    def frame_rate(self) -> float:
        """MFCC frames per second (100 by default)."""
        return 1000.0 / self.hop_ms

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "FrontEnd":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise FrontEndError(f"unknown front-end settings {sorted(unknown)}; known: {sorted(known)}")
        return cls(**d)


def n_mfcc_frames(duration_s: float, frontend: FrontEnd = FrontEnd()) -> int:
    """Number of MFCC frames of a recording of ``duration_s`` seconds: ``floor(d * frame_rate + 0.5)``.

    Frame ``i`` is centred at ``i * hop_ms`` ms.
    """
    return frame_count(duration_s, frontend.frame_rate)


@lru_cache(maxsize=8)
def _filterbank(frontend: FrontEnd) -> np.ndarray:
    """(n_mels, n_fft // 2 + 1) float32 triangles on the HTK mel scale, peak 1."""
    import librosa

    fb = librosa.filters.mel(sr=frontend.rate, n_fft=frontend.n_fft, n_mels=frontend.n_mels,
                             fmin=frontend.fmin, fmax=frontend.fmax, htk=True, norm=None)
    return fb.astype(np.float32)


def resample(samples: np.ndarray, rate: int, target: int) -> np.ndarray:
    """Polyphase resampling of mono ``samples`` (n,) from ``rate`` to ``target`` Hz (scipy, Kaiser window)."""
    if rate == target:
        return samples
    from scipy.signal import resample_poly

    g = gcd(int(rate), int(target))
    return resample_poly(samples, target // g, rate // g).astype(np.float32)


def mfcc(samples: np.ndarray, rate: int, *, frontend: FrontEnd = FrontEnd()) -> np.ndarray:
    """Mel-frequency cepstral coefficients of a recording.

    Parameters
    ----------
    samples : np.ndarray [shape=(n,) or (n, channels)], float in [-1, 1]
        Mono or stereo audio (channels are averaged).
    rate : int > 0, Hz
        Sample rate of ``samples``; any rate, resampled to ``frontend.rate``.
    frontend : FrontEnd
        The analysis settings.

    Returns
    -------
    np.ndarray [shape=(n_mfcc_frames(n / rate, frontend), frontend.n_ceps)], float32
        Cepstra c0 .. c(n_ceps - 1); row ``i`` is centred at ``i * hop_ms`` ms.
    """
    samples = np.asarray(samples)
    if samples.ndim == 2 and samples.shape[1] > 2:
        raise FrontEndError(f"audio must be mono or stereo, got {samples.shape[1]} channels")
    if samples.ndim not in (1, 2):
        raise FrontEndError(f"audio must be (samples,) or (samples, channels), got shape {samples.shape}")
    if not rate or rate <= 0:
        raise FrontEndError(f"rate={rate!r} must be positive")
    n_frames = n_mfcc_frames(len(samples) / rate, frontend)
    x = resample(mono(samples).astype(np.float32), int(rate), frontend.rate)
    if frontend.preemphasis:
        x = np.concatenate([x[:1], x[1:] - frontend.preemphasis * x[:-1]])
    # Zero-pad so frame i (starting at i * hop in the padded signal) is centred at i * hop in the original.
    L, hop = frontend.frame_len, frontend.hop
    need = (n_frames - 1) * hop + L if n_frames else 0
    padded = np.zeros(max(need, L // 2 + len(x)), dtype=np.float32)
    padded[L // 2 : L // 2 + len(x)] = x
    frames = np.lib.stride_tricks.sliding_window_view(padded, L)[::hop][:n_frames]  # (frames, L)
    window = np.hamming(L).astype(np.float32)
    power = np.abs(np.fft.rfft(frames * window, n=frontend.n_fft, axis=1)) ** 2  # (frames, n_fft/2+1)
    energies = power.astype(np.float32) @ _filterbank(frontend).T  # (frames, n_mels)
    log_e = np.log(np.maximum(energies, frontend.log_floor))
    from scipy.fft import dct

    ceps = dct(log_e, type=2, norm="ortho", axis=1)[:, : frontend.n_ceps]
    return np.ascontiguousarray(ceps, dtype=np.float32)
