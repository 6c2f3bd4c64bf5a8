"""Phone posteriors from PocketSphinx's shipped acoustic model of many English voices, frame by frame.

PocketSphinx's Python API decodes, but does not give the acoustic model's scores. Its ``en-us`` model is
small and in documented files, so this module reads them and scores each 10 ms frame itself, with numpy:

- ``feat.params``' front end: 16 kHz, 25.6 ms Hamming windows, pre-emphasis 0.97, 25 mel filters of unit
  area from 130 to 6800 Hz, natural log, an orthonormal DCT-II to 13 cepstra, sinusoidal lifter 22; then
  ``1s_c_d_dd``: the cepstra, their deltas (``c[t+2] - c[t-2]``) and delta-deltas, in three streams.
  Fed back through ``Decoder.process_cep``, these cepstra decode to the phones PocketSphinx hears from the
  sound itself (the spectral noise removal of its front end is left out).
- The cepstral mean is removed **causally**, so that a stream and a file agree: a running mean that
  starts from a typical voice's (``CMN_START``, worth ``CMN_PRIOR`` frames) and forgets beyond
  ``CMN_WINDOW`` frames. On 26 test sentences of two talkers this agrees with the alignment as often as the
  whole utterance's mean does.
- ``mdef`` (binary), ``means`` and ``variances`` (s3 format) and ``sendump`` (quantised mixture weights):
  a phonetically tied mixture model: each of 42 base phones has a codebook of 128 diagonal Gaussians a
  stream, shared by its 5,126 context-dependent senones' weights.
- A phone's score in a frame is its best senone's log likelihood (any context, any state); the posterior
  is their softmax, the phones equally likely beforehand, at ``scale`` (an acoustic scale below 1 softens
  the near-certain posteriors of 39-dimensional Gaussians).

The model is read once a process (about 0.1 s). It scores in float32: the posteriors move by under 1e-5
against float64, and a second of sound costs 0.03 s of CPU here in one piece, 0.16 s streamed in 20 ms chunks
(``python -m synthesis bench live`` with an any-voice model).
"""
from __future__ import annotations

import os
import struct
from functools import lru_cache
from pathlib import Path

import numpy as np

RATE = 16_000
HOP = 160  # samples a frame (10 ms)
WINDOW = 410  # samples an analysis window (feat.params' default -wlen 0.025625)
NFFT = 512
N_CEPS = 13
CONTEXT = 3  # frames each side the delta-deltas need
CMN_START = np.array([45, 1, 1, 12, 1, 2, -3, 1, -1, 0, 2, -4, 1], np.float64)  # a voice's cepstral mean
CMN_PRIOR = 200  # frames the starting mean counts for
CMN_WINDOW = 500  # frames the running mean remembers
LOG_FLOOR = 1e-4  # added to the mel energies before the log, as PocketSphinx does
VAR_FLOOR = 1e-4  # PocketSphinx's -varfloor


class AcousticModelError(RuntimeError):
    """The shipped acoustic model's files are missing or not in the format this reader knows."""


def model_dir() -> Path:
    import pocketsphinx

    return Path(pocketsphinx.get_model_path()) / "en-us" / "en-us"


# ------------------------------------------------------------------------------------------- front end
def _mel(f):
    return 2595 * np.log10(1 + np.asarray(f, np.float64) / 700)


def _mel_inverse(m):
    return 700 * (10 ** (np.asarray(m, np.float64) / 2595) - 1)


