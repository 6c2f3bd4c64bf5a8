"""The any-voice front end: which phone is being spoken, heard by a recogniser of many English voices.

The paper's MFCCs carry the talker as much as the speech: a network of one talker's cepstra, driven by
another voice, follows the lips worse than the sound's loudness does (``synthesis experiment voices``).
A recogniser trained on many speakers abstracts the talker away. PocketSphinx ships one
(``model/en-us/en-us``, with the phone language model ``en-us-phone.lm.bin`` for its allphone search), so
nothing is downloaded. Its allphone search gives the best phone sequence with the phones' frames, at
10 ms, on the MFCC frame grid; each frame becomes a one-hot vector over :data:`PHONES` (the corpus phone
set, ``sil`` for silence and PocketSphinx's noise fillers). Taylor et al. (2017) drive the same sliding
window with phones; here the phones are recognised, not given, so the window learns the recogniser's
confusions too (/p b m/ look alike, so those cost the lips little).

PocketSphinx's allphone search has no lattice to take posteriors from, so the vector is the one-best
phone's. Beside it goes the frame's **loudness**: its log energy (25 ms around the frame) in dB below a
running peak, which starts at a voice's usual level (``START_PEAK_DB``), rises at once to any louder frame
and falls ``PEAK_DECAY_DB`` a frame (never below ``MIN_PEAK_DB``), so that a voice's own level and the
microphone's gain drop out after a word or two; divided by 10 and clipped at -4 (40 dB down: silence).
The peak is causal, so the live page and ``predict`` agree. Streaming (:class:`StreamingPhones`) decodes as the sound comes and takes a frame's phone as
final ``SETTLE_MS`` behind the newest sound; the model's look-ahead includes it.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from synthesis.corpus import PHONE_SET, SILENCES

RATE = 16_000  # Hz: the acoustic model's rate
PHONES = tuple(sorted(PHONE_SET - set(SILENCES))) + ("sil",)
SETTLE_MS = 100.0  # streaming: a frame's phone is taken as final this far behind the newest sound
HOP = RATE // 100  # samples a frame, 10 ms
HALF = RATE // 80  # samples each side of a frame's centre that its loudness covers (12.5 ms)
PEAK_DECAY_DB = 0.02  # dB a frame (2 dB/s) the loudness's running peak falls by
START_PEAK_DB = -30.0  # dBFS: the running peak before any sound, a speaking voice's usual level
MIN_PEAK_DB = -50.0  # dBFS: the peak falls no lower, so that a long silence does not become loud
FLOOR = -4.0  # the loudness feature's floor (40 dB below the peak)


@dataclass(frozen=True)
class PhoneFrontEnd:
    """PocketSphinx allphone decoding into per-frame one-hot phones; stored in the model file."""

    lw: float = 2.0  # the phone language model's weight (PocketSphinx's ``lw``)
    frame_ms: float = 25.6  # PocketSphinx's analysis window, ms (its feat.params)
    kind: str = "phones"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PhoneFrontEnd":
        return cls(**d)

    @property
    def dims(self) -> int:
        """Columns a frame: one per phone, and the loudness."""
        return len(PHONES) + 1

    def decoder(self):
        import pocketsphinx

        path = os.path.join(pocketsphinx.get_model_path(), "en-us")
        return pocketsphinx.Decoder(hmm=os.path.join(path, "en-us"), allphone=os.path.join(path, "en-us-phone.lm.bin"),
                                    lm=None, lw=self.lw, samprate=RATE, bestpath=False, loglevel="FATAL")

    def features(self, audio: np.ndarray, rate: int, n_frames: int) -> np.ndarray:
        """(n_frames, dims) float32 at 100 Hz of mono ``audio`` at ``rate`` Hz: one-hot phones, then loudness."""
        x = to_16k(audio, rate)
        d = self.decoder()  # a fresh decoder: its cepstral mean would carry over from the last utterance
        d.start_utt()
        d.process_raw(pcm16(x), full_utt=True)
        d.end_utt()
        return np.concatenate([one_hot(d.seg(), n_frames), Loudness().frames(x, 0, n_frames)[:, None]], axis=1)


def to_16k(audio: np.ndarray, rate: int) -> np.ndarray:
    """Mono float audio at the acoustic model's rate (soxr, as :class:`StreamingPhones` resamples)."""
    import soxr

    x = np.asarray(audio, np.float32).reshape(-1)
    return x if rate == RATE else soxr.resample(x, int(rate), RATE).astype(np.float32)


def pcm16(x: np.ndarray) -> bytes:
    """16-bit PCM of float audio in [-1, 1]."""
    return (np.clip(x, -1, 1) * 32767).astype("<i2").tobytes()


def energy_db(x: np.ndarray, centres: np.ndarray, half: int) -> np.ndarray:
    """(frames,) dB of the mean square of ``x`` over ``centres ± half`` samples (clipped to the signal)."""
    c = np.concatenate([[0.0], np.cumsum(np.square(x, dtype=np.float64))])
    lo, hi = np.clip(centres - half, 0, len(x)), np.clip(centres + half, 0, len(x))
    return 10 * np.log10((c[hi] - c[lo]) / np.maximum(hi - lo, 1) + 1e-10)


class Loudness:
    """The loudness column (module docstring): frames in order, the running peak carried from call to call."""

    def __init__(self):
        self.peak = START_PEAK_DB

    def frames(self, x: np.ndarray, base: int, upto: int, first: int | None = None) -> np.ndarray:
        """Frames ``first`` (default 0) to ``upto`` of 16 kHz audio ``x`` whose sample 0 is ``base``."""
        first = 0 if first is None else first
        db = energy_db(x, np.arange(first, upto) * HOP - base, HALF)
        out = np.empty(len(db), np.float32)
        for i, e in enumerate(db):
            self.peak = max(e, self.peak - PEAK_DECAY_DB, MIN_PEAK_DB)
            out[i] = max((e - self.peak) / 10, FLOOR)
        return out


