"""Other people's systems as conditions: their output read from a folder, one file per test utterance.

Three kinds, each named like a model condition (``NAME=DIR``; DESIGN.md's "Outside systems"):

- ``params``: trajectories in the corpus AAM's parameters at video rate (frames, n_params), the space of
  ``visual.npy``: ``.npy``, or the CSV / JSON that ``predict --format`` writes (a JSON whose ``aam_hash``
  differs from the corpus's is refused).
- ``landmarks``: the 34 lower-face points per frame in the recording's pixels, ``.npy`` (frames, 34, 2)
  like ``landmarks.npy``; or the CSV / JSON of ``predict --format``, whose landmarks are at the render
  canvas's mean pose: they are put at the recording's head pose frame by frame (:meth:`AAM.place`).
- ``videos`` (and ``bundle``'s ``clips``): any video PyAV reads, with its sound; its lower-face landmarks
  are tracked with the importer's tracker, so that ``lmd_px`` is measured on pixels, the way the field
  computes LMD. Another frame rate is resampled to the corpus's (the nearest earlier frame at each
  ``k / fps``); another frame size is refused unless ``scale`` is asked for.

For rendering and for the figures that plot AAM parameters, landmarks (given or tracked) are turned into
parameters by :class:`ShapeFit`: a ridge regression from the aligned shape to the full parameters (shape
and appearance), fitted on the corpus's training frames, so the appearance is the one the corpus's own
faces have with that shape.

Refusals (:class:`OutsideError`) name the condition, the file and the problem: a missing utterance (with
the list of what is missing), a wrong frame count, the wrong AAM, a file that does not decode, landmarks
outside the frame, a name that collides with a model's, with GT or with ``recording``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

KINDS = ("params", "landmarks", "videos", "clips")
RESERVED = ("GT", "recording", "training mean", "frame-wise DNN", "anchor")  # names kept for our own conditions
SUFFIXES = {"params": (".npy", ".csv", ".json"), "landmarks": (".npy", ".csv", ".json"),
            "videos": (".mp4", ".mov", ".mkv", ".avi", ".webm", ".m4v", ".mpg"),
            "clips": (".mp4", ".mov", ".mkv", ".avi", ".webm", ".m4v", ".mpg")}
FRAME_TOLERANCE = 1  # frames a file may differ from the recording by (a last frame dropped or repeated)


class OutsideError(ValueError):
    """An outside condition refused; the message names it, the file and the problem."""


@dataclass(frozen=True)
class Outside:
    name: str
    kind: str  # one of KINDS
    folder: Path


def parse_outside(specs: dict[str, list[str]], *, taken: tuple[str, ...] = ()) -> list[Outside]:
    """``{"params": ["MINE=out/mine"], ...}`` -> conditions, refusing a malformed spec, a folder that is
    not there, and a name taken by a model, by our own conditions (:data:`RESERVED`) or by another."""
    out, names = [], set(taken)
    for kind, values in specs.items():
        if kind not in KINDS:
            raise OutsideError(f"unknown kind of outside condition {kind!r}: expected one of {', '.join(KINDS)}")
        for spec in values or []:
            name, sep, folder = spec.partition("=")
            name = name.strip()
            if not sep or not name or not folder:
                raise OutsideError(f"--{kind} {spec!r}: expected NAME=DIR")
            if name in RESERVED or name in names:
                raise OutsideError(f"--{kind} {spec!r}: the condition name {name!r} is taken (by "
                                   + ("this project's own conditions, " + ", ".join(RESERVED) if name in RESERVED
                                      else "a model or another outside condition") + "): choose another NAME")
            if not Path(folder).is_dir():
                raise OutsideError(f"--{kind} {spec!r}: {folder} is not a folder")
            names.add(name)
            out.append(Outside(name, kind, Path(folder)))
    return out


def utterance_files(o: Outside, utts: list[str]) -> dict[str, Path]:
    """The file of each utterance in ``o``'s folder, named by its id; refused if any is missing (all named)."""
    found, missing = {}, []
    for utt in utts:
        candidates = [o.folder / f"{utt}{s}" for s in SUFFIXES[o.kind] if (o.folder / f"{utt}{s}").is_file()]
        if len(candidates) > 1:
            raise OutsideError(f"{o.name}: {o.folder}: {utt} has {len(candidates)} files "
                               f"({', '.join(c.name for c in candidates)}); keep one")
        if candidates:
            found[utt] = candidates[0]
        else:
            missing.append(utt)
    if missing:
        shown = ", ".join(missing[:12]) + (f" and {len(missing) - 12} more" if len(missing) > 12 else "")
        raise OutsideError(f"{o.name}: {o.folder}: no file for {len(missing)} of {len(utts)} test utterances "
                           f"(one per utterance, named by its id, {'/'.join(SUFFIXES[o.kind])}): {shown}")
    return found


