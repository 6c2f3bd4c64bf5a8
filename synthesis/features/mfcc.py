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

Speed (docs/performance.md): float32 real FFTs (``scipy.fft``) in batches of 128 frames that stay in a
core's cache, spread over a thread pool, the filterbank as a banded sparse product, the resampling
filter designed once per rate pair; ``tests/test_mfcc_pinned.py`` holds the result within 1e-3 of what
the float64 ``np.fft`` version gave.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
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
    """(n_fft // 2 + 1, n_mels) float32 triangles on the HTK mel scale, peak 1 (transposed for ``power @ fb``)."""
    import librosa

    fb = librosa.filters.mel(sr=frontend.rate, n_fft=frontend.n_fft, n_mels=frontend.n_mels,
                             fmin=frontend.fmin, fmax=frontend.fmax, htk=True, norm=None)
    return np.ascontiguousarray(fb.T, dtype=np.float32)


@lru_cache(maxsize=8)
def _filterbank_bands(frontend: FrontEnd) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """The filterbank as at most two banded parts, or None if it is not made of adjacent triangles.

    Every FFT bin lies on the falling edge of one triangle and the rising edge of the next at most, so
    ``power @ fb`` is the sum over two parts of ``add.reduceat(power * weight, starts)``: each part gives
    each bin one channel (non-decreasing with the bin) and its weight there; returned per part as
    (weight (n_bins,), starts (n_channels_hit,), channels (n_channels_hit,)). A sparse product without
    BLAS, whose threads spin for a small matrix when the machine is busy.
    """
    fb = _filterbank(frontend)
    parts = []
    for pick in (0, -1):  # the lower channel of each bin, then the upper one where it has two
        weight = np.zeros(len(fb), np.float32)
        channel = np.full(len(fb), -1)
        for k, row in enumerate(fb):
            nz = np.flatnonzero(row)
            if len(nz) > 2:
                return None
            if len(nz) and (pick == 0 or len(nz) == 2):
                channel[k], weight[k] = nz[pick], row[nz[pick]]
        hit = channel >= 0
        if np.any(np.diff(channel[hit]) < 0):
            return None
        channels = np.unique(channel[hit])
        starts = np.array([np.flatnonzero(channel == c)[0] for c in channels])  # each channel's first bin
        parts.append((weight, starts, channels))
    return parts


def threads() -> int:
    """Threads the front end uses: ``OMP_NUM_THREADS`` when set (the rule torch follows too), else every CPU."""
    try:
        return max(1, int(os.environ.get("OMP_NUM_THREADS") or os.cpu_count() or 1))
    except ValueError:
        return os.cpu_count() or 1


@lru_cache(maxsize=1)
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(workers, thread_name_prefix="mfcc")


os.register_at_fork(after_in_child=_pool.cache_clear)  # a forked child has none of the parent's threads


def _parallel(fn, items: list, workers: int) -> list:
    """``[fn(i) for i in items]`` on ``workers`` threads (numpy and scipy release the GIL in their loops)."""
    if workers <= 1 or len(items) <= 1:
        return [fn(i) for i in items]
    return list(_pool(workers).map(fn, items))


@lru_cache(maxsize=8)
def _resampling_filter(up: int, down: int) -> np.ndarray:
    """The Kaiser-windowed low-pass that ``resample_poly`` designs for ``up / down`` (its defaults, float32
    as it makes it for float32 samples), kept so that each call does not redesign its
    ``20 * max(up, down) + 1`` taps."""
    from scipy.signal import firwin

    max_rate = max(up, down)
    return firwin(2 * 10 * max_rate + 1, 1.0 / max_rate, window=("kaiser", 5.0)).astype(np.float32)


def _reach(h: np.ndarray, up: int) -> int:
    """Input samples the resampling filter ``h`` sees each side of an output sample's centre."""
    return len(h) // (2 * up) + 2


