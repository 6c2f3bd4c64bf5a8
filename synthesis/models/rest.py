"""Outside speech the face rests: every model's parameters eased to rest where no voice is heard.

A model trained on a talker's sentences has never heard digital silence, a room's noise or music, and
opens the mouth there. So each model's output passes a *gate*: Silero VAD (the detector the importer
already uses, :mod:`synthesis.corpus.importer.vad`) gives each 32 ms chunk of the sound a speech
probability; hysteresis (on at 0.5, off below 0.35, Silero's own thresholds) marks the chunks heard as
speech, each opened ``ONSET_LEAD_S`` earlier as the importer does, since Silero calls a sound speech some
chunks after it starts. A video frame within ``PAD_S`` of heard speech keeps its parameters; beyond that
they ease linearly to the model's rest (``AAM.rest_params_``: no motion) over ``EASE_S``, so nothing jumps:

    y_out = rest + g * (y - rest),   g = clip((PAD_S + EASE_S - d) / EASE_S, 0, 1)

with ``d`` the distance in seconds from the frame's time to the nearest heard speech.

The gate looks at most ``reach_s`` into the future (a streaming model's look-ahead less one chunk), so it
never holds a live frame back: chunks that start later are taken as unheard. :class:`VoiceProbe` is the
one way the sound is analysed, whole (``predict``) or in chunks (the live page), so both give the same
gate. The paper's Table 2 is over speech frames, where the gate is open.
"""
from __future__ import annotations

import numpy as np

from synthesis.corpus.importer.vad import ONSET_LEAD_S, RATE, load_model

CHUNK = 512  # samples at RATE: Silero's window at 16 kHz
CHUNK_S = CHUNK / RATE  # 0.032 s
ON, OFF = 0.5, 0.35  # speech probability that starts and ends a run of speech (Silero's defaults)
PAD_S = 0.04  # s: frames this close to heard speech keep the model's parameters
EASE_S = 0.08  # s: and beyond it they ease to rest over this long
FULL_REACH_S = ONSET_LEAD_S + PAD_S + EASE_S  # s: as far ahead as the gate ever looks


class VoiceProbe:
    """Sound at any rate in, one flag per 32 ms chunk out: heard as speech or not (module docstring).

    Holds its own Silero model (its recurrent state is per stream) and resampler, so two probes never
    share state.
    """

    def __init__(self, rate: int):
        from synthesis.features.mfcc import StreamingResampler

        self._model = load_model()
        self.rate = int(rate)
        self._resampler = StreamingResampler(self.rate, RATE)
        self._buf = np.empty(0, np.float32)  # 16 kHz samples not yet in a chunk
        self._speaking = False
        self.flags: list[bool] = []  # per chunk so far

    def push(self, samples: np.ndarray, *, last: bool = False) -> None:
        """Next samples, (n,) mono float in [-1, 1] at ``rate``; ``last`` ends the sound (a short last chunk
        is padded with silence, as Silero does)."""
        import torch

        x = self._resampler.push(np.asarray(samples, np.float32).reshape(-1), last=last)
        self._buf = np.concatenate([self._buf, x.astype(np.float32)])
        n = len(self._buf) // CHUNK
        if last and len(self._buf) % CHUNK:
            self._buf = np.concatenate([self._buf, np.zeros(CHUNK - len(self._buf) % CHUNK, np.float32)])
            n += 1
        if not n:
            return
        chunks, self._buf = self._buf[: n * CHUNK].reshape(n, CHUNK), self._buf[n * CHUNK:]
        with torch.inference_mode():
            for chunk in chunks:
                p = float(self._model(torch.from_numpy(chunk), RATE))
                self._speaking = p >= ON or (self._speaking and p >= OFF)
                self.flags.append(self._speaking)


def gate(flags: np.ndarray, times: np.ndarray, *, reach_s: float) -> np.ndarray:
    """(frames,) in [0, 1]: how much of each frame's motion to keep (module docstring).

    Parameters
    ----------
    flags : np.ndarray [shape=(chunks,)], bool, per 32 ms chunk: heard as speech
    times : np.ndarray [shape=(frames,)], s, the frames' times
    reach_s : float, s: chunks starting later than a frame's time plus this are not looked at
    """
    times = np.asarray(times, np.float64)
    flags = np.asarray(flags, bool)
    if not flags.any():
        return np.zeros(len(times))
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    firsts, lasts = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1  # runs of heard chunks
    # a frame sees the chunks that start by its time plus the reach: runs are cut there, later ones unseen
    seen = np.floor((times + reach_s) / CHUNK_S + 1e-9)[:, None]
    start = firsts[None] * CHUNK_S - ONSET_LEAD_S
    end = (np.minimum(lasts[None], seen) + 1) * CHUNK_S
    d = np.maximum(0.0, np.maximum(start - times[:, None], times[:, None] - end))
    d[firsts[None] > seen] = np.inf
    return np.clip((PAD_S + EASE_S - d.min(1)) / EASE_S, 0.0, 1.0)


