"""Live sessions: one audio stream and its predictor per WebSocket, and one forward pass for all of them.

Each :class:`Session` owns an :class:`synthesis.models.swdnn.AudioStream` (the streaming MFCCs and the
streaming predictor, so its state is its own) and the audio received but not yet analysed. The
:class:`Batcher` runs one step at a time in a worker thread: every session with new audio turns it into the
network inputs of its windows now complete (:meth:`AudioStream.feed`), all of them go through the network
in one batch, and each session gets its windows back (:meth:`AudioStream.take`) and the frames now final.
While a step runs, audio piles up for the next one, so the batch grows with the load instead of the
number of forward passes: the network costs about what one session costs until the arithmetic dominates.
"""
from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np


class ClientError(Exception):
    """A client broke the protocol; ``code`` is the WebSocket close code, ``reason`` says what it did."""

    def __init__(self, code: int, reason: str):
        super().__init__(reason)
        self.code, self.reason = code, reason


# WebSocket close codes (RFC 6455 section 7.4.1)
UNSUPPORTED = 1003  # a message of a kind the protocol does not have
POLICY = 1008  # e.g. audio faster than real time
TOO_BIG = 1009
TRY_LATER = 1013  # the session cap


@dataclass(frozen=True)
class Limits:
    """What one client may do; past it, its session is closed with the reason (others never notice)."""

    max_sessions: int = 32  # live sessions at once; the next is refused with TRY_LATER
    max_message_bytes: int = 32_768  # one WebSocket message (1 s of 16 kHz 16-bit audio)
    max_ahead_s: float = 1.0  # audio may run this far ahead of the wall clock since its first chunk
    min_rate: int = 8000  # Hz, the audio rates a client may announce
    max_rate: int = 96000
    start_timeout_s: float = 10.0  # the start message must come within this
    outbox: int = 64  # frame messages waiting for a client that does not read; past it, it is closed


class Session:
    """One live stream: its audio not yet analysed, its predictor, its counters."""

    def __init__(self, sid: int, model, rate: int, limits: Limits, *, model_name: str = "SW-DNN"):
        self.sid, self.rate, self.limits = sid, int(rate), limits
        self.model, self.model_name = model, model_name
        self.stream = model.stream(self.rate)
        self.fps = model.fps
        self.pending: list[np.ndarray] = []
        self.samples = 0  # received
        self.first_audio: float | None = None  # monotonic time of the first chunk
        self.frames = 0  # frames predicted and queued to the client
        self.reported = 0  # latencies the client reported (at most one per frame sent)
        self.outbox: asyncio.Queue = asyncio.Queue(limits.outbox)
        self.closed = False
        self.error: ClientError | None = None

    def add_audio(self, data: bytes) -> None:
        """A binary message: 16-bit little-endian mono PCM at the announced rate."""
        if len(data) % 2:
            raise ClientError(UNSUPPORTED, f"audio must be 16-bit PCM: a message of {len(data)} bytes (odd)")
        now = time.monotonic()
        if self.first_audio is None:
            self.first_audio = now
        x = np.frombuffer(data, dtype="<i2").astype(np.float32) / 32768.0
        self.samples += len(x)
        ahead = self.samples / self.rate - (now - self.first_audio)
        if ahead > self.limits.max_ahead_s:
            raise ClientError(POLICY, f"audio arrives faster than real time ({ahead:.1f} s ahead of the clock; "
                                      f"at most {self.limits.max_ahead_s:g} s)")
        if len(x):
            self.pending.append(x)

    def take_pending(self) -> np.ndarray:
        audio = np.concatenate(self.pending) if len(self.pending) > 1 else self.pending[0]
        self.pending = []
        return audio

    def deliver(self, frames: np.ndarray) -> None:
        """Queue the frames now final for the client (header: first frame index, count, dims)."""
        if not len(frames) or self.closed:
            return
        head = np.array([self.frames, len(frames), frames.shape[1]], dtype="<u4").tobytes()
        try:
            self.outbox.put_nowait(head + np.ascontiguousarray(frames, dtype="<f4").tobytes())
        except asyncio.QueueFull:
            self.fail(ClientError(POLICY, f"the client does not read its frames ({self.limits.outbox} messages behind)"))
            return
        self.frames += len(frames)

    def fail(self, error: ClientError) -> None:
        if self.error is None:
            self.error = error
        self.closed = True
        while True:  # wake the writer (server.py), which closes the socket with the reason
            try:
                self.outbox.put_nowait(None)
                return
            except asyncio.QueueFull:
                self.outbox.get_nowait()


class Batcher:
    """One worker thread that runs the network for every session at once (see the module docstring): one
    forward pass per model that has sessions with new audio."""

    def __init__(self, *, on_step=None):
        from swdnn.network import predict_windows

        self._predict = predict_windows
        self.sessions: set[Session] = set()
        self._wake = asyncio.Event()
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="live-batch")
        self.on_step = on_step  # called with (sessions in the step, windows, seconds)
        self.steps = 0

    def notify(self) -> None:
        self._wake.set()

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            await self._wake.wait()
            self._wake.clear()
            work = [(s, s.take_pending()) for s in list(self.sessions) if s.pending and not s.closed]
            if not work:
                continue
            results = await loop.run_in_executor(self._pool, self._step, work)
            for s, frames, error in results:
                if error is not None:
                    s.fail(error)
                else:
                    s.deliver(frames)

    def _step(self, work):
        """In the worker thread: feed every session's audio, one forward pass, take the windows back."""
        t0 = time.perf_counter()
        results, fed = [], []
        for s, audio in work:
            try:
                fed.append((s, s.stream.feed(audio)))
            except Exception as exc:  # one stream's trouble never stops the others
                results.append((s, None, ClientError(UNSUPPORTED, f"audio could not be analysed ({exc})")))
        by_model: dict[int, list] = {}
        for s, x in fed:
            by_model.setdefault(id(s.model), []).append((s, x))
        for group in by_model.values():
            inputs = np.concatenate([x for _, x in group])
            windows = self._predict(group[0][0].model.net_, inputs)
            at = 0
            for s, x in group:
                mine, at = windows[at:at + len(x)], at + len(x)
                try:
                    results.append((s, s.stream.take(mine), None))
                except Exception as exc:
                    results.append((s, None, ClientError(UNSUPPORTED, f"prediction failed ({exc})")))
        if fed and self.on_step is not None:
            self.on_step(len(fed), sum(len(x) for _, x in fed), time.perf_counter() - t0)
        self.steps += 1
        return results

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


class LatencyHistogram:
    """Latencies reported by the pages, in 1 ms bins up to 10 s (and one bin past), since the server started:
    exact percentiles to the millisecond in constant memory however long it runs."""

    def __init__(self, max_ms: int = 10_000):
        self.counts = np.zeros(max_ms + 2, dtype=np.int64)
        self.max_ms = max_ms

    def add(self, values_ms) -> int:
        v = np.asarray(values_ms, dtype=np.float64).ravel()
        v = v[np.isfinite(v) & (v >= 0)]
        np.add.at(self.counts, np.minimum(np.round(v).astype(np.int64), self.max_ms + 1), 1)
        return len(v)

    @property
    def n(self) -> int:
        return int(self.counts.sum())

    def percentile(self, q: float) -> float | None:
        n = self.n
        if not n:
            return None
        return float(np.searchsorted(np.cumsum(self.counts), q / 100 * n, side="left"))