def resample(samples: np.ndarray, rate: int, target: int, *, workers: int = 1) -> np.ndarray:
    """Polyphase resampling of mono float32 ``samples`` (n,) from ``rate`` to ``target`` Hz (scipy, Kaiser window).

    With ``workers`` > 1 the signal is cut into pieces that start on the filter's period (``down`` input
    samples, ``up`` output samples) with the filter's reach of overlap, so every output sample is computed
    from the same inputs with the same taps as in one piece: the result is the same.
    """
    if rate == target:
        return samples
    from scipy.signal import resample_poly

    g = gcd(int(rate), int(target))
    up, down = target // g, rate // g
    h = _resampling_filter(up, down)
    n_out = -(-len(samples) * up // down)  # ceil, as resample_poly
    periods = -(-len(samples) // down)
    piece = -(-periods // max(1, workers)) if len(samples) > 1 << 16 else periods  # in filter periods
    if workers <= 1 or piece >= periods:
        return resample_poly(samples, up, down, window=h).astype(np.float32)
    reach = _reach(h, up)
    margin = -(-reach // down) * down  # rounded up to whole periods, so each piece starts on the period

    def one(k: int) -> np.ndarray:
        a, b = k * piece * down, min(len(samples), (k + 1) * piece * down)
        lo, hi = max(0, a - margin), min(len(samples), b + margin)
        y = resample_poly(samples[lo:hi], up, down, window=h)
        skip = (a - lo) * up // down
        return y[skip: skip + (min(n_out, b * up // down) - a * up // down) if b < len(samples) else None]

    return np.concatenate(_parallel(one, list(range(-(-periods // piece))), workers)).astype(np.float32)[:n_out]


class StreamingResampler:
    """:func:`resample` of a sound arriving in chunks: each output sample once no later input can change it,
    equal (to float rounding) to that sample of :func:`resample` of the whole. It holds back only the
    filter's reach, under a millisecond at 44.1 or 48 kHz (a streaming resampler like soxr's holds back
    up to 40 ms, in blocks)."""

    def __init__(self, rate: int, target: int):
        g = gcd(int(rate), int(target))
        self.up, self.down = int(target) // g, int(rate) // g
        self._h = None if self.up == self.down else _resampling_filter(self.up, self.down)
        self.reach = 0 if self._h is None else _reach(self._h, self.up)
        self._buf = np.empty(0, np.float32)
        self._base = 0  # input index of _buf[0], a multiple of ``down``
        self.received = 0
        self.done = 0  # output samples returned so far

    def push(self, samples: np.ndarray, *, last: bool = False) -> np.ndarray:
        x = np.asarray(samples, np.float32).reshape(-1)
        self.received += len(x)
        if self._h is None:
            self.done += len(x)
            return x
        from scipy.signal import resample_poly

        self._buf = np.concatenate([self._buf, x])
        # output j is centred at input j * down / up and sees ``reach`` inputs each side
        final = -(-self.received * self.up // self.down) if last else \
            max(0, (self.received - self.reach) * self.up // self.down)
        if final <= self.done:
            return np.empty(0, np.float32)
        y = resample_poly(self._buf, self.up, self.down, window=self._h)
        first = self._base * self.up // self.down
        out = y[self.done - first:final - first].astype(np.float32)
        self.done = final
        keep = max(0, (final * self.down // self.up - self.reach) // self.down * self.down)  # next segment's start
        if keep > self._base:
            self._buf, self._base = self._buf[keep - self._base:], keep
        return out


def _mel_energies(frames: np.ndarray, window: np.ndarray, frontend: FrontEnd) -> np.ndarray:
    """(frames, n_mels) float32 filterbank energies of (frames, L) float32 samples: one batched real FFT."""
    from scipy.fft import rfft

    padded = np.zeros((len(frames), frontend.n_fft), np.float32)  # the FFT's zero-padding, written once
    np.multiply(frames, window, out=padded[:, : frames.shape[1]])
    spec = rfft(padded, axis=1, overwrite_x=True)  # (frames, n_fft/2+1) complex64
    v = spec.view(np.float32)  # real and imaginary parts side by side
    np.multiply(v, v, out=v)
    power = v[:, 0::2] + v[:, 1::2]  # |X|^2, (frames, n_fft/2+1)
    bands = _filterbank_bands(frontend)
    if bands is None:
        return power @ _filterbank(frontend)
    energies = np.zeros((len(frames), frontend.n_mels), np.float32)
    for weight, starts, channels in bands:
        energies[:, channels] += np.add.reduceat(power * weight, starts, axis=1)
    return energies


BLOCK_FRAMES = 128  # frames per FFT batch: its spectra (1 MB at 2048 points) stay in a core's cache


def check_audio(samples, rate) -> np.ndarray:
    """``samples`` as an array, refused (:class:`FrontEndError`, saying what came) unless it is mono or
    stereo audio, (n,) or (n, 1 or 2), at a positive ``rate``."""
    samples = np.asarray(samples)
    if samples.ndim == 2 and samples.shape[1] > 2:
        raise FrontEndError(f"audio must be mono or stereo, got {samples.shape[1]} channels")
    if samples.ndim not in (1, 2):
        raise FrontEndError(f"audio must be (samples,) or (samples, channels), got shape {samples.shape}")
    if not rate or rate <= 0:
        raise FrontEndError(f"rate={rate!r} must be positive")
    return samples


def mfcc(samples: np.ndarray, rate: int, *, frontend: FrontEnd = FrontEnd(), workers: int | None = None) -> np.ndarray:
    """Mel-frequency cepstral coefficients of a recording.

    Parameters
    ----------
    samples : np.ndarray [shape=(n,) or (n, channels)], float in [-1, 1]
        Mono or stereo audio (channels are averaged).
    rate : int > 0, Hz
        Sample rate of ``samples``; any rate, resampled to ``frontend.rate``.
    frontend : FrontEnd
        The analysis settings.
    workers : int >= 1, optional
        Threads; :func:`threads` when None. The result does not depend on it.

    Returns
    -------
    np.ndarray [shape=(n_mfcc_frames(n / rate, frontend), frontend.n_ceps)], float32
        Cepstra c0 .. c(n_ceps - 1); row ``i`` is centred at ``i * hop_ms`` ms.
    """
    samples = check_audio(samples, rate)
    workers = threads() if workers is None else int(workers)
    if workers < 1:
        raise FrontEndError(f"workers={workers} must be at least 1")
    n_frames = n_mfcc_frames(len(samples) / rate, frontend)
    x = resample(mono(samples).astype(np.float32), int(rate), frontend.rate, workers=workers)
    if frontend.preemphasis:
        x = np.concatenate([x[:1], x[1:] - np.float32(frontend.preemphasis) * x[:-1]])
    # Zero-pad so frame i (starting at i * hop in the padded signal) is centred at i * hop in the original.
    L, hop = frontend.frame_len, frontend.hop
    need = (n_frames - 1) * hop + L if n_frames else 0
    padded = np.zeros(max(need, L // 2 + len(x)), dtype=np.float32)
    padded[L // 2 : L // 2 + len(x)] = x
    frames = np.lib.stride_tricks.sliding_window_view(padded, L)[::hop][:n_frames]  # (frames, L)
    window = np.hamming(L).astype(np.float32)
    blocks = [(i, min(i + BLOCK_FRAMES, n_frames)) for i in range(0, n_frames, BLOCK_FRAMES)]
    energies = np.concatenate(_parallel(lambda ab: _mel_energies(frames[ab[0]:ab[1]], window, frontend),
                                        blocks, workers)) if blocks else np.zeros((0, frontend.n_mels), np.float32)
    log_e = np.log(np.maximum(energies, frontend.log_floor))
    from scipy.fft import dct

    ceps = dct(log_e, type=2, norm="ortho", axis=1)[:, : frontend.n_ceps]
    return np.ascontiguousarray(ceps, dtype=np.float32)