def _frames(path: Path, got: int, expected: int, what: str) -> None:
    if abs(got - expected) > FRAME_TOLERANCE:
        raise OutsideError(f"{path}: {got} frames of {what}, but the recording has {expected} "
                           f"(frame k is at k / fps of the utterance's audio.wav)")


def fit_length(x: np.ndarray, n: int) -> np.ndarray:
    """``x`` (frames, ...) as ``n`` frames: its last frame repeated, or the frames past ``n`` dropped."""
    return x[np.minimum(np.arange(n), len(x) - 1)]


# --------------------------------------------------------------------------------------------- params
def read_table(path: Path) -> dict:
    """A ``predict --format`` CSV or JSON file as {"params": (frames, n) or None, "landmarks": (frames,
    points, 2) or None, "aam_hash": str}; :class:`OutsideError` naming the file if it is not one."""
    try:
        if path.suffix == ".json":
            doc = json.loads(path.read_text())
            if not isinstance(doc, dict) or "params" not in doc:
                raise ValueError("not a `predict --format json` object (no \"params\")")
            params = np.asarray(doc["params"], np.float64)
            lm = doc.get("landmarks")
            return {"params": params, "landmarks": None if lm is None else np.asarray(lm, np.float64),
                    "aam_hash": str(doc.get("aam_hash") or "")}
        import pandas as pd

        table = pd.read_csv(path)
        pcols = [c for c in table.columns if c.startswith("p") and c[1:].isdigit()]
        xs = [c for c in table.columns if c.endswith("_x")]
        if not pcols and not xs:
            raise ValueError("no p00... or <landmark>_x/_y columns")
        lm = None
        if xs:
            lm = np.stack([table[xs].to_numpy(np.float64), table[[c[:-2] + "_y" for c in xs]].to_numpy(np.float64)], -1)
        hashes = table["aam_hash"].astype(str).unique() if "aam_hash" in table.columns else []
        if len(hashes) > 1:
            raise ValueError(f"its rows name {len(hashes)} AAMs in aam_hash")
        return {"params": table[pcols].to_numpy(np.float64) if pcols else None, "landmarks": lm,
                "aam_hash": str(hashes[0]) if len(hashes) else ""}
    except OutsideError:
        raise
    except Exception as exc:
        raise OutsideError(f"{path}: cannot be read as a `predict --format {path.suffix[1:]}` file ({exc})") from None


def read_params(path: Path, *, aam, n_frames: int) -> np.ndarray:
    """(n_frames, n_params) AAM parameters from ``.npy`` or a ``predict --format`` CSV / JSON."""
    if path.suffix == ".npy":
        try:
            params = np.load(path, allow_pickle=False).astype(np.float64)
        except Exception as exc:
            raise OutsideError(f"{path}: not a .npy array ({exc})") from None
    else:
        table = read_table(path)
        if table["aam_hash"] and table["aam_hash"] != aam.hash:
            raise OutsideError(f"{path}: made for another AAM (aam_hash {table['aam_hash'][:12]}, the corpus's "
                               f"is {aam.hash[:12]}): parameters mean nothing in another AAM")
        params = table["params"]
        if params is None:
            raise OutsideError(f"{path}: has no parameter columns p00...")
    if params.ndim != 2 or params.shape[1] != aam.n_params:
        raise OutsideError(f"{path}: parameters of shape {params.shape}, expected (frames, {aam.n_params}) in the "
                           "corpus AAM's space (another AAM?)")
    if not np.isfinite(params).all():
        raise OutsideError(f"{path}: holds NaN or infinite values")
    _frames(path, len(params), n_frames, "parameters")
    return fit_length(params, n_frames)


# ------------------------------------------------------------------------------------------ landmarks
def check_in_frame(path: Path, lm: np.ndarray, size: tuple[int, int]) -> None:
    h, w = size
    if not np.isfinite(lm).all():
        raise OutsideError(f"{path}: landmarks hold NaN or infinite values")
    outside = (lm[..., 0] < -0.5) | (lm[..., 0] > w - 0.5) | (lm[..., 1] < -0.5) | (lm[..., 1] > h - 0.5)
    if outside.any():
        frame, point = np.argwhere(outside)[0]
        raise OutsideError(f"{path}: landmark {point} of frame {frame} at ({lm[frame, point, 0]:.1f}, "
                           f"{lm[frame, point, 1]:.1f}) px is outside the {w}x{h} frame (recording pixels expected)")


