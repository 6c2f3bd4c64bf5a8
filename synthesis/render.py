"""AAM parameters back to browser-playable video: ``python -m synthesis render``.

Every clip, ground truth or predicted, goes through :func:`render_clip`, so every condition is drawn by
the same AAM renderer and encoded with the same settings (those of :func:`synthesis.media.write_mp4`:
H.264 yuv420p + AAC, both streams from time 0, no metadata beyond what playback needs).

A test sentence's clips are drawn over that sentence's own recorded frames (:func:`recorded_frames`),
each at its frame's head pose: the eyes, blinks and head motion are the recording's and the same in
every condition, and the parameters (the speech motion) are added to that sentence's own reference face
(``reference.npz``): so conditions differ only where the speech moves the face. Audio with no recording of
its own (``render`` without ``--over``, the live page) is drawn over the AAM's canvas frame, with the
canvas frame's reference.
"""
from __future__ import annotations

import os
import queue
import sys
import threading
from pathlib import Path

import numpy as np

from synthesis.features.aam import AAM, Reference
from synthesis.media import frame_count, write_mp4


class RenderError(ValueError):
    """Parameters or audio that cannot be rendered; the message names the file or value and the reason."""


def check_params(aam: AAM, params: np.ndarray, *, name: str = "parameters") -> np.ndarray:
    """``params`` as (frames, aam.n_params) float32, or :class:`RenderError` saying what was expected."""
    params = np.asarray(params)
    if params.ndim != 2 or params.shape[1] != aam.n_params or len(params) == 0:
        raise RenderError(f"{name}: shape {params.shape} does not fit the AAM ({aam.n_params} parameters): "
                          f"expected (frames, {aam.n_params})")
    if not np.issubdtype(params.dtype, np.number) or not np.isfinite(params).all():
        raise RenderError(f"{name}: holds NaN, infinite or non-numeric values")
    return params.astype(np.float32)


def _prefetch(frames, depth: int = 8):
    """Iterate ``frames`` in a worker thread, so drawing (OpenCV, numpy: GIL released) overlaps encoding."""
    q: queue.Queue = queue.Queue(depth)
    done = object()
    failure = []
    stop = threading.Event()

    def work():
        try:
            for f in frames:
                if stop.is_set():
                    return
                q.put(f)
        except BaseException as exc:  # re-raised in the consumer
            failure.append(exc)
        finally:
            q.put(done)

    t = threading.Thread(target=work, daemon=True)
    t.start()
    try:
        while (f := q.get()) is not done:
            yield f
        if failure:
            raise failure[0]
    finally:
        stop.set()
        while t.is_alive():  # unblock a producer waiting on a full queue
            try:
                q.get_nowait()
            except queue.Empty:
                pass
            t.join(0.01)


def sentence_reference(corpus, utt: str) -> Reference | None:
    """The utterance's reference face (``reference.npz``, written by ``features``), or None where its AAM
    models whole faces (format 3 and before) and there is none."""
    path = corpus.path(utt, "reference.npz")
    return Reference.load(path) if path.is_file() else None


def recorded_frames(corpus, utt: str) -> tuple[np.ndarray, np.ndarray, Reference | None]:
    """An utterance's recorded video frames (n, h, w, 3) uint8, their landmarks (n, points, 2) and its
    reference: what its clips are drawn over and onto (video and landmarks may differ by a frame: the
    shorter wins)."""
    from synthesis.media import read_video_frames

    video = read_video_frames(corpus.path(utt, "video.mp4"))
    landmarks = corpus.landmarks(utt)
    n = min(len(video), len(landmarks))
    return video[:n], landmarks[:n], sentence_reference(corpus, utt)


