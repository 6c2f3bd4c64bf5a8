"""Streaming prediction: MFCC frames in as they come, each visual frame out as soon as it is final.

Video frame ``k``'s window is predicted once its whole audio window has arrived; output frame ``j`` is
final once the windows of frames ``j - (w_v-1)/2 ... j + (w_v-1)/2`` are predicted (Eq. 4). At the end
of the recording, :meth:`StreamingPredictor.finish` predicts the last frames with the edge MFCC frame
repeated, as offline prediction does. The frames equal :func:`swdnn.network.predict_z` (to float
rounding), whatever the chunking.

Look-ahead: frame ``j`` at ``t_j = j / fps`` waits for MFCC frame ``c_{j+h} + w_a - w_a // 2 - 1``
(``h = (w_v-1)/2``); :func:`lookahead_ms` gives that wait, to which the MFCC analysis window adds half its
length, and a caller's chunk size and compute time add the rest.
"""
from __future__ import annotations

import numpy as np

from .network import SWDNN, Normaliser, predict_windows
from .windows import audio_centres, audio_window_indices


def lookahead_ms(*, audio_window: int, visual_window: int, fps: float, mfcc_rate: float = 100) -> float:
    """How far past a video frame's time the centre of the last MFCC frame it needs lies, ms."""
    h = (visual_window - 1) // 2
    # Worst case over frames: c_k rounds up by at most half an MFCC hop.
    return 1000.0 * (h / fps + (audio_window - audio_window // 2 - 1) / mfcc_rate) + 500.0 / mfcc_rate


class StreamingPredictor:
    """Feed MFCC frames with :meth:`push`, get final visual frames back; :meth:`finish` at the end.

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
        self._left = cfg.audio_window // 2  # audio window: c - left ... c - left + audio_window - 1
        self._mfcc = np.empty((0, cfg.n_mfcc), dtype=np.float32)  # z-scored frames so far
        self._total = np.empty((0, cfg.visual_dims), dtype=np.float64)  # Eq. 4 sums per output frame
        self._count = np.empty(0, dtype=np.int64)
        self.predicted = 0  # video frames whose window has been predicted
        self.emitted = 0  # video frames returned so far
        self.finished = False

    def _frames_at_least(self) -> int:
        """A lower bound on the recording's video frames, from the MFCC frames received so far."""
        cfg, n = self.net.config, len(self._mfcc)
        return int(np.floor(cfg.fps * (n - 0.5) / cfg.mfcc_rate + 0.5)) if n else 0

    def _predict(self, upto: int, n_mfcc: int) -> None:
        """Predict the windows of frames ``predicted ... upto - 1`` and add them into the Eq. 4 sums."""
        if upto <= self.predicted:
            return
        cfg = self.net.config
        ks = np.arange(self.predicted, upto)
        index = audio_window_indices(upto, n_mfcc, audio_window=cfg.audio_window, fps=cfg.fps,
                                     mfcc_rate=cfg.mfcc_rate)[ks]
        windows = predict_windows(self.net, self._mfcc[index].reshape(len(ks), -1))  # (n, wv, dims)
        need = upto + self.half  # output frames touched: up to k + half
        if need > len(self._total):
            grow = need - len(self._total)
            self._total = np.concatenate([self._total, np.zeros((grow, cfg.visual_dims))])
            self._count = np.concatenate([self._count, np.zeros(grow, dtype=np.int64)])
        for i, k in enumerate(ks):
            lo = k - self.half
            j0 = max(0, -lo)  # window positions before frame 0 are dropped
            self._total[lo + j0:k + self.half + 1] += windows[i, j0:]
            self._count[lo + j0:k + self.half + 1] += 1
        self.predicted = upto

    def _emit(self, upto: int) -> np.ndarray:
        frames = (self._total[self.emitted:upto] / self._count[self.emitted:upto, None]).astype(np.float32)
        self.emitted = max(self.emitted, upto)
        return frames if self.z_scored else self.norm.visual_raw(frames)

    def push(self, mfcc: np.ndarray) -> np.ndarray:
        """Take the next MFCC frames, (n, n_mfcc) raw; return the visual frames now final, (m, dims)."""
        if self.finished:
            raise RuntimeError("push after finish: start a new StreamingPredictor")
        cfg = self.net.config
        mfcc = np.asarray(mfcc, dtype=np.float32).reshape(-1, cfg.n_mfcc)
        self._mfcc = np.concatenate([self._mfcc, self.norm.mfcc_z(mfcc)])
        n = len(self._mfcc)
        # Frame k's window is complete when its last MFCC frame c_k - left + audio_window - 1 has arrived.
        bound = self._frames_at_least()
        c = audio_centres(bound, fps=cfg.fps, mfcc_rate=cfg.mfcc_rate)
        ready = int(np.searchsorted(c - self._left + cfg.audio_window - 1, n, side="left"))
        self._predict(ready, n)
        return self._emit(max(self.emitted, self.predicted - self.half))

    def finish(self, n_frames: int) -> np.ndarray:
        """End of the recording, which has ``n_frames`` video frames: return the remaining frames."""
        if self.finished:
            raise RuntimeError("finish called twice")
        if len(self._mfcc) == 0:
            raise ValueError("no MFCC frames were pushed: nothing to predict")
        if n_frames < self.emitted:
            raise ValueError(f"n_frames={n_frames} but {self.emitted} frames were already emitted")
        self.finished = True
        self._predict(n_frames, len(self._mfcc))
        return self._emit(n_frames)