def _index(word: str) -> int:
    w = word.lower()
    return PHONES.index(w) if w in PHONES else PHONES.index("sil")


def one_hot(segments, n_frames: int) -> np.ndarray:
    """(n_frames, len(PHONES)) from PocketSphinx segments (``word``, ``start_frame``, ``end_frame``); frames
    no segment covers are ``sil``."""
    out = np.zeros((n_frames, len(PHONES)), np.float32)
    covered = np.zeros(n_frames, bool)
    for s in segments or []:
        a, b = max(0, s.start_frame), min(n_frames, s.end_frame + 1)
        if b > a:
            out[a:b, _index(s.word)] = 1
            covered[a:b] = True
    out[~covered, PHONES.index("sil")] = 1
    return out


class StreamingPhones:
    """Input frames of sound arriving in chunks, as :class:`synthesis.models.swdnn.StreamingMFCC` gives
    cepstra: frame ``i`` is returned once the sound reaches ``SETTLE_MS`` past its window, its phone then
    taken from the decoder's best path so far; :meth:`finish` gives the rest from the final path."""

    def __init__(self, rate: int, frontend: PhoneFrontEnd):
        import soxr

        self.rate, self.fe = int(rate), frontend
        self._decoder = frontend.decoder()
        self._decoder.start_utt()
        self._resampler = None if self.rate == RATE else soxr.ResampleStream(self.rate, RATE, 1, dtype="float32")
        self._loudness = Loudness()
        self._x = np.empty(0, np.float32)  # 16 kHz audio from sample _base on: what later loudness windows need
        self._base = 0
        self.received = 0  # input samples so far
        self.emitted = 0  # frames returned so far

    def _decode(self, samples: np.ndarray, *, last: bool) -> None:
        x = np.asarray(samples, np.float32).reshape(-1)
        self.received += len(x)
        if self._resampler is not None:
            x = self._resampler.resample_chunk(x, last=last).astype(np.float32)
        if len(x):
            self._decoder.process_raw(pcm16(x), full_utt=False)
            self._x = np.concatenate([self._x, x])

    def _frames(self, segments, upto: int) -> np.ndarray:
        phones = one_hot(segments, upto)[self.emitted:]
        loud = self._loudness.frames(self._x, self._base, upto, self.emitted)
        self.emitted = upto
        keep = max(0, upto * HOP - HALF - self._base)  # samples no later frame's window reaches back to
        self._x, self._base = self._x[keep:], self._base + keep
        return np.concatenate([phones, loud[:, None]], axis=1)

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Next chunk, (n,) mono; returns the frames now final, (m, dims)."""
        self._decode(samples, last=False)
        ready = int(np.floor((self.received / self.rate * 1000 - self.fe.frame_ms - SETTLE_MS) / 10)) + 1
        if ready <= self.emitted:
            return np.empty((0, self.fe.dims), np.float32)
        return self._frames(self._decoder.seg(), ready)

    def finish(self) -> np.ndarray:
        """The remaining frames, up to ``n_mfcc_frames(duration)``, from the final best path."""
        from synthesis.features.mfcc import n_mfcc_frames

        self._decode(np.empty(0, np.float32), last=True)
        self._decoder.end_utt()
        total = n_mfcc_frames(self.received / self.rate)
        if total <= self.emitted:
            return np.empty((0, self.fe.dims), np.float32)
        return self._frames(self._decoder.seg(), total)


# --------------------------------------------------------------------------------------------- corpus
FILE = "heard_phones.npy"  # per utterance: (n_mfcc_frames, len(PHONES)) float32, the front end's frames
MANIFEST = "heard_phones.json"  # at the corpus root: the front end they were made with

_WORKER: dict = {}


def _init_worker(root: str, frontend: dict) -> None:
    from synthesis.corpus import Corpus

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER.update(corpus=Corpus(root), fe=PhoneFrontEnd.from_dict(frontend))


def _one(utt: str) -> str:
    from synthesis.features.mfcc import n_mfcc_frames
    from synthesis.media import atomic_path, mono

    c, fe = _WORKER["corpus"], _WORKER["fe"]
    audio, rate = c.audio(utt)
    x = fe.features(mono(audio), rate, n_mfcc_frames(len(audio) / rate))
    with atomic_path(c.path(utt, FILE), suffix=".npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, x)
    return utt


def corpus_phone_frames(corpus, frontend: PhoneFrontEnd, *, splits=("train", "val"), workers: int = 2,
                        progress: bool = True) -> None:
    """Write :data:`FILE` for every utterance of ``splits`` that lacks one (all again if the front end
    changed), with a progress bar; an interrupted run resumes."""
    import json
    import sys

    from tqdm import tqdm

    from synthesis.media import atomic_path
    from synthesis.workers import worker_results

    manifest = corpus.root / MANIFEST
    settings = frontend.to_dict()
    same = manifest.is_file() and json.loads(manifest.read_text()) == settings
    utts = [u for split in splits for u in corpus.ids(split)]
    todo = [u for u in utts if not (same and corpus.path(u, FILE).is_file())]
    with atomic_path(manifest) as tmp:
        Path(tmp).write_text(json.dumps(settings))
    bar = tqdm(total=len(utts), initial=len(utts) - len(todo), unit="utt", desc="phones heard", disable=not progress,
               file=sys.stderr)
    try:
        with worker_results(_one, todo, workers=max(1, workers), initializer=_init_worker,
                            initargs=(str(corpus.root), settings)) as results:
            for _ in results:
                bar.update(1)
    finally:
        bar.close()