def render_clip(aam: AAM, params: np.ndarray, audio: np.ndarray | None, rate: int | None, out_path: str | os.PathLike,
                *, fps: int, name: str = "parameters", frames: np.ndarray | None = None,
                landmarks: np.ndarray | None = None, reference: Reference | None = None) -> int:
    """Render AAM parameters and mux them with ``audio`` into an MP4 (written atomically).

    Parameters
    ----------
    aam : AAM
    params : np.ndarray [shape=(frames, aam.n_params)], raw AAM units at ``fps``
    audio : np.ndarray [shape=(n,) or (n, channels)] or None
        The sound of the clip; it must last the parameters' frames within one frame
        (:func:`synthesis.media.frame_count`).
    rate : int, Hz
    out_path : path of the .mp4
    fps : int, video frames per second
    name : str
        What to call the parameters in error messages (a file name).
    frames, landmarks : np.ndarray [shape=(n, h, w, 3)] and [shape=(n, points, 2)], or None
        Recorded frames to draw over, each at its own head pose (:func:`recorded_frames`); by default
        the AAM's canvas frame.
    reference : Reference or None
        The face the parameters' motion is added to: the sentence's own (:func:`recorded_frames`); by
        default the canvas frame's.

    Returns
    -------
    int : frames written
    """
    params = check_params(aam, params, name=name)
    if audio is not None:
        if not rate:
            raise RenderError("audio given without its rate")
        expected = frame_count(len(audio) / rate, fps)
        if abs(expected - len(params)) > 1:
            raise RenderError(f"{name}: {len(params)} frames, but the audio ({len(audio) / rate:.3f} s at {fps} fps) "
                              f"needs {expected}")
    if frames is not None and 1 < len(frames) < len(params) - 1:  # one frame: held, for a still head
        raise RenderError(f"{name}: {len(params)} frames, but only {len(frames)} recorded frames to draw them over")
    frames_out = aam.render_many(params, frames=frames, landmarks=landmarks, reference=reference)
    return write_mp4(out_path, _prefetch(frames_out), fps=fps, audio=audio, rate=rate)


def cmd_render(args) -> int:
    from synthesis.corpus import Corpus
    from synthesis.media import read_audio

    corpus = Corpus(args.corpus)
    aam = AAM.load(corpus.aam_path)
    path = Path(args.params)
    if not path.is_file():
        raise RenderError(f"{path}: no such parameter file")
    try:
        params = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise RenderError(f"{path}: not a .npy array ({exc})") from exc
    try:
        check_params(aam, params, name=str(path))
    except RenderError as exc:
        raise RenderError(f"{exc} (the AAM of {corpus.aam_path})") from None
    audio, rate = read_audio(args.audio)
    frames = landmarks = reference = None
    if args.over is not None:
        if args.over not in corpus.ids():
            raise RenderError(f"--over {args.over}: no such utterance in {corpus.root}")
        frames, landmarks, reference = recorded_frames(corpus, args.over)
    n = render_clip(aam, params, audio, rate, args.out, fps=corpus.fps, name=str(path), frames=frames,
                    landmarks=landmarks, reference=reference)
    print(f"{args.out}: {n} frames at {corpus.fps} fps, {len(audio) / rate:.2f} s of audio", file=sys.stderr)
    return 0


def contact_sheet(clips: dict[str, str | os.PathLike], out_png: str | os.PathLike, *, n: int = 8,
                  title: str | None = None, box: tuple[int, int, int, int] | None = None) -> None:
    """A PNG of ``n`` evenly spaced frames of each clip, one row per clip, labelled with their times.

    ``clips`` maps a row label ("recorded", "rendered GT") to an MP4; the rows share frame indices.
    ``box`` (x0, y0, x1, y1) px crops every frame (the face of a wide recording).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from synthesis.media import atomic_path, probe_mp4, read_video_frames

    rows = {label: read_video_frames(path) for label, path in clips.items()}
    fps = probe_mp4(next(iter(clips.values())), count_frames=False).fps or 30
    length = min(len(f) for f in rows.values())
    picks = np.unique(np.linspace(0, length - 1, n).round().astype(int))
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(1.6 * len(picks), 1.75 * len(rows) + 0.4), squeeze=False)
    for r, (label, frames) in enumerate(rows.items()):
        for c, k in enumerate(picks):
            ax = axes[r, c]
            ax.imshow(frames[k] if box is None else frames[k][box[1] : box[3], box[0] : box[2]])
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                ax.set_title(f"{k / fps:.2f} s", fontsize=8)
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
