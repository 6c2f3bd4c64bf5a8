"""Sliding windows over audio and visual frames (paper Eq. 1) and overlap-averaging (Eq. 4).

Video frame ``k`` sits at ``t_k = k / fps`` seconds. Its **audio window** is ``audio_window`` MFCC frames
(10 ms hop) around ``c = round(mfcc_rate * t_k)``: frames ``c - audio_window // 2 ... c + audio_window // 2
- 1`` (for the paper's even windows, ``c - w_a/2 ... c + w_a/2 - 1``), moved ``audio_shift`` frames into
the past for a model with a shorter look-ahead (:func:`swdnn.stream.audio_shift_for`). Its **visual window** is the
``visual_window`` (odd) video frames ``k - (w_v - 1)/2 ... k + (w_v - 1)/2``, moved ``visual_shift`` frames
into the future for a model with a short look-ahead (it then predicts the frames just after the audio it
has heard). Where a window reaches past the recording, the edge frame is repeated.

Durations: an audio window of ``w_a`` frames spans ``10 * w_a + 20`` ms of signal in the paper's reckoning
(``w_a`` hops plus the analysis window's overhang: 32 frames = 340 ms); a visual window spans ``w_v / fps``
seconds (3 frames = 100 ms at 30 fps).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MFCC_RATE = 100  # MFCC frames per second (10 ms hop)


class WindowError(ValueError):
    """A window parameter or an array shape that cannot be used; the message carries the value."""


def check_windows(*, audio_window: int, visual_window: int) -> None:
    """Refuse window sizes the method cannot use."""
    if int(audio_window) != audio_window or audio_window < 1:
        raise WindowError(f"audio_window={audio_window} must be a positive number of MFCC frames")
    if int(visual_window) != visual_window or visual_window < 1 or visual_window % 2 == 0:
        raise WindowError(f"visual_window={visual_window} must be a positive odd number of video frames")


def audio_window_ms(audio_window: int) -> int:
    """The span of an audio window in the paper's reckoning, ms (32 frames -> 340 ms)."""
    return 10 * audio_window + 20


def visual_window_ms(visual_window: int, fps: float = 30) -> float:
    """The span of a visual window, ms (3 frames at 30 fps -> 100 ms)."""
    return 1000.0 * visual_window / fps


def audio_centres(n_frames: int, *, fps: float, mfcc_rate: float = MFCC_RATE, first: int = 0) -> np.ndarray:
    """``c_k = round(mfcc_rate * k / fps)`` for video frames ``k = first .. n_frames - 1`` (halves round up).

    Returns
    -------
    np.ndarray [shape=(n_frames - first,)], int64, MFCC frame indices
    """
    k = np.arange(first, n_frames, dtype=np.float64)
    return np.floor(mfcc_rate * k / fps + 0.5).astype(np.int64)


def audio_window_indices(
    n_frames: int, n_mfcc_frames: int, *, audio_window: int, fps: float, mfcc_rate: float = MFCC_RATE,
    audio_shift: int = 0,
) -> np.ndarray:
    """MFCC frame indices of the audio window of every video frame, edge frames repeated.

    Parameters
    ----------
    n_frames : int, video frames of the recording
    n_mfcc_frames : int, MFCC frames of the recording (> 0)
    audio_window : int, MFCC frames per window
    fps : number > 0, video frames per second
    audio_shift : int >= 0, MFCC frames the window is moved into the past (0: centred on the frame)

    Returns
    -------
    np.ndarray [shape=(n_frames, audio_window)], int64, each in ``[0, n_mfcc_frames)``
    """
    if n_mfcc_frames < 1:
        raise WindowError(f"n_mfcc_frames={n_mfcc_frames}: the recording has no MFCC frames")
    c = audio_centres(n_frames, fps=fps, mfcc_rate=mfcc_rate)
    offsets = np.arange(audio_window) - audio_window // 2 - audio_shift  # (audio_window,)
    return np.clip(c[:, None] + offsets[None, :], 0, n_mfcc_frames - 1)