def corpus_rest(corpus) -> np.ndarray:
    """(dims,) the parameters a model of the corpus rests on: the mean of the training sentences'
    ``visual.npy`` over their frames at rest. Each sentence's reference is the mean of those frames and the
    encoding is linear, so this is the AAM's ``rest_params_`` (no motion) to float rounding, read without
    the AAM."""
    from synthesis.corpus import rest_frames

    rows = []
    for utt in corpus.ids("train"):
        visual = corpus.visual(utt)
        rows.append(visual[rest_frames(corpus.phones(utt), len(visual), corpus.fps)])
    return np.concatenate(rows).mean(0).astype(np.float32)


def rest_outside_speech(params: np.ndarray, audio: np.ndarray, rate: int, *, fps: float, rest: np.ndarray | None,
                        reach_s: float = FULL_REACH_S) -> np.ndarray:
    """A model's parameters (frames, dims) for mono ``audio`` at ``rate``, eased to ``rest`` (dims,) outside
    speech; as they are where the model records no rest (a file from before the gate)."""
    if rest is None:
        return params
    probe = VoiceProbe(rate)
    probe.push(audio, last=True)
    g = gate(np.array(probe.flags, bool), np.arange(len(params)) / fps, reach_s=min(reach_s, FULL_REACH_S))
    return ease(params, g, rest)


def ease(params: np.ndarray, g: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """``rest + g * (params - rest)``: (frames, dims) parameters kept by the gate's (frames,) ``g``."""
    return (rest + g[:, None] * (params - rest)).astype(params.dtype)


class StreamingGate:
    """:func:`rest_outside_speech` for sound and frames arriving in order (the live page): frames go out
    once the chunks their gate looks at are in, which the reach keeps within the model's look-ahead."""

    def __init__(self, rate: int, *, fps: float, rest: np.ndarray, reach_s: float):
        self.probe, self.fps, self.rest = VoiceProbe(rate), float(fps), rest
        self.reach_s = min(reach_s, FULL_REACH_S)
        self._held: list[np.ndarray] = []  # frames waiting for their chunks, in order
        self._first = 0  # index of the first held frame
        self._chunk0 = 0  # index of the probe's first kept flag: older ones can no longer reach a frame
        self._ended = False

    def push(self, samples: np.ndarray) -> None:
        self.probe.push(samples)

    def finish(self) -> None:
        """The sound has ended: every held frame can go."""
        self.probe.push(np.empty(0, np.float32), last=True)
        self._ended = True

    def take(self, frames: np.ndarray) -> np.ndarray:
        """The model's next frames (m, dims) in; the frames whose gate is known out, gated."""
        if len(frames):
            self._held.extend(frames)
        if not self._held:
            return np.empty((0, len(self.rest)), np.float32)
        t = (self._first + np.arange(len(self._held))) / self.fps
        # a frame's gate is known once every chunk starting by t + reach is complete
        heard_s = (self._chunk0 + len(self.probe.flags)) * CHUNK_S
        known = len(self._held) if self._ended else int(np.searchsorted(t, heard_s - self.reach_s - 1e-9, side="left"))
        if not known:
            return np.empty((0, len(self.rest)), np.float32)
        out = np.stack(self._held[:known]).astype(np.float32)
        offset = self._chunk0 * CHUNK_S  # the kept flags' time 0
        g = gate(np.array(self.probe.flags, bool), t[:known] - offset, reach_s=self.reach_s)
        self._held, self._first = self._held[known:], self._first + known
        # a chunk ending more than PAD + EASE before the next frame can move no later frame (a run cut here
        # keeps its end, which is all that later frames measure from), so a long session keeps little
        drop = max(0, int((self._first / self.fps - PAD_S - EASE_S) / CHUNK_S) - 1 - self._chunk0)
        if drop:
            del self.probe.flags[:drop]
            self._chunk0 += drop
        return ease(out, g, self.rest)