@lru_cache(maxsize=1)
def _front_end() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the filterbank (NFFT/2+1, 25), the Hamming window, the DCT with the lifter folded in (13, 25))."""
    n_filt, low, high = 25, 130.0, 6800.0
    step = RATE / NFFT
    mel_low, width = _mel(low), (_mel(high) - _mel(low)) / (n_filt + 1)
    hz = np.arange(NFFT // 2 + 1) * step
    bank = np.zeros((len(hz), n_filt))
    for i in range(n_filt):
        left, centre, right = (np.floor(_mel_inverse((i + j) * width + mel_low) / step + 0.5) * step for j in range(3))
        up, down = (hz - left) / (centre - left), (right - hz) / (right - centre)
        inside = (hz >= left) & (hz <= right)
        bank[inside, i] = np.minimum(up, down)[inside] * 2 / (right - left)
    hamming = 0.54 - 0.46 * np.cos(2 * np.pi * np.arange(WINDOW) / (WINDOW - 1))
    k = np.arange(N_CEPS)[:, None]
    dct = np.cos(np.pi / n_filt * k * (np.arange(n_filt)[None, :] + 0.5)) * np.sqrt(2 / n_filt)
    dct[0] = np.sqrt(1 / n_filt)
    lifter = 1 + 22 / 2 * np.sin(np.arange(N_CEPS) * np.pi / 22)
    return bank, hamming, dct * lifter[:, None]


def n_frames(n_samples: int) -> int:
    """Frames PocketSphinx's front end makes of ``n_samples``: windows that fit, and at least one."""
    return 1 + max(0, n_samples - WINDOW) // HOP


def cepstra(x: np.ndarray, first: int = 0, upto: int | None = None, *, base: int = 0) -> np.ndarray:
    """(frames, 13) cepstra of 16 kHz float audio ``x`` whose sample 0 is sample ``base`` of the sound, for
    frames ``first`` to ``upto`` (default: every whole window; a window past the end is zero-padded).
    Frame ``i``'s window starts at sample ``i * HOP``; its pre-emphasis starts from the sample before."""
    bank, hamming, dct = _front_end()
    s = np.round(np.clip(np.asarray(x, np.float64), -1, 1) * 32767)
    upto = n_frames(base + len(s)) if upto is None else upto
    if upto <= first:
        return np.empty((0, N_CEPS))
    starts = np.arange(first, upto) * HOP - base
    if first > 0 and starts[0] < 1:  # its pre-emphasis needs the sample before its window
        raise ValueError(f"frame {first} needs sample {first * HOP - 1}, but the audio starts at {base}")
    padded = np.concatenate([[0.0], s, np.zeros(WINDOW)])  # padded[j + 1] = s[j]; s[-1] = 0 for frame 0
    idx = starts[:, None] + np.arange(WINDOW)[None, :] + 1
    frames = padded[idx]
    previous = padded[starts]
    emphasised = np.concatenate([frames[:, :1] - 0.97 * previous[:, None], frames[:, 1:] - 0.97 * frames[:, :-1]], 1)
    power = np.abs(np.fft.rfft(emphasised * hamming, NFFT)) ** 2
    return np.log(power @ bank + LOG_FLOOR) @ dct.T


class CausalMean:
    """The running cepstral mean (module docstring), carried from call to call."""

    def __init__(self):
        self.total, self.count = CMN_START * CMN_PRIOR, float(CMN_PRIOR)

    def remove(self, c: np.ndarray) -> np.ndarray:
        out = np.empty_like(c)
        for t, row in enumerate(c):
            self.total = self.total + row
            self.count += 1
            if self.count > CMN_WINDOW:
                self.total *= CMN_WINDOW / self.count
                self.count = CMN_WINDOW
            out[t] = row - self.total / self.count
        return out


def streams(c: np.ndarray) -> list[np.ndarray]:
    """The three streams of ``1s_c_d_dd`` for the middle frames of ``c``, which holds ``CONTEXT`` frames
    more at each end: (cepstra, deltas, delta-deltas), each (len(c) - 2 * CONTEXT, 13)."""
    t = len(c) - 2 * CONTEXT
    mid = slice(CONTEXT, CONTEXT + t)
    delta = c[CONTEXT + 2:CONTEXT + 2 + t] - c[CONTEXT - 2:CONTEXT - 2 + t]
    accel = (c[CONTEXT + 3:CONTEXT + 3 + t] - c[CONTEXT - 1:CONTEXT - 1 + t]) \
        - (c[CONTEXT + 1:CONTEXT + 1 + t] - c[CONTEXT - 3:CONTEXT - 3 + t])
    return [c[mid], delta, accel]