def visual_window_indices(n_frames: int, *, visual_window: int, visual_shift: int = 0) -> np.ndarray:
    """Video frame indices of the visual window of every video frame (centred on it, moved ``visual_shift``
    frames into the future), edge frames repeated.

    Returns
    -------
    np.ndarray [shape=(n_frames, visual_window)], int64, each in ``[0, n_frames)``
    """
    if visual_window % 2 == 0:
        raise WindowError(f"visual_window={visual_window} must be odd")
    half = (visual_window - 1) // 2
    offsets = np.arange(-half, half + 1) + visual_shift
    return np.clip(np.arange(n_frames)[:, None] + offsets[None, :], 0, max(n_frames - 1, 0))


def speech_frames(start_s: float, end_s: float, *, n_frames: int, fps: float) -> np.ndarray:
    """The video frames that contain speech: those whose time ``k / fps`` lies in ``[start_s, end_s)``,
    the span from the start of the first to the end of the last non-silence phone.

    Returns
    -------
    np.ndarray [shape=(m,)], int64, ascending frame indices within ``[0, n_frames)``
    """
    if end_s <= start_s:
        raise WindowError(f"speech span [{start_s}, {end_s}) s is empty")
    t = np.arange(n_frames) / fps
    return np.flatnonzero((t >= start_s) & (t < end_s))


def overlap_average(windows: np.ndarray, visual_shift: int = 0) -> np.ndarray:
    """Paper Eq. 4: every output frame is the mean of all predicted visual windows that cover it.

    Parameters
    ----------
    windows : np.ndarray [shape=(frames, visual_window, dims)]
        row ``k`` is the window predicted for video frame ``k``, covering frames
        ``k - (w_v-1)/2 + s ... k + (w_v-1)/2 + s`` (``s = visual_shift``); parts that fall outside
        ``[0, frames)`` are dropped.
    visual_shift : int, 0 <= s <= (w_v-1)/2

    Returns
    -------
    np.ndarray [shape=(frames, dims)]
    """
    windows = np.asarray(windows)
    if windows.ndim != 3:
        raise WindowError(f"windows must be (frames, visual_window, dims), got shape {windows.shape}")
    n, wv, dims = windows.shape
    if wv % 2 == 0:
        raise WindowError(f"visual_window={wv} must be odd")
    half = (wv - 1) // 2
    if not 0 <= visual_shift <= half:
        raise WindowError(f"visual_shift={visual_shift} must be between 0 and {half} for a {wv}-frame window")
    total = np.zeros((n + 2 * half + visual_shift, dims), dtype=np.float64)
    count = np.zeros(n + 2 * half + visual_shift, dtype=np.int64)
    for j in range(wv):  # window position j of frame k lands on frame k - half + s + j (padded index k + s + j)
        total[j + visual_shift:j + visual_shift + n] += windows[:, j]
        count[j + visual_shift:j + visual_shift + n] += 1
    return (total[half:half + n] / count[half:half + n, None]).astype(windows.dtype)


# ------------------------------------------------------------------------------------ training samples
@dataclass
class Recording:
    """One utterance as arrays: the input the SW-DNN sees and, for training, the target.

    Attributes
    ----------
    mfcc : np.ndarray [shape=(n_mfcc_frames, n_mfcc)], MFCC frames at ``mfcc_rate`` Hz
    n_frames : int, video frames of the recording
    visual : np.ndarray [shape=(n_frames, dims)] or None, AAM parameters at video rate
    speech : np.ndarray [shape=(m,)] or None, the video frames that contain speech (training samples;
        see :func:`speech_frames`); None means every frame
    """

    mfcc: np.ndarray
    n_frames: int
    visual: np.ndarray | None = None
    speech: np.ndarray | None = None

    @property
    def speech_rows(self) -> np.ndarray | slice:
        """Index of the speech frames into ``visual`` (or any per-frame array): ``speech``, or every frame."""
        return slice(None) if self.speech is None else self.speech


