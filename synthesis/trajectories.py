"""Predicted AAM trajectories out, for other tools (an animator's rig, a blendshape solver, a plot).

Per video frame ``k``: its time ``k / fps`` (s, the convention of the whole project), the AAM parameters
and, with the AAM, the landmark positions they imply: the shape model's reconstruction, in pixels of the
render canvas at the mean pose, x right, y down. Three formats (``docs/live.md`` has examples):

- ``npy``: the parameters alone, (frames, n_params) float32: what ``python -m synthesis render`` reads.
- ``csv``: one row per frame, columns ``frame, time_s, p00 ... p46`` and with the AAM
  ``<landmark>_x, <landmark>_y`` for each landmark in order, then ``aam_hash`` (the AAM's, in every row, so
  that the landmarks are never read against another AAM's canvas); plain comma-separated values with one
  header row (``pandas.read_csv`` reads it as is).
- ``json``: one object: ``format``, ``fps``, ``frames``, ``n_params``, ``model``, ``aam_hash``,
  ``landmark_names`` (or null), ``units``, and per frame ``time_s`` (list), ``params`` (frames lists of
  n_params) and ``landmarks`` (frames lists of [x, y] per landmark, or null).
"""
from __future__ import annotations

import csv
import io
import json
import os

import numpy as np

FORMATS = ("npy", "csv", "json")
JSON_FORMAT = 1


class TrajectoryError(ValueError):
    """Trajectories that cannot be written as asked; the message says what was expected."""


def landmarks_of(aam, params: np.ndarray) -> np.ndarray:
    """The landmarks the parameters imply, (frames, points, 2) px at the mean pose, y down."""
    return np.asarray(aam.shape(np.asarray(params, np.float32)), np.float32).reshape(len(params), -1, 2)


def trajectory_table(params: np.ndarray, *, fps: float, landmarks: np.ndarray | None = None,
                     landmark_names: list[str] | None = None) -> tuple[list[str], np.ndarray]:
    """Column names and the (frames, columns) float64 table of the CSV format."""
    params = _check(params, landmarks, landmark_names)
    n = len(params)
    columns = ["frame", "time_s"] + [f"p{i:02d}" for i in range(params.shape[1])]
    parts = [np.arange(n)[:, None], (np.arange(n) / fps)[:, None], params]
    if landmarks is not None:
        columns += [f"{name}_{axis}" for name in landmark_names for axis in ("x", "y")]
        parts.append(landmarks.reshape(n, -1))
    return columns, np.concatenate(parts, axis=1).astype(np.float64)


def _check(params, landmarks, landmark_names) -> np.ndarray:
    params = np.asarray(params, np.float32)
    if params.ndim != 2 or not len(params):
        raise TrajectoryError(f"parameters must be (frames, n_params) with at least one frame, got {params.shape}")
    if landmarks is not None:
        if landmark_names is None or landmarks.shape != (len(params), len(landmark_names), 2):
            raise TrajectoryError(f"landmarks {landmarks.shape} do not fit {len(params)} frames and "
                                  f"{None if landmark_names is None else len(landmark_names)} landmark names")
    return params


def to_csv(params: np.ndarray, *, fps: float, landmarks=None, landmark_names=None, aam_hash: str = "") -> str:
    columns, table = trajectory_table(params, fps=fps, landmarks=landmarks, landmark_names=landmark_names)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns + (["aam_hash"] if aam_hash else []))
    for row in table:
        w.writerow([int(row[0])] + [f"{v:.9g}" for v in row[1:]] + ([aam_hash] if aam_hash else []))
    return out.getvalue()


