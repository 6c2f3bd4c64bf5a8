"""The judge: scoring a clip's lip sync, from arrays or from a video file, and the judge file.

A clip is scored as SyncNet scores one (Chung and Zisserman 2016; the LSE measures of Wav2Lip, Prajwal et
al. 2020): every lip window is embedded, and every sound window; for each shift ``d`` of
``-max_shift .. +max_shift`` video frames, the mean distance between lip window ``k`` and sound window
``k + d`` over the windows where both exist (no padding at the ends). The offset is the shift of the
lowest mean distance, in ms: positive when the sound is late against the picture (the sound that belongs
to frame ``k`` comes at frame ``k + d``). LSE-D is that lowest mean distance, LSE-C the median over the
shifts of the mean distance less the lowest.

A judge file is a ``torch.save`` of plain values and tensors (``torch.load(weights_only=True)``), keys:
``kind`` ("judge"), ``format``, ``config`` (:class:`JudgeConfig`), ``train_config``, ``frontend`` (the
MFCC front end), ``fps`` (the video rate the windows are counted in: an int, or "num/den"),
``landmark_names`` (the corpus's), ``normalisation`` (the lip points used, how they are normalised, the
z-scoring statistics of lips and MFCCs), ``state`` (the weights), ``aam_hash`` (of the corpus's
``aam.npz``, "" when it had none), ``corpus``, ``train_clips``, ``val_clips``, ``history``,
``best_epoch``, ``val_accuracy``, ``val_own_beats_other``, ``train_seconds``, ``n_parameters``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from synthesis.judge.features import (
    SILENCE_RMS,
    FeatureError,
    audio_windows,
    loudest_rms,
    normalise_lips,
    resample_landmarks,
    visual_windows,
    window_layout,
)
from synthesis.judge.network import JudgeConfig

KIND = "judge"
FILE_FORMAT = 1
LIP_NORMALISATION = ("per frame: origin at the midpoint of the outer lip corners, corner line horizontal; "
                     "per clip: divided by the median mouth width (corner to corner), the median shape "
                     "taken away; then z-scored per coordinate with the training split's statistics")


class JudgeError(ValueError):
    """A clip or judge file the judge cannot use; the message is ``FILE: reason``."""


@dataclass(frozen=True)
class SyncScore:
    """A clip's lip sync by the judge.

    offset_ms : the shift of the lowest mean distance, ms; > 0 when the sound is late against the picture
    confidence : LSE-C, the median over shifts of the mean distance less the lowest (higher: surer)
    distance : LSE-D, the lowest mean distance (lower: closer); embedding distances lie in [0, 2]
    offset_frames : the same offset in video frames of the judge's rate
    distances : the mean distance at each shift, ``-max_shift .. +max_shift`` frames
    """

    offset_ms: float
    confidence: float
    distance: float
    offset_frames: int = 0
    distances: tuple[float, ...] = field(default=(), repr=False)

    def to_json(self, clip: str) -> dict:
        """The ``judge offset --json`` line: ``{"clip", "offset_ms", "confidence", "distance"}``."""
        return {"clip": clip, "offset_ms": round(self.offset_ms, 3), "confidence": round(self.confidence, 4),
                "distance": round(self.distance, 4)}


def exact_fps(fps) -> Fraction:
    """A video rate as an exact ratio: 25 -> 25, 29.97... -> 30000/1001, "30000/1001" as it says."""
    if isinstance(fps, float):
        return Fraction(fps).limit_denominator(1001)
    return Fraction(fps)


class Judge:
    """The lip-sync judge (kind ``"judge"``). Make one with :func:`synthesis.judge.train_judge` or
    :meth:`load`; the constructor only stores its arguments.

    Learned state: ``net_`` (:class:`~synthesis.judge.network.SyncNet`), ``lip_mean_``, ``lip_std_``
    ((lip_dims,)), ``mfcc_mean_``, ``mfcc_std_`` ((n_mfcc,)), ``history_`` (per epoch), ``best_epoch_``,
    ``val_accuracy_`` (share of the validation split's shifted sounds read within a frame),
    ``val_own_beats_other_`` (share of validation clips whose own sound gives a higher LSE-C than another's).
    """

    kind = KIND

    def __init__(self, config: JudgeConfig | None = None, train_config=None, *, frontend=None, fps=25,
                 landmark_names: list[str] | None = None, lips: list[str] | None = None, aam_hash: str = ""):
        self.config = config or JudgeConfig()
        self.train_config = train_config
        self.frontend = frontend
        self.fps = exact_fps(fps)
        self.landmark_names = list(landmark_names or [])
        self.lips = list(lips or [])
        self.aam_hash = aam_hash

    def check_aam(self, aam, where: str) -> None:
        """Refuse (:class:`JudgeError`, naming ``where``) the AAM of a corpus other than the judge's own."""
        if self.aam_hash and self.aam_hash != aam.hash:
            raise JudgeError(f"{where}: the judge was trained on another corpus (AAM hash {self.aam_hash[:12]}, "
                             f"this corpus's {aam.hash[:12]})")

    # --------------------------------------------------------------------------------------- features
    @property
    def mfcc_rate(self) -> Fraction:
        return Fraction(1000) / Fraction(self.frontend.hop_ms)

    @property
    def frame_ms(self) -> float:
        """One video frame of the judge's rate, ms (40 at 25 fps)."""
        return float(1000 / self.fps)

    @property
    def n_parameters(self) -> int:
        return self.net_.n_parameters()

    def lip_features(self, landmarks: np.ndarray, landmark_names: list[str] | None = None) -> np.ndarray:
        """(frames, lip_dims) float32: normalised (features module) and z-scored lip shapes."""
        lips = normalise_lips(landmarks, landmark_names or self.landmark_names, self.lips)
        return ((lips - self.lip_mean_) / self.lip_std_).astype(np.float32)

    def audio_features(self, audio: np.ndarray, rate: int) -> np.ndarray:
        """(MFCC frames, n_mfcc) float32 at 100 Hz, z-scored with the training split's statistics."""
        from synthesis.features.mfcc import mfcc

        mf = mfcc(audio, rate, frontend=self.frontend)[:, :self.config.n_mfcc]
        return ((mf - self.mfcc_mean_) / self.mfcc_std_).astype(np.float32)

    def layout(self, n_frames: int, n_mfcc_frames: int):
        """The windows of a clip (:class:`~synthesis.judge.features.Windows`)."""
        cfg = self.config
        return window_layout(n_frames, n_mfcc_frames, visual_window=cfg.visual_window,
                             audio_window=cfg.audio_window, fps=self.fps, mfcc_rate=self.mfcc_rate,
                             reach=cfg.max_shift)

    @property
    def min_frames(self) -> int:
        """The fewest video frames a clip (with sound as long) needs: ``min_windows`` at every shift."""
        n = self.config.visual_window
        while n < 100_000:
            lay = self.layout(n, int(np.floor(n / self.fps * self.mfcc_rate + 0.5)))
            if self._fewest_windows(lay) >= self.config.min_windows:
                return n
            n += 1
        return n

    def _fewest_windows(self, layout) -> int:
        m = self.config.max_shift
        return min(len(layout.pairs(d)) for d in range(-m, m + 1))

    # ---------------------------------------------------------------------------------------- scoring
    def offset(self, landmarks: np.ndarray, audio: np.ndarray, rate: int, fps, *,
               landmark_names: list[str] | None = None, where: str = "clip") -> SyncScore:
        """A clip's offset, LSE-C and LSE-D from its landmarks and sound.

        Parameters
        ----------
        landmarks : np.ndarray [shape=(frames, points, 2)], px; frame ``k`` at ``k / fps`` of the sound
        audio : np.ndarray [shape=(n,) or (n, 2)], float in [-1, 1]
        rate : int > 0, Hz
        fps : number or Fraction > 0, the landmarks' frame rate (resampled to the judge's if it differs)
        landmark_names : the names of ``landmarks``' points (default: the judge's corpus's)
        where : how messages name the clip (a file, an utterance id)

        Raises :class:`JudgeError` (``where: reason``) for a clip too short, silent, or bad landmarks.
        """
        from synthesis.features.mfcc import FrontEndError, check_audio
        from synthesis.media import mono

        try:
            samples = mono(check_audio(audio, rate))
        except FrontEndError as exc:
            raise JudgeError(f"{where}: {exc}") from None
        lm = np.asarray(landmarks, dtype=np.float32)
        fps = exact_fps(fps)
        if fps <= 0:
            raise JudgeError(f"{where}: fps={fps} must be positive")
        if lm.ndim == 3 and len(lm) and fps != self.fps:
            lm = resample_landmarks(lm, float(fps), float(self.fps))
        self._refuse_short(len(lm), len(samples) / rate, where)
        self._refuse_silent(samples, rate, where)
        try:
            lips = self.lip_features(lm, landmark_names)
        except FeatureError as exc:
            raise JudgeError(f"{where}: {exc}") from None
        return self.score_features(lips, self.audio_features(samples, rate), where=where)

    def _refuse_short(self, n_frames: int, duration_s: float, where: str) -> None:
        need, fps = self.min_frames, float(self.fps)
        n = min(n_frames, int(np.floor(duration_s * fps + 0.5)))
        if n < need:
            raise JudgeError(f"{where}: too short: {n} frames ({n / fps:.2f} s) of picture and sound; the judge "
                             f"needs {need} ({need / fps:.2f} s at {fps:g} fps) for "
                             f"{self.config.min_windows} windows at every shift of +-{self.config.max_shift} frames")

    @staticmethod
    def _refuse_silent(samples: np.ndarray, rate: int, where: str) -> None:
        peak = loudest_rms(samples, rate)
        if peak < SILENCE_RMS:
            level = f"{20 * np.log10(peak):.0f} dBFS" if peak > 0 else "digital silence"
            raise JudgeError(f"{where}: silent: the loudest 20 ms of sound is {level} "
                             f"(below {20 * np.log10(SILENCE_RMS):.0f} dBFS)")

    def score_features(self, lips: np.ndarray, mfcc: np.ndarray, *, where: str = "clip") -> SyncScore:
        """:meth:`offset` from features already made: z-scored lips (frames, lip_dims) and MFCCs
        (frames at 100 Hz, n_mfcc)."""
        import torch

        cfg = self.config
        layout = self.layout(len(lips), len(mfcc))
        fewest = self._fewest_windows(layout)
        if fewest < cfg.min_windows:
            raise JudgeError(f"{where}: too short: {fewest} overlapping windows at the outermost shift, the judge "
                             f"needs {cfg.min_windows} at every shift of +-{cfg.max_shift} frames")
        with torch.no_grad():
            ev = self.net_.embed_lips(torch.from_numpy(visual_windows(lips, cfg.visual_window))).numpy()
            ea = self.net_.embed_audio(torch.from_numpy(audio_windows(mfcc, layout, cfg.audio_window))).numpy()
        return score_embeddings(ev, ea, layout, max_shift=cfg.max_shift, fps=self.fps)

    def offset_video(self, path: str | os.PathLike) -> SyncScore:
        """:meth:`offset` of a video file with its sound: decoded, the lower face tracked with the
        importer's tracker (:class:`synthesis.corpus.importer.landmarks.Tracker`, the closures refined as
        the importer does), the MFCCs of its sound. :class:`JudgeError` (``PATH: reason``) for a file that
        does not decode, has no sound, is too short, silent, or shows no face."""
        from synthesis.corpus.importer.landmarks import FaceError, landmark_names
        from synthesis.media import (
            MediaError,
            mono,
            probe_mp4,
            read_audio,
            read_video_frames,
        )

        path = Path(path)
        if not path.is_file():
            raise JudgeError(f"{path}: no such file")
        try:
            info = probe_mp4(path, count_frames=False)
            if info.audio_codec is None:
                raise JudgeError(f"{path}: no sound (the file has no audio stream)")
            audio, rate = read_audio(path)
            frames = read_video_frames(path)
        except MediaError as exc:
            raise JudgeError(str(exc)) from None
        fps = exact_fps(info.fps) if info.fps > 0 else self.fps
        self._refuse_short(int(np.floor(len(frames) * self.fps / fps + 1e-9)), len(audio) / rate, str(path))
        self._refuse_silent(mono(audio), rate, str(path))  # before tracking, which takes seconds
        try:
            landmarks = track(frames, float(fps), where=path)
        except FaceError as exc:
            raise JudgeError(str(exc)) from None
        return self.offset(landmarks, audio, rate, fps, landmark_names=landmark_names(), where=str(path))

    # ------------------------------------------------------------------------------------------ files
    def state_dict(self) -> dict:
        from synthesis.corpus import fps_to_json

        return {
            "kind": KIND, "format": FILE_FORMAT, "config": self.config.to_dict(),
            "train_config": self.train_config.to_dict() if self.train_config is not None else {},
            "frontend": self.frontend.to_dict(), "fps": fps_to_json(self.fps),
            "landmark_names": list(self.landmark_names),
            "normalisation": {"lips": list(self.lips), "method": LIP_NORMALISATION,
                              "lip_mean": [float(v) for v in self.lip_mean_],
                              "lip_std": [float(v) for v in self.lip_std_],
                              "mfcc_mean": [float(v) for v in self.mfcc_mean_],
                              "mfcc_std": [float(v) for v in self.mfcc_std_]},
            "state": {k: v.detach().cpu().clone() for k, v in self.net_.state_dict().items()},
            "aam_hash": self.aam_hash, "corpus": getattr(self, "corpus_", ""),
            "train_clips": int(getattr(self, "train_clips_", 0)), "val_clips": int(getattr(self, "val_clips_", 0)),
            "history": list(getattr(self, "history_", [])), "best_epoch": int(getattr(self, "best_epoch_", 0)),
            "val_accuracy": float(getattr(self, "val_accuracy_", float("nan"))),
            "val_own_beats_other": float(getattr(self, "val_own_beats_other_", float("nan"))),
            "train_seconds": float(getattr(self, "train_seconds_", 0.0)), "n_parameters": self.n_parameters,
        }

    def save(self, path: str | os.PathLike) -> None:
        """Write the judge file atomically (no half-written file on failure)."""
        import torch

        from synthesis.media import atomic_path

        with atomic_path(path) as tmp:
            torch.save(self.state_dict(), tmp)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Judge:
        """Read a judge file; :class:`JudgeError` if it is missing or not a judge of this format."""
        import torch

        from synthesis.corpus import parse_fps
        from synthesis.features.mfcc import FrontEnd
        from synthesis.judge.network import SyncNet, TrainConfig

        path = Path(path)
        if not path.is_file():
            raise JudgeError(f"{path}: no such judge file")
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise JudgeError(f"{path}: not a judge file ({exc})") from None
        if not isinstance(state, dict) or state.get("kind") != KIND:
            kind = state.get("kind") if isinstance(state, dict) else None
            raise JudgeError(f"{path}: not a judge file (kind {kind!r}, expected {KIND!r})")
        if state.get("format") != FILE_FORMAT:
            raise JudgeError(f"{path}: judge file format {state.get('format')!r}, this code reads {FILE_FORMAT}")
        norm = state["normalisation"]
        judge = cls(JudgeConfig.from_dict(state["config"]), TrainConfig.from_dict(state["train_config"]),
                    frontend=FrontEnd.from_dict(state["frontend"]), fps=parse_fps(state["fps"]),
                    landmark_names=state["landmark_names"], lips=norm["lips"], aam_hash=str(state["aam_hash"]))
        judge.net_ = SyncNet(judge.config)
        judge.net_.load_state_dict(state["state"])
        judge.net_.eval()
        judge.lip_mean_, judge.lip_std_ = (np.asarray(norm[k], np.float32) for k in ("lip_mean", "lip_std"))
        judge.mfcc_mean_, judge.mfcc_std_ = (np.asarray(norm[k], np.float32) for k in ("mfcc_mean", "mfcc_std"))
        judge.corpus_, judge.history_ = state.get("corpus", ""), list(state.get("history", []))
        judge.train_clips_, judge.val_clips_ = state.get("train_clips", 0), state.get("val_clips", 0)
        judge.best_epoch_, judge.val_accuracy_ = state.get("best_epoch", 0), state.get("val_accuracy", float("nan"))
        judge.val_own_beats_other_ = state.get("val_own_beats_other", float("nan"))
        judge.train_seconds_ = state.get("train_seconds", 0.0)
        return judge


def score_embeddings(lips: np.ndarray, audio: np.ndarray, layout, *, max_shift: int, fps: Fraction) -> SyncScore:
    """Offset, LSE-C and LSE-D from unit embeddings of a clip's lip windows (n_visual, e) and sound windows
    (audio_hi - audio_lo, e): the mean distance at each shift over the overlapping windows only."""
    shifts = np.arange(-max_shift, max_shift + 1)
    means = np.empty(len(shifts))
    for i, d in enumerate(shifts):
        k = layout.pairs(int(d))
        means[i] = np.linalg.norm(lips[k] - audio[k + d - layout.audio_lo], axis=1).mean()
    best = int(np.argmin(means))
    return SyncScore(offset_ms=float(int(shifts[best]) * 1000 / Fraction(fps)),
                     confidence=float(np.median(means) - means[best]),
                     distance=float(means[best]), offset_frames=int(shifts[best]),
                     distances=tuple(float(m) for m in means))


# ------------------------------------------------------------------------------------------ tracking
_TRACKER: list = []


def track(frames: np.ndarray, fps: float, *, where) -> np.ndarray:
    """The importer's 34 landmarks (frames, 34, 2) px of RGB ``frames`` (n, h, w, 3): dlib's tracker, then
    the closures read off the frames as the importer reads them (:func:`close_pressed_lips`), on the frames
    where the inner lips do not cross (there the closure test has no column to look along)."""
    from synthesis.corpus.importer.landmarks import (
        INNER_PAIRS,
        Tracker,
        close_pressed_lips,
    )

    if not _TRACKER:
        _TRACKER.append(Tracker())  # ~1 s: dlib's 100 MB model, once per process
    lm, _ = _TRACKER[0].track(frames, fps, where=Path(where))
    up, lo = [p[0] for p in INNER_PAIRS], [p[1] for p in INNER_PAIRS]
    ok = np.all(lm[:, lo, 1] - lm[:, up, 1] > -1.5, axis=1)
    if ok.any():
        lm[ok] = close_pressed_lips(frames[: len(lm)][ok], lm[ok])
    return lm
