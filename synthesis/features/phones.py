"""The any-voice front end: which phone is being spoken, heard by a recogniser of many English voices.

The paper's MFCCs carry the talker as much as the speech: a network of one talker's cepstra, driven by
another voice, follows the lips worse than the sound's loudness does (``synthesis experiment voices``).
A recogniser trained on many speakers abstracts the talker away. PocketSphinx ships one (``en-us``), so
nothing is downloaded; :mod:`synthesis.features.acoustic` scores its acoustic model frame by frame, and
:class:`PosteriorFrontEnd` turns the scores into a **phonetic posteriorgram**: per 10 ms frame, on the MFCC
frame grid, how likely each of :data:`PHONES` is (the corpus phone set, ``sil`` for silence and
PocketSphinx's noise models), as Huang et al. (2020) drive a face with a recogniser's posteriors.

**Trained on what was said.** A network trained on one talker's posteriors learns the recogniser's
errors on that voice too, and another voice is misheard otherwise. So in
training each frame's phones are ``said`` parts the phone the corpus's alignment (``phones.lab``) says was
spoken, one-hot, as Taylor et al. (2017) train on phone labels, and the rest the posteriors heard; driven,
the posteriors alone. Measured in docs/swdnn.md: trained on the posteriors alone, the demo talker's face
follows GRID's voice at r 0.30; on the alignment alone 0.56; half and half 0.56, and its own voice better.

Beside the phones goes the frame's **loudness**: its log energy (25 ms around the frame) in dB below a
running peak, which starts at a voice's usual level (``START_PEAK_DB``), rises at once to any louder frame
and falls ``PEAK_DECAY_DB`` a frame (never below ``MIN_PEAK_DB``), so that a voice's own level and the
microphone's gain drop out after a word or two; divided by 10 and clipped at -4 (40 dB down: silence).
The peak and the cepstral mean are causal, so the live page (:class:`StreamingPosteriors`) and ``predict``
give the same frames.

A front end with a ``talker`` model (an any-voice model's, :mod:`synthesis.features.talker`) adds a last
column, as causal: how sure it is that the voice is the training talker's, 0 to 1, the weight of that
talker's own network (``TwoVoices`` in :mod:`synthesis.models.swdnn`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from synthesis.corpus import PHONE_SET, SILENCES
from synthesis.features import acoustic
from synthesis.features.talker import TalkerGate, TalkerModel, is_speech

RATE = acoustic.RATE  # Hz: the acoustic model's rate
PHONES = tuple(sorted(PHONE_SET - set(SILENCES))) + ("sil",)
HOP = RATE // 100  # samples a frame, 10 ms
HALF = RATE // 80  # samples each side of a frame's centre that its loudness covers (12.5 ms)
PEAK_DECAY_DB = 0.02  # dB a frame (2 dB/s) the loudness's running peak falls by
START_PEAK_DB = -30.0  # dBFS: the running peak before any sound, a speaking voice's usual level
MIN_PEAK_DB = -50.0  # dBFS: the peak falls no lower, so that a long silence does not become loud
FLOOR = -4.0  # the loudness feature's floor (40 dB below the peak)
RESAMPLER_MS = 1.0  # what the streaming resampler holds back at 44.1 or 48 kHz: its filter's reach, 0.7 ms


@dataclass(frozen=True)
class PosteriorFrontEnd:
    """Phone posteriors a frame from PocketSphinx's acoustic model (:mod:`synthesis.features.acoustic`),
    summed onto :data:`PHONES` (its silence and noise models onto ``sil``), and the loudness column; with a
    ``talker`` model, a last column: how sure :mod:`synthesis.features.talker` is that this is that talker."""

    scale: float = 1.0  # the acoustic scale of the softmax
    said: float = 0.5  # training: the weight of the alignment's phone against the posteriors heard
    frame_ms: float = 1000 * acoustic.WINDOW / acoustic.RATE
    kind: str = "ppg"
    talker: TalkerModel | None = None

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k != "talker"}
        return d if self.talker is None else {**d, "talker": self.talker.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "PosteriorFrontEnd":
        talker = d.get("talker")
        return cls(**{**d, "talker": None if talker is None else TalkerModel.from_dict(talker)})

    @property
    def dims(self) -> int:
        return len(PHONES) + 1 + (self.talker is not None)

    @property
    def analysis_ms(self) -> float:
        """Sound past a frame's time that its row needs: its window, the delta-deltas' frames ahead, and what
        the streaming resampler to 16 kHz holds back (the live page sends 44.1 or 48 kHz)."""
        return self.frame_ms + 10 * acoustic.CONTEXT + RESAMPLER_MS

    def stream(self, rate: int) -> "StreamingPosteriors":
        return StreamingPosteriors(rate, self)

    def scored(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Of mean-removed cepstra ``c`` with CONTEXT frames more each end, for the len(c) - 2 * CONTEXT frames
        between: (posteriors (n, len(PHONES)), the best senone's log likelihood (n,), the streams (n, 39))."""
        streams = acoustic.streams(c)
        scores = acoustic.shipped_model().phone_scores(streams)
        best = scores.max(1, keepdims=True)
        p = np.exp((scores - best) * self.scale)
        return (p / p.sum(1, keepdims=True)) @ _phone_map(), best[:, 0], np.concatenate(streams, axis=1)

    def rows(self, c: np.ndarray, n_rows: int, loud: np.ndarray, gate: TalkerGate | None) -> np.ndarray:
        """``len(loud)`` output rows, the first ``n_rows`` of them those of cepstra ``c`` (with their context;
        the rest are past the sound's last window), whose loudness column is ``loud``."""
        if n_rows > 0:
            p, best, streams = self.scored(c[:n_rows + 2 * acoustic.CONTEXT])
        else:
            p, best, streams = np.empty((0, len(PHONES))), np.empty(0), np.empty((0, 3 * acoustic.N_CEPS))
        columns = [_fit(p, len(loud)), loud[:, None]]
        if gate is not None:
            w = gate.frames(gate.model.scores(streams, best), is_speech(loud[:n_rows]))
            columns.append(np.concatenate([w, np.full(len(loud) - len(w), gate.weight(), np.float32)])[:, None])
        return np.concatenate(columns, axis=1).astype(np.float32)

    def features(self, audio: np.ndarray, rate: int, n_frames: int) -> np.ndarray:
        """(n_frames, dims) float32 at 100 Hz of mono ``audio`` at ``rate`` Hz: posteriors, loudness (and the
        talker gate's weight)."""
        x = to_16k(audio, rate)
        c = _cepstra(x)
        loud = Loudness().frames(x, 0, n_frames)
        return self.rows(c, min(len(c) - 2 * acoustic.CONTEXT, n_frames), loud,
                         None if self.talker is None else self.talker.gate())

    def talker_frames(self, audio: np.ndarray, rate: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :class:`synthesis.features.talker.TalkerModel` is fitted on, for every frame of the sound:
        (the acoustic model's streams (n, 39), its best senone's log likelihood (n,), speech (n,) bool)."""
        x = to_16k(audio, rate)
        _, best, streams = self.scored(_cepstra(x))
        return streams, best, is_speech(Loudness().frames(x, 0, len(best)))

    def training_frames(self, audio: np.ndarray, rate: int, n_frames: int, phones) -> np.ndarray:
        """:meth:`features` with the phones ``said`` parts those of the alignment ``phones`` (``Phone``s)."""
        x = self.features(audio, rate, n_frames)
        n = len(PHONES)
        x[:, :n] = self.said * aligned(phones, n_frames) + (1 - self.said) * x[:, :n]
        return x


def _cepstra(x: np.ndarray) -> np.ndarray:
    """The mean-removed cepstra of the whole 16 kHz sound ``x``, its first and last repeated CONTEXT times."""
    c = acoustic.CausalMean().remove(acoustic.cepstra(x))
    k = acoustic.CONTEXT
    return np.concatenate([np.repeat(c[:1], k, 0), c, np.repeat(c[-1:], k, 0)])


@lru_cache(maxsize=1)
def _phone_map() -> np.ndarray:
    """(the acoustic model's phones, len(PHONES)): which of ours each of its phones is."""
    names = acoustic.shipped_model().phones
    m = np.zeros((len(names), len(PHONES)))
    for i, name in enumerate(names):
        m[i, _index(name)] = 1
    return m


def _fit(p: np.ndarray, n_frames: int) -> np.ndarray:
    """``n_frames`` rows of posteriors ``p``: those past its last row (the sound's last window) are silence."""
    out = np.zeros((n_frames, len(PHONES)))
    out[:, PHONES.index("sil")] = 1
    out[:min(n_frames, len(p))] = p[:n_frames]
    return out


def _index(word: str) -> int:
    w = word.lower()
    return PHONES.index(w) if w in PHONES else PHONES.index("sil")


def aligned(phones, n_frames: int) -> np.ndarray:
    """(n_frames, len(PHONES)) one-hot of an alignment's phones at 100 Hz; frames it does not cover are ``sil``."""
    out = np.zeros((n_frames, len(PHONES)), np.float32)
    out[:, PHONES.index("sil")] = 1
    for ph in phones:
        a, b = max(0, int(round(ph.start * 100))), min(n_frames, int(round(ph.end * 100)))
        if b > a:
            out[a:b] = 0
            out[a:b, _index(ph.label)] = 1
    return out


def to_16k(audio: np.ndarray, rate: int) -> np.ndarray:
    """Mono float audio at the acoustic model's rate (:func:`synthesis.features.mfcc.resample`, whose
    :class:`~synthesis.features.mfcc.StreamingResampler` :class:`StreamingPosteriors` uses)."""
    from synthesis.features.mfcc import resample

    return resample(np.asarray(audio, np.float32).reshape(-1), int(rate), RATE)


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


class StreamingPosteriors:
    """:class:`PosteriorFrontEnd`'s frames of sound arriving in chunks, equal to the offline frames: frame ``i``
    is returned once the sound covers the window of frame ``i + CONTEXT``; :meth:`finish` gives the rest."""

    def __init__(self, rate: int, frontend: PosteriorFrontEnd):
        from synthesis.features.mfcc import StreamingResampler

        self.rate, self.fe = int(rate), frontend
        self._resampler = StreamingResampler(self.rate, RATE)
        self._mean, self._loudness = acoustic.CausalMean(), Loudness()
        self._gate = None if frontend.talker is None else frontend.talker.gate()
        self._x = np.empty(0, np.float32)  # 16 kHz audio from sample _base on
        self._base = 0
        self._c = np.empty((0, acoustic.N_CEPS))  # mean-removed cepstra from frame emitted - CONTEXT on
        self.computed = 0  # cepstral frames so far
        self.received = 0  # input samples so far
        self.emitted = 0  # frames returned so far

    def _take(self, samples: np.ndarray, *, last: bool) -> None:
        x = np.asarray(samples, np.float32).reshape(-1)
        self.received += len(x)
        x = self._resampler.push(x, last=last)
        self._x = np.concatenate([self._x, x])
        end = self._base + len(self._x)
        # the windows the sound fills; at its end, as many frames as the whole sound gives offline
        upto = acoustic.n_frames(end) if last else max(0, (end - acoustic.WINDOW) // acoustic.HOP + 1)
        if upto > self.computed:
            c = self._mean.remove(acoustic.cepstra(self._x, self.computed, upto, base=self._base))
            if self.computed == 0:
                c = np.concatenate([np.repeat(c[:1], acoustic.CONTEXT, 0), c])
            self._c = np.concatenate([self._c, c])
            self.computed = upto

    def _frames(self, upto: int, n_rows: int) -> np.ndarray:
        """Rows ``emitted .. upto`` of the output, of which the first ``n_rows`` have cepstra and context."""
        k = acoustic.CONTEXT
        loud = self._loudness.frames(self._x, self._base, upto, self.emitted)
        rows = self.fe.rows(self._c, n_rows, loud, self._gate)
        self._c = self._c[max(0, n_rows):]
        self.emitted = upto
        keep = max(0, min(upto * HOP - HALF, (self.computed - k) * HOP - 1) - self._base)  # samples still needed
        self._x, self._base = self._x[keep:], self._base + keep
        return rows

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Next chunk, (n,) mono; returns the frames now final, (m, dims)."""
        self._take(samples, last=False)
        ready = self.computed - acoustic.CONTEXT
        if ready <= self.emitted:
            return np.empty((0, self.fe.dims), np.float32)
        return self._frames(ready, ready - self.emitted)

    def finish(self) -> np.ndarray:
        """The remaining frames, up to ``n_mfcc_frames(duration)``."""
        from synthesis.features.mfcc import n_mfcc_frames

        self._take(np.empty(0, np.float32), last=True)
        total = n_mfcc_frames(self.received / self.rate)
        have = self.computed - self.emitted
        if have > 0:
            self._c = np.concatenate([self._c, np.repeat(self._c[-1:], acoustic.CONTEXT, 0)])
        if total <= self.emitted:
            return np.empty((0, self.fe.dims), np.float32)
        return self._frames(total, min(have, total - self.emitted))


# --------------------------------------------------------------------------------------------- corpus
FILE = "any_voice.npy"  # per utterance: (n_mfcc_frames, dims) float32, the training inputs
MANIFEST = "any_voice.json"  # at the corpus root: the front end they were made with

_WORKER: dict = {}


def _init_worker(root: str, frontend: dict) -> None:
    from synthesis.corpus import Corpus

    _WORKER.update(corpus=Corpus(root), fe=PosteriorFrontEnd.from_dict(frontend))


def _one(utt: str) -> str:
    from synthesis.features.mfcc import n_mfcc_frames
    from synthesis.media import atomic_path, mono

    c, fe = _WORKER["corpus"], _WORKER["fe"]
    audio, rate = c.audio(utt)
    x = fe.training_frames(mono(audio), rate, n_mfcc_frames(len(audio) / rate), c.phones(utt))
    with atomic_path(c.path(utt, FILE), suffix=".npy") as tmp:
        with open(tmp, "wb") as f:
            np.save(f, x)
    return utt


def corpus_training_frames(corpus, frontend: PosteriorFrontEnd, *, splits=("train", "val"), workers: int = 2,
                           progress: bool = True) -> None:
    """Write :data:`FILE` for every utterance of ``splits`` that lacks one (all again, the old ones removed
    first, if the front end changed), with a progress bar; an interrupted run resumes."""
    import json
    import sys

    from tqdm import tqdm

    from synthesis.media import atomic_path
    from synthesis.workers import worker_results

    manifest = corpus.root / MANIFEST
    settings = frontend.to_dict()
    utts = [u for split in splits for u in corpus.ids(split)]
    if not (manifest.is_file() and json.loads(manifest.read_text()) == settings):
        for u in corpus.ids():
            corpus.path(u, FILE).unlink(missing_ok=True)
        with atomic_path(manifest) as tmp:
            Path(tmp).write_text(json.dumps(settings))
    todo = [u for u in utts if not corpus.path(u, FILE).is_file()]
    bar = tqdm(total=len(utts), initial=len(utts) - len(todo), unit="utt", desc="any-voice inputs",
               disable=not progress, file=sys.stderr)
    try:
        with worker_results(_one, todo, workers=max(1, workers), initializer=_init_worker,
                            initargs=(str(corpus.root), settings)) as results:
            for _ in results:
                bar.update(1)
    finally:
        bar.close()
