"""Where a recording's speech starts and stops, by Silero VAD, to bound the forced alignment's two ends.

PocketSphinx's silence model takes a room's noise, breath and lip clicks for speech and gives a
sentence's leading silence to its first phone (the /p/ of GRID's "place" from 0 s), or lets its last
phone run on. A voice activity detector trained for exactly that question does better at the two ends:

- Silero VAD (MIT licence) ships its model in the ``silero-vad`` wheel and runs on torch, which the
  project has anyway: no download, no other runtime. ``webrtcvad`` (a GMM over six bands) was the other
  candidate. On 297 GRID s1 sentences it called 0.4-0.6 s of room noise at each end speech at its least
  aggressive setting (median errors -560 ms at the start, +320 ms at the end, against GRID's own
  alignment); at its most aggressive, 82% of its starts and 74% of its ends were still more than 50 ms
  off. Silero's ends land at a median of +6 ms, 10% of them more than 50 ms off.
- The speech's end is Silero's offset as it is.
- Its onset comes 32 ms chunks after the sound starts: the model has to hear some of a sound before it
  calls it speech, and an utterance-initial stop's closure is silent. The start is opened by
  ``ONSET_LEAD_S`` before it. That lead was chosen on every third GRID s1 sentence (297) and is checked on
  the other 594 (``docs/real-talkers.md``).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

ONSET_LEAD_S = 0.08  # the first word starts this long before Silero's first speech chunk
RATE = 16_000


def load_model():
    """A Silero VAD model of its own (its recurrent state is per stream: the rest gate holds one a stream)."""
    import warnings

    from silero_vad import load_silero_vad

    with warnings.catch_warnings():  # torch 2.10+ calls torch.jit.load deprecated; the wheel's model is TorchScript
        warnings.simplefilter("ignore", DeprecationWarning)
        return load_silero_vad()


@lru_cache(maxsize=1)
def _model():
    return load_model()


def heard_span(pcm: bytes) -> tuple[float, float] | None:
    """(start s, end s) from the first to the last speech Silero finds in 16 kHz 16-bit mono ``pcm``, the
    start opened by ``ONSET_LEAD_S``; None where it finds none."""
    import torch
    from silero_vad import get_speech_timestamps

    x = np.frombuffer(pcm, np.int16).astype(np.float32) / 32768
    with torch.inference_mode():
        spans = get_speech_timestamps(torch.from_numpy(x), _model(), sampling_rate=RATE, speech_pad_ms=0)
    if not spans:
        return None
    return max(0.0, spans[0]["start"] / RATE - ONSET_LEAD_S), spans[-1]["end"] / RATE