def to_json(params: np.ndarray, *, fps: float, landmarks=None, landmark_names=None, model: str = "",
            aam_hash: str = "") -> str:
    params = _check(params, landmarks, landmark_names)
    n = len(params)
    doc = {
        "format": JSON_FORMAT, "fps": fps, "frames": n, "n_params": int(params.shape[1]), "model": model,
        "aam_hash": aam_hash, "landmark_names": list(landmark_names) if landmarks is not None else None,
        "units": {"time_s": "seconds: frame k is at k / fps", "params": "AAM parameters, raw (not z-scored)",
                  "landmarks": "pixels of the render canvas at the mean pose, x right, y down"},
        "time_s": [round(k / fps, 9) for k in range(n)],
        "params": np.round(params.astype(np.float64), 6).tolist(),
        "landmarks": np.round(landmarks.astype(np.float64), 4).tolist() if landmarks is not None else None,
    }
    return json.dumps(doc, separators=(",", ":"))


def to_npy(params: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, _check(params, None, None))
    return buf.getvalue()


def encode(fmt: str, params: np.ndarray, *, fps: float, aam=None, landmark_names=None, model: str = "") -> bytes:
    """The bytes of a trajectory file in ``fmt`` (one of :data:`FORMATS`); landmarks when ``aam`` is given."""
    if fmt not in FORMATS:
        raise TrajectoryError(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    if fmt == "npy":
        return to_npy(params)
    landmarks = None
    if aam is not None:
        landmarks = landmarks_of(aam, params)
        if landmark_names is None or len(landmark_names) != landmarks.shape[1]:
            landmark_names = [f"landmark_{i:02d}" for i in range(landmarks.shape[1])]
    if fmt == "csv":
        return to_csv(params, fps=fps, landmarks=landmarks, landmark_names=landmark_names,
                      aam_hash=aam.hash if aam is not None else "").encode()
    return to_json(params, fps=fps, landmarks=landmarks, landmark_names=landmark_names, model=model,
                   aam_hash=aam.hash if aam is not None else "").encode()


def write(path: str | os.PathLike, fmt: str, params: np.ndarray, **kw) -> None:
    """:func:`encode` into ``path``, written atomically."""
    from .media import atomic_path

    data = encode(fmt, params, **kw)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def cmd_predict(args) -> int:
    """``python -m synthesis predict MODEL AUDIO... --out OUT [--format F] [--corpus C]``: any model file's
    parameters at video rate, written as trajectories."""
    from pathlib import Path

    from tqdm import tqdm

    from synthesis.corpus import read_lab
    from synthesis.media import read_audio
    from synthesis.models import ModelError, display_name, load_model

    model = load_model(args.model)
    fmt = getattr(args, "format", "npy")
    aam, names = None, None
    if getattr(args, "corpus", None):
        from synthesis.corpus import Corpus
        from synthesis.features.aam import AAM

        corpus = Corpus(args.corpus)
        aam = AAM.load(corpus.aam_path)
        if aam.hash != model.aam_hash:
            raise ModelError(f"{args.model}: trained for another AAM (hash {model.aam_hash[:12]}), "
                             f"{corpus.aam_path} has {aam.hash[:12]}")
        names = corpus.meta.get("landmark_names")
    many = len(args.audio) > 1
    out = Path(args.out)
    if many:
        out.mkdir(parents=True, exist_ok=True)
    for audio_path in tqdm(args.audio, desc="predict", unit="file", disable=not many):
        samples, rate = read_audio(audio_path)  # MediaError names the file: nothing is written
        if args.oracle_labels is not None:
            if model.kind != "hmmi":
                raise ModelError(f"--oracle-labels needs an HMMI model, {args.model} is {model.kind}")
            params = model.predict(samples, rate, phones=read_lab(args.oracle_labels))
        else:
            params = model.predict(samples, rate)
        target = out / (Path(audio_path).stem + "." + fmt) if many else out
        write(target, fmt, np.asarray(params, dtype=np.float32), fps=model.fps, aam=aam,
                           landmark_names=names, model=display_name(model))
        if not many:
            extra = f", {aam.n_landmarks_} landmarks" if aam is not None and fmt != "npy" else ""
            if hasattr(model, "lookahead_ms"):  # a streaming model: how much sound after a frame it needs
                extra += f"; look-ahead {model.lookahead_ms:.0f} ms"
            print(f"{target}: {params.shape[0]} frames x {params.shape[1]} AAM parameters at {model.fps} fps{extra} ({fmt})")
    return 0
