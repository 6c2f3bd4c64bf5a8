"""Streaming prediction: MFCC frames in as they come, each visual frame out as soon as it is final.

Video frame ``k``'s window is predicted once its whole audio window has arrived; output frame ``j`` is
final once the windows of frames ``j - (w_v-1)/2 ... j + (w_v-1)/2`` are predicted (Eq. 4). At the end
of the recording, :meth:`StreamingPredictor.finish` predicts the last frames with the edge MFCC frame
repeated, as offline prediction does. The frames equal :func:`swdnn.network.predict_z` (to float
rounding), whatever the chunking.

Look-ahead: frame ``j`` at ``t_j = j / fps`` is final once the window of frame ``j + h - v`` is predicted
(``h = (w_v-1)/2``; ``v`` the visual window's shift into the future), which needs MFCC frame
``c_{j+h-v} + w_a - w_a // 2 - 1 - s`` (``s`` the audio window's shift into the past) and that frame to
exist; :func:`lookahead_ms` gives that wait, to which the MFCC analysis window adds half its length, and
a caller's chunk size and compute time add the rest. A model is given a shorter look-ahead
(:func:`shifts_for`) by moving its audio window into the past, keeping its length: the same context,
more of it behind the frame. Where the target is below what a centred visual window allows (its later
frames must be predicted too), the visual window also moves ahead of its frame (``v = h``: the window of
frame ``k`` is ``k ... k + 2h``) and the overlap-average (Eq. 4) averages the windows that cover a frame
as before, now those of frames ``j - 2h ... j``.
"""
from __future__ import annotations

import numpy as np

from .network import SWDNN, Normaliser, predict_windows
from .windows import audio_centres