# ------------------------------------------------------------------------------------------- the model
class AcousticModel:
    """The shipped model's base phones and, per frame, their best senones' log likelihoods."""

    def __init__(self, root: str | os.PathLike | None = None):
        root = Path(root) if root is not None else model_dir()
        self.root = root
        self.phones, self.sen2phone = _read_mdef(root / "mdef")
        self.means, self.vars = _read_gauden(root / "means"), _read_gauden(root / "variances")
        self.log_weights = _read_sendump(root / "sendump", n_senones=len(self.sen2phone))  # (3, 128, n_sen)
        n_phone, n_stream, n_density, dim = self.means.shape
        if self.vars.shape != self.means.shape or n_phone != len(self.phones) or n_stream != 3 or dim != N_CEPS \
                or self.log_weights.shape[:2] != (n_stream, n_density):
            raise AcousticModelError(f"{root}: means {self.means.shape}, variances {self.vars.shape} and mixture "
                                     f"weights {self.log_weights.shape} do not fit {len(self.phones)} phones of "
                                     f"3 streams of {N_CEPS}")
        dead = (self.vars == 0).all(-1)  # densities training never used
        var = np.maximum(self.vars.astype(np.float64), VAR_FLOOR)
        const = -0.5 * (dim * np.log(2 * np.pi) + np.log(var).sum(-1) + (self.means ** 2 / var).sum(-1))
        const = np.where(dead, -np.inf, const)  # (phones, 3, 128)
        # scored in float32, twice as fast as float64; the posteriors move by under 1e-5
        self._inv = [np.ascontiguousarray((1 / var[:, f]).reshape(-1, dim).T, np.float32) for f in range(n_stream)]
        self._mu_inv = [np.ascontiguousarray((self.means[:, f] / var[:, f]).reshape(-1, dim).T, np.float32)
                        for f in range(n_stream)]
        self._const = [const[:, f].reshape(-1).astype(np.float32) for f in range(n_stream)]
        # the senones in the order of their base phones: phone p's are columns _starts[p] to _starts[p + 1]
        groups = [np.flatnonzero(self.sen2phone == p) for p in range(n_phone)]
        self._starts = np.cumsum([0] + [len(g) for g in groups])
        self._weights = [[np.exp(self.log_weights[f][:, g]).astype(np.float32) for g in groups]
                         for f in range(n_stream)]
        self._owner = np.repeat(np.arange(n_phone), np.diff(self._starts))  # each column's base phone

    def phone_scores(self, feats: list[np.ndarray]) -> np.ndarray:
        """(frames, phones): each base phone's best senone log likelihood, from the three streams."""
        n = len(feats[0])
        n_phone = len(self.phones)
        if n == 0:
            return np.empty((0, n_phone))
        total = np.zeros((n, self._starts[-1]), np.float32)
        mixed = np.empty_like(total)  # each senone's weighted density sum, under its phone's best density
        for f, x in enumerate(feats):
            x = np.asarray(x, np.float32)
            ll = (self._const[f] - 0.5 * ((x ** 2) @ self._inv[f]) + x @ self._mu_inv[f]).reshape(n, n_phone, -1)
            top = ll.max(-1)
            dens = np.exp(ll - top[:, :, None])
            for p in range(n_phone):
                np.matmul(dens[:, p], self._weights[f][p], out=mixed[:, self._starts[p]:self._starts[p + 1]])
            total += np.log(mixed + 1e-30) + top[:, self._owner]
        return np.maximum.reduceat(total, self._starts[:-1], axis=1).astype(np.float64)


@lru_cache(maxsize=1)
def shipped_model() -> AcousticModel:
    return AcousticModel()


def _header_end(data: bytes, path: Path) -> int:
    i = data.find(b"endhdr\n")
    if not data.startswith(b"s3\n") or i < 0:
        raise AcousticModelError(f"{path}: not an s3 parameter file")
    return i + len("endhdr\n")