def read_landmarks(path: Path, *, aam, tracked: np.ndarray, size: tuple[int, int], reference=None) -> np.ndarray:
    """(frames, points, 2) landmarks in the recording's pixels, frames as many as ``tracked`` (the
    recording's own tracked points). A ``predict --format`` file's landmarks are the render canvas's face at
    its mean pose: they are moved from the canvas's face at rest onto the sentence's (``reference``, its
    AAM Reference) and put at the recording's head pose, frame by frame."""
    n, points = tracked.shape[:2]
    if path.suffix == ".npy":
        try:
            lm = np.load(path, allow_pickle=False).astype(np.float64)
        except Exception as exc:
            raise OutsideError(f"{path}: not a .npy array ({exc})") from None
        if lm.ndim != 3 or lm.shape[1:] != (points, 2):
            raise OutsideError(f"{path}: landmarks of shape {lm.shape}, expected (frames, {points}, 2) like the "
                               "corpus's landmarks.npy")
        _frames(path, len(lm), n, "landmarks")
        lm = fit_length(lm, n)
    else:
        table = read_table(path)
        if table["landmarks"] is None:
            raise OutsideError(f"{path}: has no landmarks (write it with `predict --format` and --corpus)")
        lm = table["landmarks"]
        # its points are the canvas face's of the AAM it was made with: re-based from another canvas they
        # would carry that canvas's mouth into every frame
        if table["aam_hash"] != aam.hash:
            made = f"made for another AAM (aam_hash {table['aam_hash'][:12]})" if table["aam_hash"] else "names no AAM"
            raise OutsideError(f"{path}: {made}, the corpus's is {aam.hash[:12]}: its landmarks are drawn on that "
                               "AAM's canvas face; write them again with `synthesis predict MODEL AUDIO --format "
                               f"{path.suffix[1:]} --corpus CORPUS`, or give the points in the recording's pixels as .npy")
        if lm.shape[1:] != (points, 2):
            raise OutsideError(f"{path}: {lm.shape[1]} landmarks a frame, expected {points}")
        _frames(path, len(lm), n, "landmarks")
        zero = np.zeros(aam.n_params, np.float32)
        rebased = fit_length(lm, n) - aam.shape(zero) + aam.shape(zero, reference)
        lm = aam.place(rebased, tracked).astype(np.float64)
    check_in_frame(path, lm, size)
    return lm.astype(np.float32)


# --------------------------------------------------------------------------------------------- videos
@dataclass
class Video:
    frames: np.ndarray  # (n, h, w, 3) uint8 at the corpus's rate and size
    audio: np.ndarray  # (samples,) float32 mono, sample 0 at frame 0
    rate: int  # Hz
    notes: list[str]


def read_video(path: Path, *, fps: Fraction, n_frames: int, size: tuple[int, int], scale: bool = False) -> Video:
    """Decode a video with its sound onto the corpus's time line, rate and frame size."""
    import cv2

    from synthesis.corpus.importer.recordings import Recording, RecordingError, decode

    try:
        media = decode(Recording(path.stem, path))
    except RecordingError as exc:
        raise OutsideError(str(exc)) from None
    frames, notes = media.frames, list(media.notes)
    if Fraction(media.fps) != Fraction(fps):
        # the nearest earlier frame at each time k / fps (half a frame's grace against rounding)
        src = np.floor(np.arange(round(len(frames) / media.fps * fps)) / fps * media.fps + 0.5).astype(int)
        frames = frames[np.minimum(src, len(frames) - 1)]
        notes.append(f"{float(media.fps):g} fps resampled to {float(fps):g}")
    h, w = size
    if frames.shape[1:3] != (h, w):
        if not scale:
            raise OutsideError(f"{path}: frames of {frames.shape[2]}x{frames.shape[1]} px, the corpus's are {w}x{h}: "
                               "render at the corpus's size, or ask for scaling (--scale-videos)")
        frames = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames])
        notes.append(f"scaled to {w}x{h}")
    _frames(path, len(frames), n_frames, "video")
    return Video(fit_length(frames, n_frames), media.audio, media.rate, notes)


_TRACKER = None


def track(video: Video, fps: float, path: Path) -> np.ndarray:
    """The video's 34 lower-face landmarks (frames, 34, 2) px, with the importer's tracker."""
    from synthesis.corpus.importer.landmarks import FaceError, Tracker, close_pressed_lips

    global _TRACKER
    if _TRACKER is None:
        _TRACKER = Tracker()
    try:
        lm, _notes = _TRACKER.track(video.frames, fps, where=path)
    except FaceError as exc:
        raise OutsideError(str(exc)) from None
    return close_pressed_lips(video.frames, lm)


