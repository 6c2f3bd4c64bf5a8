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
phone's. Streaming (:class:`StreamingPhones`) decodes as the sound comes and takes a frame's phone as
final ``SETTLE_MS`` behind the newest sound; the model's look-ahead includes it.
"""
from __future__ import annotations

import os
from dataclasses import asdict, dataclass

import numpy as np

from synthesis.corpus import PHONE_SET, SILENCES

RATE = 16_000  # Hz: the acoustic model's rate
PHONES = tuple(sorted(PHONE_SET - set(SILENCES))) + ("sil",)
SETTLE_MS = 100.0  # streaming: a frame's phone is taken as final this far behind the newest sound


class PhoneError(ValueError):
    """Audio the phone front end cannot use; the message says what was expected."""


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
        return len(PHONES)

    def decoder(self):
        import pocketsphinx

        path = os.path.join(pocketsphinx.get_model_path(), "en-us")
        return pocketsphinx.Decoder(hmm=os.path.join(path, "en-us"), allphone=os.path.join(path, "en-us-phone.lm.bin"),
                                    lm=None, lw=self.lw, samprate=RATE, bestpath=False, loglevel="FATAL")

    def features(self, audio: np.ndarray, rate: int, n_frames: int) -> np.ndarray:
        """(n_frames, len(PHONES)) float32 one-hot phones at 100 Hz of mono ``audio`` at ``rate`` Hz."""
        d = self.decoder()  # a fresh decoder: its cepstral mean would carry over from the last utterance
        d.start_utt()
        d.process_raw(pcm16(audio, rate), full_utt=True)
        d.end_utt()
        return one_hot(d.seg(), n_frames)


def pcm16(audio: np.ndarray, rate: int) -> bytes:
    """16 kHz 16-bit mono PCM of float audio in [-1, 1]."""
    from synthesis.features.mfcc import resample

    x = np.asarray(audio, np.float32).reshape(-1)
    if rate != RATE:
        x = resample(x, int(rate), RATE)
    return (np.clip(x, -1, 1) * 32767).astype("<i2").tobytes()


def _index(word: str) -> int:
    w = word.lower()
    return PHONES.index(w) if w in PHONES else PHONES.index("sil")


def one_hot(segments, n_frames: int, *, upto: int | None = None) -> np.ndarray:
    """(n_frames, len(PHONES)) from PocketSphinx segments (``word``, ``start_frame``, ``end_frame``); frames
    no segment covers are ``sil``; only frames below ``upto`` are filled when given."""
    out = np.zeros((n_frames, len(PHONES)), np.float32)
    covered = np.zeros(n_frames, bool)
    for s in segments or []:
        a, b = max(0, s.start_frame), min(n_frames, s.end_frame + 1, upto if upto is not None else n_frames)
        if b > a:
            out[a:b, _index(s.word)] = 1
            covered[a:b] = True
    out[~covered, PHONES.index("sil")] = 1
    return out


class StreamingPhones:
    """One-hot phone frames of sound arriving in chunks: frame ``i`` is returned once the sound reaches
    ``SETTLE_MS`` past its window, its phone then taken from the decoder's best path so far."""

    def __init__(self, rate: int, frontend: PhoneFrontEnd):
        import soxr

        self.rate, self.fe = int(rate), frontend
        self._decoder = frontend.decoder()
        self._decoder.start_utt()
        self._resampler = None if self.rate == RATE else soxr.ResampleStream(self.rate, RATE, 1, dtype="float32")
        self.received = 0  # 16 kHz samples so far
        self.emitted = 0

    def push(self, samples: np.ndarray, *, last: bool = False) -> np.ndarray:
        x = np.asarray(samples, np.float32).reshape(-1)
        if self._resampler is not None:
            x = self._resampler.resample_chunk(x, last=last)
        if len(x):
            self._decoder.process_raw((np.clip(x, -1, 1) * 32767).astype("<i2").tobytes(), full_utt=False)
            self.received += len(x)
        ready = int(np.floor((self.received / RATE * 1000 - self.fe.frame_ms - SETTLE_MS) / 10)) + 1
        if ready <= self.emitted:
            return np.empty((0, len(PHONES)), np.float32)
        frames = one_hot(self._decoder.seg(), ready)[self.emitted:]
        self.emitted = ready
        return frames

    def finish(self, n_frames: int) -> np.ndarray:
        """The remaining frames up to ``n_frames`` in all, from the final best path."""
        self.push(np.empty(0, np.float32), last=True)
        self._decoder.end_utt()
        if n_frames <= self.emitted:
            return np.empty((0, len(PHONES)), np.float32)
        frames = one_hot(self._decoder.seg(), n_frames)[self.emitted:]
        self.emitted = n_frames
        return frames