def _read_gauden(path: Path) -> np.ndarray:
    """(codebooks, streams, densities, 13) float32 of an s3 ``means`` or ``variances`` file."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AcousticModelError(f"{path}: {exc.strerror}") from None
    o = _header_end(data, path)
    magic, n_cb, n_feat, n_den = struct.unpack("<4i", data[o:o + 16])
    if magic != 0x11223344:
        raise AcousticModelError(f"{path}: byte order mark {magic:#x}, expected little-endian 0x11223344")
    o += 16
    lens = struct.unpack(f"<{n_feat}i", data[o:o + 4 * n_feat])
    o += 4 * n_feat
    (total,) = struct.unpack("<i", data[o:o + 4])
    if set(lens) != {N_CEPS} or total != n_cb * n_den * sum(lens):
        raise AcousticModelError(f"{path}: streams of {lens} and {total} values; expected streams of {N_CEPS}")
    return np.frombuffer(data, "<f4", count=total, offset=o + 4).reshape(n_cb, n_feat, n_den, N_CEPS)


def _read_sendump(path: Path, *, n_senones: int) -> np.ndarray:
    """(streams, codewords, senones) natural-log mixture weights of a PocketSphinx ``sendump``: bytes that
    are ``-log_1.0001(w) >> 10``."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AcousticModelError(f"{path}: {exc.strerror}") from None
    o, fields = 0, {}
    while True:
        (n,) = struct.unpack("<i", data[o:o + 4])
        o += 4
        if n == 0:
            break
        if not 0 < n < 4096:
            raise AcousticModelError(f"{path}: a header string of {n} bytes; not a sendump")
        key, _, value = data[o:o + n].rstrip(b"\0").decode("ascii", "replace").partition(" ")
        fields[key] = value
        o += n
    n_code, n_sen = struct.unpack("<2i", data[o:o + 8])
    o += 8
    n_feat = int(fields.get("feature_count", 0))
    if fields.get("cluster_count") != "0" or n_sen != n_senones or len(data) - o != n_feat * n_code * n_sen:
        raise AcousticModelError(f"{path}: {n_feat} streams of {n_code} codewords for {n_sen} senones "
                                 f"(cluster_count {fields.get('cluster_count')}); expected {n_senones} senones, "
                                 f"unclustered")
    raw = np.frombuffer(data, np.uint8, offset=o).reshape(n_feat, n_code, n_sen)
    return -(raw.astype(np.float64) * 1024) * np.log(1.0001)


def _read_mdef(path: Path) -> tuple[list[str], np.ndarray]:
    """(the base phones, (senones,) the base phone of each senone) of a binary ``mdef``."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise AcousticModelError(f"{path}: {exc.strerror}") from None
    if data[:4] != b"BMDF":
        raise AcousticModelError(f"{path}: not a binary model definition (BMDF)")
    (n_doc,) = struct.unpack("<i", data[8:12])
    o = 12 + n_doc
    n_ci, n_phone, n_emit, _, n_sen, _, n_sseq, _, n_tree, _ = struct.unpack("<10i", data[o:o + 40])
    o += 40
    names = []
    for _ in range(n_ci):
        end = data.index(b"\0", o)
        names.append(data[o:end].decode("ascii"))
        o = end + 1
    o = (o + 3) // 4 * 4
    tree = np.frombuffer(data, [("ctx", "<i2"), ("n_down", "<i2"), ("down", "<i4")], count=n_tree, offset=o)
    o += 8 * n_tree
    phones = np.frombuffer(data, [("ssid", "<i4"), ("tmat", "<i4"), ("attr", "i1", 4)], count=n_phone, offset=o)
    o += 12 * n_phone + 4  # then the count of senone sequences
    sseq = np.frombuffer(data, "<i2", count=n_sseq * n_emit, offset=o).reshape(n_sseq, n_emit)
    sen2phone = np.full(n_sen, -1)
    for p in range(n_ci):
        sen2phone[sseq[phones["ssid"][p]]] = p
    # the tree: word position, then base phone, left and right context; its leaves are phones
    stack = [(i, 0, -1) for i in range(int(tree[0]["down"]))]
    while stack:
        i, depth, base = stack.pop()
        node = tree[i]
        base = int(node["ctx"]) if depth == 1 else base
        if depth == 3:
            sen2phone[sseq[phones["ssid"][node["down"]]]] = base
        else:
            stack.extend((c, depth + 1, base) for c in range(node["down"], node["down"] + node["n_down"]))
    if (sen2phone < 0).any() or sseq.max() >= n_sen:
        raise AcousticModelError(f"{path}: {int((sen2phone < 0).sum())} senones belong to no phone")
    return names, sen2phone