def _video_job(job) -> tuple[str, np.ndarray | None, str | None]:
    """(utt, path, fps, n_frames, size, scale) -> (utt, landmarks, error): one video decoded and tracked,
    in a worker process."""
    utt, path, fps, n_frames, size, scale = job
    try:
        video = read_video(Path(path), fps=fps, n_frames=n_frames, size=size, scale=scale)
        return utt, track(video, float(fps), Path(path)), None
    except OutsideError as exc:
        return utt, None, str(exc)


def track_videos(files: dict[str, Path], *, fps: Fraction, frames: dict[str, int], size: tuple[int, int],
                 scale: bool = False, workers: int = 1, desc: str = "track") -> dict[str, np.ndarray]:
    """Every utterance's video tracked (in ``workers`` processes), with a progress bar; refused as a whole
    (naming each bad file) if any cannot be."""
    from tqdm import tqdm

    from synthesis.workers import worker_results

    jobs = [(utt, str(path), fps, frames[utt], size, scale) for utt, path in files.items()]
    out, errors = {}, []
    with worker_results(_video_job, jobs, workers=workers) as results:
        for utt, lm, error in tqdm(results, total=len(jobs), desc=desc, unit="video"):
            if error:
                errors.append(error)
            else:
                out[utt] = lm
    if errors:
        raise OutsideError(f"{len(errors)} of {len(jobs)} videos refused: " + "; ".join(errors[:5])
                           + (f"; and {len(errors) - 5} more" if len(errors) > 5 else ""))
    return out


# --------------------------------------------------------------------------------- landmarks -> params
class ShapeFit:
    """AAM parameters for landmarks alone: ridge regression from a frame's aligned shape offsets
    (:meth:`AAM.shape_offsets`, 68 numbers) to its parameters (shape and appearance), fitted on the
    training split's frames. Landmarks carry no appearance; the regression gives each shape the appearance
    the corpus's own face has with it (the mouth's inside, the lips' shading)."""

    def __init__(self, ridge: float = 1e-3):
        self.ridge = ridge

    def fit(self, corpus, aam, *, max_frames: int = 20000, seed: int = 0) -> "ShapeFit":
        from synthesis.render import sentence_reference

        xs, ys = [], []
        for utt in corpus.ids("train"):
            y = corpus.visual(utt)
            lm = fit_length(corpus.landmarks(utt), len(y))
            xs.append(aam.shape_offsets(lm, sentence_reference(corpus, utt)))
            ys.append(y)
        x, y = np.concatenate(xs).astype(np.float64), np.concatenate(ys).astype(np.float64)
        if len(x) > max_frames:
            keep = np.random.default_rng(seed).choice(len(x), max_frames, replace=False)
            x, y = x[keep], y[keep]
        self.x_mean_, self.y_mean_ = x.mean(0), y.mean(0)
        xc, yc = x - self.x_mean_, y - self.y_mean_
        self.coef_ = np.linalg.solve(xc.T @ xc + self.ridge * len(x) * np.eye(x.shape[1]), xc.T @ yc)
        residual = yc - xc @ self.coef_
        self.r2_ = 1 - float((residual ** 2).sum() / (yc ** 2).sum())  # on the training frames
        return self

    def params(self, aam, landmarks: np.ndarray, reference=None) -> np.ndarray:
        """(frames, n_params) for (frames, points, 2) landmarks in a recording's pixels."""
        x = aam.shape_offsets(landmarks, reference).astype(np.float64)
        return ((x - self.x_mean_) @ self.coef_ + self.y_mean_).astype(np.float32)


# ------------------------------------------------------------------------------------------- the sound
SAME_SOUND_R = 0.8  # a clip's sound envelope must correlate this well with its sentence's, at some lag


def sound_match(audio: np.ndarray, rate: int, reference: np.ndarray, reference_rate: int, *,
                max_lag_s: float = 0.5) -> float:
    """How well a clip's sound is its sentence's: the highest correlation of their RMS envelopes (10 ms
    hops) over lags up to ``max_lag_s`` either way (an offset is the sync check's business, not this
    one's). 1 for the same recording; a different sentence scores far lower."""
    from synthesis.media import mono

    def envelope(x, r):
        x = mono(np.asarray(x, np.float64))
        hop = max(1, int(round(0.01 * r)))
        n = len(x) // hop
        return np.sqrt(np.mean(x[: n * hop].reshape(n, hop) ** 2, axis=1))

    a, b = envelope(audio, rate), envelope(reference, reference_rate)
    best = -1.0
    for lag in range(-int(max_lag_s * 100), int(max_lag_s * 100) + 1):
        x, y = (a[lag:], b) if lag >= 0 else (a, b[-lag:])
        n = min(len(x), len(y))
        if n < 20 or x[:n].std() == 0 or y[:n].std() == 0:
            continue
        best = max(best, float(np.corrcoef(x[:n], y[:n])[0, 1]))
    return best
