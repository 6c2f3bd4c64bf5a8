"""What the live page draws the mouth over: a loop of the talker's own frames at rest.

A real face held on one frame looks dead: no blink, no breath of head motion. So the page plays a
stretch of one training sentence's silence, forward and then back (so the loop has no seam), with its
blinks and small head motion, and draws the predicted mouth at each frame's head pose onto that
sentence's own reference: the idea of a bundle's clips over recorded frames (``AAM.render_many``). The
mouth, inside the mesh, is always the model's.

Which stretch, from the sentences' runs of frames at rest (:func:`synthesis.corpus.rest_frames`, their
leading and trailing silences):

1. the :data:`CANDIDATES` longest runs of the training split;
2. on each frame, dlib's 68 points (the importer's tracker) give the **eye aspect ratio** (Soukupova and
   Cech 2016): each eye's height over its width, ``(|p2 - p6| + |p3 - p5|) / (2 |p1 - p4|)``, averaged
   over the two eyes. The talker's open eye is the 90th percentile of it over every candidate frame;
   a frame's eyes are **open** at :data:`OPEN` x that or more, and a **blink** is a run of at least two
   frames below :data:`BLINK` x the run's own median;
3. each run is trimmed to its first and last frames with open eyes (the loop turns there, so it never
   turns mid-blink), and runs under :data:`MIN_S` are dropped;
4. of what is left, the longest with a blink (then the most open eyes: the median ratio); with no blink
   anywhere, the longest.

Where dlib finds no face (the demo talker's drawn face has no eyes to find), the longest run is taken as
it is. A recording that cannot be read is passed over. Where no training sentence rests for :data:`MIN_S`
(the demo talker's short silences), or the AAM models whole faces (format 3 and before: no sentence
references), the loop is the canvas frame alone, as before.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CANDIDATES = 32  # the longest runs at rest that are looked at (about 4 s of dlib on GRID s1)
MIN_S = 0.8  # shortest loop stretch, s
MAX_S = 3.0  # longest, s
OPEN = 0.85  # eyes open: an aspect ratio of at least this share of the talker's open eye
BLINK = 0.7  # a blink: at least two frames below this share of the run's median ratio


@dataclass
class RestLoop:
    """``frames`` (M, h, w, 3) uint8 RGB of utterance ``utt`` from frame ``start``, with their ``landmarks``
    (M, points, 2) px and that sentence's ``reference`` (None: the canvas frame's); ``eye_ratio`` (M,) or
    None where no eyes were found, with ``open_eye`` the talker's open eye's; ``blinks`` counted in it;
    ``why``: how it was chosen, in words."""

    utt: str
    start: int
    frames: np.ndarray
    landmarks: np.ndarray
    reference: object
    fps: float
    eye_ratio: np.ndarray | None
    blinks: int
    why: str
    open_eye: float | None = None

    def describe(self) -> str:
        if self.utt == "":
            return f"the canvas frame ({self.why})"
        return (f"{self.utt} frames {self.start}-{self.start + len(self.frames) - 1} "
                f"({len(self.frames) / self.fps:.2f} s, {self.blinks} blink{'s' * (self.blinks != 1)}; {self.why})")


def eye_aspect_ratio(points68: np.ndarray) -> float:
    """The mean of the two eyes' aspect ratios of dlib's 68 iBUG points (68, 2)."""
    def one(e):
        return (np.linalg.norm(e[1] - e[5]) + np.linalg.norm(e[2] - e[4])) / (2 * np.linalg.norm(e[0] - e[3]))

    return float((one(points68[36:42]) + one(points68[42:48])) / 2)


def blink_count(ratio: np.ndarray) -> int:
    """Runs of at least two frames whose eye ratio is below :data:`BLINK` x the median."""
    low = np.concatenate([[False], ratio < BLINK * np.median(ratio), [False]])
    edges = np.flatnonzero(np.diff(low.astype(np.int8)))
    return int(np.sum(edges[1::2] - edges[::2] >= 2))


def rest_runs(corpus, utts) -> list[tuple[int, str, int, int]]:
    """(length, utt, first, end) of every run of frames at rest in ``utts``, longest first."""
    from synthesis.corpus import rest_frames

    runs = []
    for utt in utts:
        n = len(np.load(corpus.path(utt, "visual.npy"), mmap_mode="r"))
        rest = np.concatenate([[False], rest_frames(corpus.phones(utt), n, corpus.fps), [False]])
        edges = np.flatnonzero(np.diff(rest.astype(np.int8)))
        runs += [(int(b - a), utt, int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]
    return sorted(runs, key=lambda r: (-r[0], r[1], r[2]))


def _eye_ratios(tracker, frames: np.ndarray) -> np.ndarray | None:
    """(frames,) eye aspect ratios, the face found once on the first frame (the head hardly moves at rest)."""
    import dlib

    from synthesis.corpus.importer.landmarks import _gray

    gray = [_gray(f) for f in frames]
    box = tracker.detect(gray[0])
    if box is None:
        return None
    rect = dlib.rectangle(*(int(round(v)) for v in box))
    return np.array([eye_aspect_ratio(np.array([(p.x, p.y) for p in tracker.predictor(g, rect).parts()], float))
                     for g in gray])


def canvas_loop(aam, fps: float, why: str) -> RestLoop:
    """The canvas frame alone, drawn onto its own reference: where there is no rest to loop."""
    return RestLoop("", 0, aam.canvas_frame_[None], aam.canvas_landmarks_[None], None, fps, None, 0, why)


def rest_loop(corpus, aam) -> RestLoop:
    """The stretch of the talker's frames at rest that the live page loops (module docstring)."""
    from synthesis.features.aam import Reference
    from synthesis.media import MediaError, read_video_frames

    fps = corpus.fps
    if not aam.models_motion:
        return canvas_loop(aam, fps, "an AAM of whole faces has no sentence references")
    runs = [r for r in rest_runs(corpus, corpus.ids("train"))[:CANDIDATES]
            if r[0] >= MIN_S * fps and corpus.path(r[1], "reference.npz").is_file()]
    if not runs:
        return canvas_loop(aam, fps, f"no training sentence rests for {MIN_S} s")

    def chosen(run, a, b, ratio, blinks, why):
        _, utt, first, _ = run
        frames = read_video_frames(corpus.path(utt, "video.mp4"))[first + a : first + b]
        landmarks = corpus.landmarks(utt)[first + a : first + b]
        return RestLoop(utt, first + a, frames, landmarks, Reference.load(corpus.path(utt, "reference.npz")), fps,
                        ratio, blinks, why, open_eye)

    from synthesis.corpus.importer.landmarks import Tracker

    tracker, ratios, unread = Tracker(), [], []
    for run in runs:
        try:
            frames = read_video_frames(corpus.path(run[1], "video.mp4"))[run[2] : run[3]]
        except MediaError as exc:  # one unreadable recording costs only itself
            unread.append(str(exc))
            continue
        ratios.append((run, _eye_ratios(tracker, frames)))
        if len(ratios) == 4 and all(r is None for _, r in ratios):
            break  # no eyes to find: a drawn face
    runs = [run for run, _ in ratios]
    if not runs:
        return canvas_loop(aam, fps, "no rest's recording could be read: " + "; ".join(unread[:3]))
    found = [(run, r) for run, r in ratios if r is not None]
    longest = min(int(MAX_S * fps), runs[0][0])
    open_eye = None
    if not found:
        return chosen(runs[0], 0, longest, None, 0, "no eyes found: the longest rest")
    open_eye = float(np.percentile(np.concatenate([r for _, r in found]), 90))
    options = []
    for run, ratio in found:
        is_open = np.flatnonzero(ratio >= OPEN * open_eye)
        if not len(is_open):
            continue
        a = int(is_open[0])
        b = int(is_open[is_open < a + int(MAX_S * fps)][-1]) + 1  # at most MAX_S, and open at its end too
        if b - a < MIN_S * fps:
            continue
        r = ratio[a:b]
        options.append((blink_count(r) > 0, b - a, float(np.median(r)), run, a, b, r))
    if not options:
        return chosen(runs[0], 0, longest, None, 0, "no rest with the eyes open at both ends: the longest rest")
    has_blink, _, median, run, a, b, r = max(options)
    why = (f"eyes open at both ends, median eye ratio {median:.2f} of the talker's open {open_eye:.2f}"
           + ("" if has_blink else "; no rest looked at holds a blink"))
    return chosen(run, a, b, r, blink_count(r), why)