def lookahead_ms(*, audio_window: int, visual_window: int, fps: float, mfcc_rate: float = 100,
                 audio_shift: int = 0, visual_shift: int = 0) -> float:
    """How far past a video frame's time the centre of the last MFCC frame it needs lies, ms (the windows'
    share: the analysis window comes on top)."""
    later = (visual_window - 1) // 2 - visual_shift  # frame j waits for the window of frame j + later
    # Worst case over frames: c_k rounds up by at most half an MFCC hop.
    windows = 1000.0 * (later / fps + (audio_window - audio_window // 2 - 1 - audio_shift) / mfcc_rate) + 500.0 / mfcc_rate
    return max(windows, shortest_lookahead_ms(visual_window=visual_window, fps=fps, mfcc_rate=mfcc_rate,
                                              visual_shift=visual_shift))


def shortest_lookahead_ms(*, visual_window: int, fps: float, mfcc_rate: float = 100, visual_shift: int = 0) -> float:
    """The floor of :func:`lookahead_ms` however far the audio window is shifted, ms: frame ``j`` is final
    once the window of frame ``j + h - v`` is predicted, which the stream does once that frame is sure to
    exist (the audio reaches half a frame past it, as :func:`synthesis.media.frame_count` rounds)."""
    later = (visual_window - 1) // 2 - visual_shift
    return 1000.0 * (later + 0.5) / fps + 500.0 / mfcc_rate


def shifts_for(target_ms: float, *, audio_window: int, visual_window: int, fps: float, mfcc_rate: float = 100,
               analysis_ms: float = 0.0) -> tuple[int, int]:
    """(audio_shift, visual_shift) that bring :func:`lookahead_ms` plus the analysis window's ``analysis_ms``
    to at most ``target_ms`` in whole milliseconds (the centred 198.3 ms of the paper's windows at 30 fps is
    "198 ms"), moving as little as it takes: (0, 0), the centred windows, where they already do; the visual
    window stays centred unless the target is below its floor. A target below every floor is refused, the
    floor in the message."""
    kw = dict(audio_window=audio_window, visual_window=visual_window, fps=fps, mfcc_rate=mfcc_rate)
    half = (visual_window - 1) // 2
    allowed = target_ms + 0.5  # ms: a figure that rounds to the target meets it
    for visual_shift in (0, half):
        floor = shortest_lookahead_ms(visual_window=visual_window, fps=fps, mfcc_rate=mfcc_rate,
                                      visual_shift=visual_shift) + analysis_ms
        if floor < allowed:
            unshifted = lookahead_ms(**kw, visual_shift=visual_shift) + analysis_ms
            return max(0, int(np.ceil((unshifted - allowed) * mfcc_rate / 1000.0 + 1e-9))), visual_shift
    raise ValueError(f"a look-ahead of {target_ms:g} ms is below the {floor:.1f} ms that any video frame at {fps:g} fps "
                     "needs (the audio must reach half a frame past it before the frame is sure to exist)")


class StreamingPredictor:
    """Feed MFCC frames with :meth:`push`, get final visual frames back; :meth:`finish` at the end.

    :meth:`push` is :meth:`feed` (the network inputs of the windows now complete) then :meth:`take` (their
    predicted windows in, the frames now final out); a server that runs one forward pass for many streams
    calls the two itself. Memory and time per call stay bounded however long the stream: MFCC frames no
    future window needs and frames already returned are dropped.

    Parameters
    ----------
    net : SWDNN, in evaluation mode
    normaliser : Normaliser, the training statistics
    z_scored : bool
        Return frames z-scored (as the network sees them) instead of in raw AAM units.
    """

    def __init__(self, net: SWDNN, normaliser: Normaliser, *, z_scored: bool = False):
        self.net, self.norm, self.z_scored = net.eval(), normaliser, z_scored
        cfg = net.config
        self.half = (cfg.visual_window - 1) // 2
        self.shift = cfg.visual_shift  # frame k's window covers k - half + shift ... k + half + shift
        self._left = cfg.audio_window // 2 + cfg.audio_shift  # audio window: c - left ... c - left + audio_window - 1
        self._mfcc = np.empty((0, cfg.n_mfcc), dtype=np.float32)  # z-scored frames from _mfcc_start on
        self._mfcc_start = 0
        self.received = 0  # MFCC frames pushed so far
        # Eq. 4 sums of the output frames from `emitted` on
        self._total = np.empty((0, cfg.visual_dims), dtype=np.float64)
        self._count = np.empty(0, dtype=np.int64)
        self.predicted = 0  # video frames whose window has been predicted
        self.emitted = 0  # video frames returned so far
        self.finished = False
        self._pending = None  # (first, upto): frames whose inputs `feed` returned, awaiting `take`

    def _centres(self, first: int, upto: int) -> np.ndarray:
        """``c_k`` of frames ``first ... upto - 1``."""
        cfg = self.net.config
        return audio_centres(upto, fps=cfg.fps, mfcc_rate=cfg.mfcc_rate, first=first)

    def _frames_at_least(self) -> int:
        """A lower bound on the recording's video frames, from the MFCC frames received so far."""
        cfg, n = self.net.config, self.received
        return int(np.floor(cfg.fps * (n - 0.5) / cfg.mfcc_rate + 0.5)) if n else 0

    def _inputs(self, upto: int, n_mfcc: int) -> np.ndarray:
        """The z-scored network inputs of frames ``predicted ... upto - 1``, (n, audio_window * n_mfcc)."""
        cfg = self.net.config
        first = self.predicted
        self._pending = (first, max(first, upto))
        if upto <= first:
            return np.empty((0, cfg.n_inputs), dtype=np.float32)
        c = self._centres(first, upto)
        index = np.clip(c[:, None] + (np.arange(cfg.audio_window) - self._left)[None], 0, n_mfcc - 1)
        return self._mfcc[index - self._mfcc_start].reshape(len(c), -1)

    def feed(self, mfcc: np.ndarray) -> np.ndarray:
        """Take the next MFCC frames, (n, n_mfcc) raw; return the network inputs of the windows now complete,
        (m, audio_window * n_mfcc) z-scored, whose predicted windows go to :meth:`take` next."""
        if self.finished:
            raise RuntimeError("push after finish: start a new StreamingPredictor")
        if self._pending is not None:
            raise RuntimeError("feed twice without take: pass the predicted windows to take() first")
        cfg = self.net.config
        mfcc = np.asarray(mfcc, dtype=np.float32).reshape(-1, cfg.n_mfcc)
        self._mfcc = np.concatenate([self._mfcc, self.norm.mfcc_z(mfcc)])
        self.received += len(mfcc)
        n = self.received
        # Frame k's window is complete when its last MFCC frame c_k - left + audio_window - 1 has arrived.
        bound = self._frames_at_least()
        c = self._centres(self.predicted, max(bound, self.predicted))
        ready = self.predicted + int(np.searchsorted(c - self._left + cfg.audio_window - 1, n, side="left"))
        return self._inputs(ready, n)

    def take(self, windows: np.ndarray) -> np.ndarray:
        """The predicted windows of the last :meth:`feed`, (m, visual_window, visual_dims) z-scored, added
        into the Eq. 4 sums; returns the visual frames now final, (k, dims)."""
        self._add(windows)
        return self._emit(max(self.emitted, self.predicted - self.half + self.shift))

    def push(self, mfcc: np.ndarray) -> np.ndarray:
        """Take the next MFCC frames, (n, n_mfcc) raw; return the visual frames now final, (m, dims)."""
        return self.take(predict_windows(self.net, self.feed(mfcc)))

    def _add(self, windows: np.ndarray) -> None:
        if self._pending is None:
            raise RuntimeError("take without feed")
        first, upto = self._pending
        cfg = self.net.config
        windows = np.asarray(windows).reshape(-1, cfg.visual_window, cfg.visual_dims)
        if len(windows) != upto - first:
            raise ValueError(f"take got {len(windows)} windows, feed asked for {upto - first}")
        self._pending = None
        need = upto + self.half + self.shift - self.emitted  # output frames touched: up to k + half + shift
        if need > len(self._total):
            grow = need - len(self._total)
            self._total = np.concatenate([self._total, np.zeros((grow, cfg.visual_dims))])
            self._count = np.concatenate([self._count, np.zeros(grow, dtype=np.int64)])
        for i, k in enumerate(range(first, upto)):
            lo, hi = k - self.half + self.shift, k + self.half + self.shift + 1
            j0 = max(0, -lo)  # window positions before frame 0 are dropped
            self._total[lo + j0 - self.emitted:hi - self.emitted] += windows[i, j0:]
            self._count[lo + j0 - self.emitted:hi - self.emitted] += 1
        self.predicted = upto
        # MFCC frames before the window of the next frame to predict are never needed again
        keep_from = max(0, min(int(self._centres(upto, upto + 1)[0]) - self._left, self.received - 1))
        if keep_from > self._mfcc_start:
            self._mfcc = self._mfcc[keep_from - self._mfcc_start:]
            self._mfcc_start = keep_from

    def _emit(self, upto: int) -> np.ndarray:
        n = upto - self.emitted
        frames = (self._total[:n] / self._count[:n, None]).astype(np.float32)
        self._total, self._count = self._total[n:], self._count[n:]
        self.emitted = max(self.emitted, upto)
        return frames if self.z_scored else self.norm.visual_raw(frames)

    def finish(self, n_frames: int) -> np.ndarray:
        """End of the recording, which has ``n_frames`` video frames: return the remaining frames."""
        if self.finished:
            raise RuntimeError("finish called twice")
        if self.received == 0:
            raise ValueError("no MFCC frames were pushed: nothing to predict")
        if n_frames < self.emitted:
            raise ValueError(f"n_frames={n_frames} but {self.emitted} frames were already emitted")
        self.finished = True
        self._add(predict_windows(self.net, self._inputs(n_frames, self.received)))
        return self._emit(n_frames)