@dataclass
class WindowedData:
    """Training or validation samples of many recordings, as index arrays into their concatenated frames.

    Sample ``s`` is the audio window ``audio[audio_index[s]]`` and the visual window
    ``visual[visual_index[s]]`` of video frame ``frame[s]`` (an index into ``visual``) of recording
    ``recording[s]``. Windows are gathered per mini-batch, so memory stays at one copy of the frames.
    """

    audio: np.ndarray  # (total MFCC frames, n_mfcc)
    visual: np.ndarray  # (total video frames, dims)
    audio_index: np.ndarray  # (samples, audio_window) into audio
    visual_index: np.ndarray  # (samples, visual_window) into visual
    frame: np.ndarray  # (samples,) the centre video frame, into visual
    recording: np.ndarray  # (samples,) which recording
    speech: np.ndarray  # (samples,) bool, the centre frame contains speech
    lengths: np.ndarray  # (recordings,) video frames per recording

    def __len__(self) -> int:
        return len(self.frame)

    def inputs(self, rows: np.ndarray) -> np.ndarray:
        """Stacked audio windows, (len(rows), audio_window * n_mfcc)."""
        return self.audio[self.audio_index[rows]].reshape(len(rows), -1)

    def targets(self, rows: np.ndarray) -> np.ndarray:
        """Stacked visual windows, (len(rows), visual_window * dims)."""
        return self.visual[self.visual_index[rows]].reshape(len(rows), -1)


def windowed(
    recordings: list[Recording],
    *,
    audio_window: int,
    visual_window: int,
    fps: float,
    mfcc_rate: float = MFCC_RATE,
    audio_shift: int = 0,
    visual_shift: int = 0,
    speech_only: bool = True,
) -> WindowedData:
    """The samples of ``recordings``: their speech frames (``speech_only``) or all their frames.

    Windows reach into the neighbouring silence; edge frames are repeated where the recording ends.
    """
    check_windows(audio_window=audio_window, visual_window=visual_window)
    if not recordings:
        raise WindowError("no recordings to make windows of")
    parts = {k: [] for k in ("ai", "vi", "frame", "rec", "speech")}
    audio_offset = visual_offset = 0
    for r, rec in enumerate(recordings):
        if rec.visual is None:
            raise WindowError(f"recording {r} has no visual frames to train on")
        if len(rec.visual) != rec.n_frames:
            raise WindowError(f"recording {r}: visual has {len(rec.visual)} frames, n_frames={rec.n_frames}")
        is_speech = np.zeros(rec.n_frames, dtype=bool)
        is_speech[rec.speech_rows] = True
        rows = np.flatnonzero(is_speech) if speech_only else np.arange(rec.n_frames)
        ai = audio_window_indices(rec.n_frames, len(rec.mfcc), audio_window=audio_window, fps=fps,
                                  mfcc_rate=mfcc_rate, audio_shift=audio_shift)
        vi = visual_window_indices(rec.n_frames, visual_window=visual_window, visual_shift=visual_shift)
        parts["ai"].append(ai[rows] + audio_offset)
        parts["vi"].append(vi[rows] + visual_offset)
        parts["frame"].append(rows + visual_offset)
        parts["rec"].append(np.full(len(rows), r))
        parts["speech"].append(is_speech[rows])
        audio_offset += len(rec.mfcc)
        visual_offset += rec.n_frames
    return WindowedData(
        audio=np.concatenate([rec.mfcc for rec in recordings]).astype(np.float32),
        visual=np.concatenate([rec.visual for rec in recordings]).astype(np.float32),
        audio_index=np.concatenate(parts["ai"]),
        visual_index=np.concatenate(parts["vi"]),
        frame=np.concatenate(parts["frame"]),
        recording=np.concatenate(parts["rec"]),
        speech=np.concatenate(parts["speech"]),
        lengths=np.array([rec.n_frames for rec in recordings]),
    )
