"""The Active Appearance Model of the lower face (paper section 3.1): the visual vector ``y``.

Three linear models, after Cootes, Edwards and Taylor (1998):

1. **Shape.** The landmarks of every training frame are Procrustes-aligned (translation, rotation,
   scale) to a reference shape ``s0`` placed at the training frames' mean pose, so shape parameters
   describe articulation, not head pose. PCA: ``s = s0 + b_s @ shape_components_``.
2. **Appearance.** Every frame is warped into ``s0`` by a piecewise-affine warp over the Delaunay
   triangulation of ``s0`` (each reference pixel keeps its triangle and barycentric coordinates, so the
   warp is one ``cv2.remap``), and the shape-free textures get a PCA. The mesh is the landmarks plus
   one point outside each vertex of their convex hull (``AAMConfig.margin``), so the face's outline
   against its surround (the jaw line against the neck) is inside the model rather than at its edge:
   ``a = a0 + b_a @ texture_components_``.
3. **Combined.** ``b = [r * b_s, b_a]`` with ``r**2`` = total appearance variance / total shape variance,
   so a pixel of shape weighs like a grey level of texture; a third PCA gives ``y = b @ Q`` of at most
   ``max_dims`` (the paper's 47) dimensions.

:meth:`AAM.render` draws a vector ``y`` over real pixels: over a recorded frame at that frame's head pose
(the similarity transform of its landmarks places the synthesised lower face), by default over the
*canvas frame*, a training frame at rest (in a sentence's leading or trailing silence) whose sentence's
reference is near the median of the references, so the face drawn there rests with its mouth as the talker's
does. The mean of many frames is not a face one can draw on: on a real talker it is blurred by head motion and
blinks; nor is the mean shape a face at rest: it is a half-open mouth. The
seam is feathered: the rendered mesh fades into the frame across the margin, opaque inside the landmarks'
hull; where its light is not that frame's own (a whole face, a borrowed reference) it also takes on the
frame's light, a smooth colour offset learnt from the mesh margin.

**References and motion** (format 4). On a real talker most of a face's variance lies between
sentences (the session's light, the head's turn, the skin), which no sound carries. So each sentence has
a :class:`Reference`: its mean aligned shape and mean shape-free texture over its frames at rest (its
leading and trailing silence), and the three PCAs are fitted to the *deviations* of every frame from its
own sentence's reference: ``y`` is the speech motion. A face is drawn as reference + motion: over a
sentence's recorded frames with that sentence's reference, elsewhere with the canvas frame's sentence's
(``canvas_reference_``), so a clip differs from the recording only where the speech moves it.
``rest_params_`` is the ``y`` of no motion at all: the reference itself.

The model is saved as ``aam.npz``; :attr:`AAM.hash` (also :func:`aam_hash` of a file) identifies its
content, and models record it so they never render with the wrong AAM.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

# 2: the mesh has margin points outside the landmarks' hull; 3: a real canvas frame; 4: motion from references;
# 5: the canvas rests as the talker's references do (format 4's was the frame nearest the mean shape: a half-open mouth)
FORMAT = 5
CANVAS_SENTENCES = 8  # the canvas's sentence is one of this many whose references are nearest the median
MIN_CANVAS_REST = 16  # frames at rest in the training split below which the canvas falls back, with a warning


class AAMError(ValueError):
    """Bad AAM input or file; the message names the value or file and what was expected."""


class AAMWarning(UserWarning):
    """An AAM was built, but from less than it should have been (too few frames at rest for the canvas)."""


@dataclass(frozen=True, eq=False)
class Reference:
    """What does not change with speech in one sentence: its mean over its frames at rest of the aligned
    mesh's offsets from the reference shape ``shape`` (vertices * 2,) px and of the shape-free texture
    ``texture`` (n_pix * 3,) RGB, taken from ``frames`` frames. Saved beside ``visual.npy`` as
    ``reference.npz``."""

    shape: np.ndarray
    texture: np.ndarray
    frames: int

    def save(self, path: str | os.PathLike) -> None:
        from synthesis.media import atomic_path

        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, shape=self.shape.astype(np.float32), texture=self.texture.astype(np.float32),
                         frames=np.int64(self.frames))

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Reference":
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(z["shape"], z["texture"], int(z["frames"]))
        except Exception as exc:
            raise AAMError(f"{path}: not a sentence reference ({exc}); remake it with "
                           "`python -m synthesis features CORPUS --force`") from exc


@dataclass(frozen=True)
class AAMConfig:
    """How an AAM is built; stored in ``aam.npz``."""

    shape_variance: float = 0.999  # share of the aligned shapes' variance the shape PCA keeps
    appearance_variance: float = 0.99  # share of the shape-free textures' variance the texture PCA keeps
    combined_variance: float = 0.995  # share of the weighted [r b_s, b_a] variance the combined PCA keeps
    max_dims: int = 47  # at most this many combined parameters (the paper's 47)
    max_frames: int = 1500  # training frames (evenly spaced) that enter the appearance and combined PCAs
    procrustes_iterations: int = 10
    # The mesh reaches this far (a share of the shape's RMS radius, ~10 px on the demo face) beyond the
    # landmarks' convex hull, so the edge of the face (the jaw line against the neck) is modelled too.
    margin: float = 0.2

    def __post_init__(self):
        for name in ("shape_variance", "appearance_variance", "combined_variance"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise AAMError(f"{name}={v} must be in (0, 1]")
        if not 0 <= self.margin <= 1:
            raise AAMError(f"margin={self.margin} must be in [0, 1]")
        for name in ("max_dims", "max_frames", "procrustes_iterations"):
            if getattr(self, name) < 1:
                raise AAMError(f"{name}={getattr(self, name)} must be at least 1")


# ------------------------------------------------------------------------------------------- geometry
def similarity(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity transform (no reflection) taking ``src`` onto ``dst``.

    Parameters
    ----------
    src, dst : np.ndarray [shape=(points, 2)]

    Returns
    -------
    scale : float
    rotation : np.ndarray [shape=(2, 2)]
    translation : np.ndarray [shape=(2,)]
        ``dst ~ scale * src @ rotation.T + translation``.
    """
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, sig, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = u @ np.diag([1.0, d]) @ vt
    var = (a**2).sum()
    scale = float((sig * [1.0, d]).sum() / var) if var > 0 else 1.0
    return scale, rot, mu_d - scale * mu_s @ rot.T


def _apply(shape: np.ndarray, transform) -> np.ndarray:
    scale, rot, t = transform
    return scale * shape @ rot.T + t


def _invert(transform):
    scale, rot, t = transform
    return 1.0 / scale, rot.T, -(t @ rot) / scale


def hull_margin(landmarks: np.ndarray, hull: np.ndarray, margin: float) -> np.ndarray:
    """Points ``margin`` x the shape's RMS radius outside each hull vertex, along the hull's outward normal.

    Parameters
    ----------
    landmarks : np.ndarray [shape=(..., points, 2)]
    hull : np.ndarray [shape=(h,)], indices of the convex hull's vertices in order
    margin : float, share of the RMS distance of the points from their centroid

    Returns
    -------
    np.ndarray [shape=(..., h, 2)]
    """
    pts = landmarks[..., hull, :]
    centroid = landmarks.mean(-2, keepdims=True)
    radius = np.sqrt(((landmarks - centroid) ** 2).sum(-1).mean(-1))[..., None, None]
    tangent = np.roll(pts, -1, axis=-2) - np.roll(pts, 1, axis=-2)
    normal = np.stack([tangent[..., 1], -tangent[..., 0]], axis=-1)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-9)
    outward = np.sign(((pts - centroid) * normal).sum(-1, keepdims=True))
    return pts + margin * radius * normal * np.where(outward == 0, 1, outward)


def procrustes_mean(shapes: np.ndarray, iterations: int = 10) -> np.ndarray:
    """Generalised Procrustes analysis: the mean of (frames, points, 2) shapes, centred, unit norm."""
    def normalise(s):
        s = s - s.mean(0)
        return s / np.linalg.norm(s)

    mean = normalise(shapes[0].astype(np.float64))
    for _ in range(iterations):
        aligned = np.stack([_apply(s, similarity(s, mean)) for s in shapes])
        new = normalise(aligned.mean(0))
        if np.abs(new - mean).max() < 1e-9:
            break
        mean = new
    return mean


def _pca(x: np.ndarray, share: float, max_dims: int | None = None):
    """PCA of centred rows ``x`` (n, d): (components (k, d), variances (k,), share of variance kept).

    With fewer rows than columns (textures: ~1500 frames of ~130k values) it diagonalises the (n, n) Gram
    matrix, one matrix product and a small eigenproblem, much faster than an SVD of ``x``; only the k
    components kept are formed.
    """
    if len(x) < x.shape[1]:
        ev, u = np.linalg.eigh((x @ x.T).astype(np.float64))
        order = np.argsort(ev)[::-1]
        ev, u = np.clip(ev[order], 0, None), u[:, order]
        var = ev / max(len(x) - 1, 1)
    else:
        _, sig, vt = np.linalg.svd(x, full_matrices=False)
        var = sig**2 / max(len(x) - 1, 1)
    total = var.sum()
    if total <= 0:
        return np.zeros((1, x.shape[1]), np.float32), var[:1], 1.0
    k = int(np.searchsorted(np.cumsum(var) / total, share - 1e-12) + 1)
    k = min(k, int((var > var[0] * 1e-12).sum()), max_dims or len(var))
    if len(x) < x.shape[1]:
        vt = (u[:, :k].T / np.sqrt(ev[:k])[:, None]).astype(np.float32) @ x  # (k, d), unit rows
    return vt[:k].astype(np.float32), var[:k], float(var[:k].sum() / total)


def _triangle_affines(dst: np.ndarray, src: np.ndarray, triangles: np.ndarray):
    """Per-triangle affine maps taking ``dst`` vertices onto ``src`` vertices.

    Returns (T, 3, 2) matrices ``A`` with ``[x, y, 1] @ A[t]`` = the ``src`` point of ``dst`` point (x, y),
    and a (T,) mask of triangles that are not degenerate in ``dst``.
    """
    m = np.concatenate([dst[triangles], np.ones((len(triangles), 3, 1))], axis=2)  # (T, 3, 3)
    det = np.linalg.det(m)
    ok = np.abs(det) > 1e-6
    m[~ok] = np.eye(3)
    return np.linalg.solve(m, src[triangles]), ok


# ------------------------------------------------------------------------------------------------ AAM
class AAM:
    """An Active Appearance Model; build with :meth:`fit` or :meth:`load`.

    Learned state (names ending in ``_``): ``mean_shape_`` (points + hull, 2) px on the canvas (the
    ``n_landmarks_`` landmarks, then one margin point outside each hull vertex ``hull_``), ``shape_components_``
    (k_s, 2 * (points + hull)), ``triangles_`` (T, 3), the reference pixels ``pixels_`` (n_pix, 2) (x, y) with their
    ``pixel_vertices_`` (n_pix, 3) and ``barycentric_`` (n_pix, 3), ``mean_texture_`` (n_pix * 3,) RGB,
    ``texture_components_`` (k_a, n_pix * 3), ``shape_weight_`` r, ``combined_components_`` (n_params,
    k_s + k_a), ``mean_frame_`` (h, w, 3) uint8 (what the reference box holds outside the mesh),
    ``canvas_frame_`` (h, w, 3) uint8 with its ``canvas_landmarks_`` (points, 2) (the default frame to
    draw over) and the variances of each PCA.
    """

    def __init__(self, config: AAMConfig = AAMConfig()):
        self.config = config
        self.format_ = FORMAT

    # ---------------------------------------------------------------------------------------- fitting
    def fit(self, frames: Iterable[np.ndarray], landmarks: np.ndarray, *, sentences: np.ndarray | None = None,
            rest: np.ndarray | None = None, progress=None) -> "AAM":
        """Build the model of the speech motion from training frames and their landmarks.

        Parameters
        ----------
        frames : iterable of np.ndarray [shape=(h, w, 3)], uint8 RGB
            Exactly ``len(landmarks)`` frames, in order; only ``config.max_frames`` of them, evenly spaced,
            are kept (for the appearance and combined PCAs and the mean frame), so memory stays bounded.
        landmarks : np.ndarray [shape=(frames, points, 2)], px
            Every frame's landmarks; all of them enter the shape PCA.
        sentences : np.ndarray [shape=(frames,)], int, or None
            The sentence of each frame (its frames in one run); None: all one sentence.
        rest : np.ndarray [shape=(frames,)], bool, or None
            The frames at rest (outside speech) that give each sentence its :class:`Reference`; every
            sentence needs at least one. None: all frames.
        progress : callable or None
            Called with each frame consumed (e.g. a tqdm ``update``).
        """
        from scipy.spatial import Delaunay

        cfg = self.config
        landmarks = np.asarray(landmarks, dtype=np.float64)
        if landmarks.ndim != 3 or landmarks.shape[2] != 2 or landmarks.shape[1] < 3:
            raise AAMError(f"landmarks must be (frames, points >= 3, 2), got shape {landmarks.shape}")
        n, p, _ = landmarks.shape
        if n < 2:
            raise AAMError(f"an AAM needs at least 2 training frames, got {n}")
        sentences = np.zeros(n, np.int64) if sentences is None else np.unique(np.asarray(sentences), return_inverse=True)[1]
        rest = np.ones(n, bool) if rest is None else np.asarray(rest, bool)
        if sentences.shape != (n,) or rest.shape != (n,):
            raise AAMError(f"sentences and rest must be ({n},), got {sentences.shape} and {rest.shape}")
        n_sent = int(sentences.max()) + 1
        resting = np.bincount(sentences[rest], minlength=n_sent)
        if not resting.all():
            raise AAMError(f"{int((resting == 0).sum())} sentence(s) have no frame at rest to take a reference from")

        # 1. shape: reference s0 = the Procrustes mean at the mean pose; every frame aligned onto it. The
        # mesh's shape is the landmarks plus margin points outside their hull (derived, not tracked).
        from scipy.spatial import ConvexHull

        mean = procrustes_mean(landmarks, cfg.procrustes_iterations)
        s0 = _apply(mean, similarity(mean, landmarks.mean(0)))
        self.hull_ = ConvexHull(s0).vertices.astype(np.int32) if cfg.margin > 0 else np.zeros(0, np.int32)
        self.n_landmarks_ = p
        s0 = self._augment(s0)
        aligned = np.stack([_apply(self._augment(s), similarity(s, s0[:p])) for s in landmarks])  # (n, p + h, 2)
        d_shape = (aligned - s0).reshape(n, -1)
        ref_shape = np.stack([d_shape[rest & (sentences == g)].mean(0) for g in range(n_sent)])  # (sentences, 2V)
        motion = d_shape - ref_shape[sentences]  # each frame against its own sentence's reference
        self.motion_shape_mean_ = motion.mean(0).astype(np.float32)
        motion -= self.motion_shape_mean_
        self.shape_components_, self.shape_variances_, self.shape_share_ = _pca(motion, cfg.shape_variance)
        self.mean_shape_ = s0.astype(np.float32)

        # 2. the reference frame: s0's triangulation and the pixels inside it
        tri = Delaunay(s0)
        self.triangles_ = tri.simplices.astype(np.int32)
        if len(self.triangles_) > 254:  # triangle ids are drawn into a uint8 image
            raise AAMError(f"{p} landmarks give {len(self.triangles_)} triangles; at most 254 are supported")
        keep = np.unique(np.linspace(0, n - 1, min(n, cfg.max_frames)).round().astype(int))
        kept_set = set(keep.tolist())
        candidates, at_rest = self._canvas_candidates(d_shape, ref_shape, sentences, rest)
        canvas_candidates = {}
        textures, rest_sum, frame_sum, h_w = None, None, None, None
        count, kept_done = 0, []
        for i, frame in enumerate(frames):
            if i >= n:
                raise AAMError(f"more frames than landmarks ({n})")
            if progress is not None:
                progress(1)
            count += 1
            if i not in kept_set and not rest[i] and i not in candidates:
                continue
            frame = self._check_frame(frame, h_w)
            if h_w is None:
                h_w = frame.shape[:2]
                self._set_reference_pixels(tri, h_w)
            texture = self._sample(frame, self._augment(landmarks[i]))
            if rest[i]:  # the sentences' references: sums of their shape-free textures at rest
                if rest_sum is None:
                    rest_sum = np.zeros((n_sent, len(texture)), np.float32)
                rest_sum[sentences[i]] += texture
            if i in candidates:
                canvas_candidates[i] = frame.copy()
            if i not in kept_set:
                continue
            frame_sum = frame.astype(np.float64) if frame_sum is None else frame_sum + frame
            if textures is None:  # (kept frames, n_pix * 3) float32, filled in place
                textures = np.empty((len(keep), len(texture)), np.float32)
            textures[len(kept_done)] = texture
            kept_done.append(i)
        if count != n:
            raise AAMError(f"got {count} frames for {n} landmark frames")
        self.mean_frame_ = np.round(frame_sum / len(keep)).astype(np.uint8)
        mean_frame = frame_sum / len(keep)
        canvas = min(canvas_candidates, key=lambda i: np.mean((canvas_candidates[i] - mean_frame) ** 2))
        self.canvas_frame_, self.canvas_landmarks_ = canvas_candidates[canvas], landmarks[canvas].astype(np.float32)
        del canvas_candidates
        # the face drawn where there is no recording rests as its sentence rests: that sentence's reference
        rest_sum /= resting[:, None]
        g = sentences[canvas] if at_rest else None
        self.canvas_reference_shape_ = (ref_shape[g] if g is not None else d_shape[canvas]).astype(np.float32)
        self.canvas_reference_texture_ = (rest_sum[g] if g is not None else self._sample(
            self.canvas_frame_, self._augment(landmarks[canvas]))).astype(np.float32)

        # 3. appearance PCA of the shape-free textures' deviations from their sentences' references
        textures -= rest_sum[sentences[keep]]
        del rest_sum
        self.motion_texture_mean_ = textures.mean(0)
        textures -= self.motion_texture_mean_
        self.texture_components_, self.texture_variances_, self.texture_share_ = _pca(textures, cfg.appearance_variance)
        self.mean_texture_ = self.canvas_reference_texture_ + self.motion_texture_mean_  # y = 0 on the canvas

        # 4. combined PCA of [r b_s, b_a] over the kept frames
        b_s = motion[keep] @ self.shape_components_.T.astype(np.float64)
        b_a = textures @ self.texture_components_.T
        self.shape_weight_ = float(np.sqrt(self.texture_variances_.sum() / max(self.shape_variances_.sum(), 1e-12)))
        b = np.concatenate([self.shape_weight_ * b_s, b_a], axis=1)
        self.combined_components_, self.combined_variances_, self.combined_share_ = _pca(
            b, cfg.combined_variance, cfg.max_dims)
        self._prepare()
        return self

    @staticmethod
    def _canvas_candidates(d_shape, ref_shape, sentences, rest) -> tuple[set[int], bool]:
        """The frames the canvas is chosen from, and whether they are frames at rest.

        The canvas rests as the talker rests: its shape and texture are the reference of one training
        sentence, the one (of the ``CANVAS_SENTENCES`` whose references are nearest the median reference
        shape) with a frame at rest nearest the mean frame (a usual head position, eyes open: a blink is far
        from the mean's eyes). The mean shape of a talking face is a half-open mouth, so it is no guide.
        With fewer than ``MIN_CANVAS_REST`` frames at rest it warns and falls back to single frames nearest
        the median reference, which is then the canvas frame's own shape and texture.
        """
        import warnings

        median = np.median(ref_shape, axis=0)
        if rest.sum() >= MIN_CANVAS_REST:
            near = np.argsort(np.linalg.norm(ref_shape - median, axis=1))[:CANVAS_SENTENCES]
            frames = np.flatnonzero(rest & np.isin(sentences, near))
            # at most 64 frames kept in memory: evenly spaced over the candidates
            return set(frames[np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 64)).round().astype(int))].tolist()), True
        warnings.warn(f"only {int(rest.sum())} training frames at rest (at least {MIN_CANVAS_REST} wanted): the canvas "
                      "face is the frame nearest the sentences' median reference, which may not rest with its mouth "
                      "closed; a longer silence before and after each sentence gives a better one", AAMWarning)
        return set(np.argsort(np.linalg.norm(d_shape - median, axis=1))[:16].tolist()), False

    def _augment(self, landmarks: np.ndarray) -> np.ndarray:
        """(..., points, 2) landmarks -> (..., points + hull, 2): the mesh's vertices."""
        if not len(self.hull_):
            return landmarks
        return np.concatenate([landmarks, hull_margin(landmarks, self.hull_, self.config.margin)], axis=-2)

    @staticmethod
    def _check_frame(frame, h_w):
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise AAMError(f"frames must be (h, w, 3) uint8 RGB, got {frame.shape} {frame.dtype}")
        if h_w is not None and frame.shape[:2] != tuple(h_w):
            raise AAMError(f"frame size {frame.shape[1]}x{frame.shape[0]} differs from the model's {h_w[1]}x{h_w[0]}")
        return frame

    def _set_reference_pixels(self, tri, h_w) -> None:
        """The canvas pixels (centres) inside s0's mesh, each with its triangle's vertices and barycentrics."""
        h, w = h_w
        yy, xx = np.mgrid[0:h, 0:w]
        pts = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(np.float64)
        simplex = tri.find_simplex(pts)
        inside = simplex >= 0
        pts, simplex = pts[inside], simplex[inside]
        t = tri.transform[simplex]  # (n_pix, 3, 2): barycentric transform per pixel's triangle
        bary2 = np.einsum("nij,nj->ni", t[:, :2], pts - t[:, 2])
        self.pixels_ = pts.astype(np.int32)
        self.pixel_vertices_ = self.triangles_[simplex]
        self.barycentric_ = np.concatenate([bary2, 1 - bary2.sum(1, keepdims=True)], axis=1).astype(np.float32)

    def _sample(self, frame: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
        """The shape-free texture of ``frame``: its pixels under the warp of s0 onto ``landmarks``, (n_pix * 3,)."""
        import cv2

        xy = np.einsum("nk,nkd->nd", self.barycentric_, landmarks[self.pixel_vertices_].astype(np.float32))
        # cv2 maps must be under 32767 rows: lay the n_pix samples out as rows of 256
        n = len(xy)
        grid = np.zeros((-(-n // 256) * 256, 2), np.float32)
        grid[:n] = xy
        grid = grid.reshape(-1, 256, 2)
        sampled = cv2.remap(frame, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return sampled.reshape(-1, 3)[:n].reshape(-1).astype(np.float32)

    def _prepare(self) -> None:
        """Derived arrays for fast encoding and rendering (not saved)."""
        k_s = len(self.shape_components_)
        q = self.combined_components_.astype(np.float64)  # (n_params, k_s + k_a)
        # y -> shape offsets (2p,) and texture (n_pix*3,) directly: one matrix product each
        self._y_to_shape = (q[:, :k_s] / self.shape_weight_ @ self.shape_components_).astype(np.float32)
        self._y_to_texture = (q[:, k_s:] @ self.texture_components_).astype(np.float32)
        # and back: shape offsets (2p,) and centred textures (n_pix*3,) -> y, composed into one matrix each
        self._shape_to_y = (self.shape_components_.T.astype(np.float64) * self.shape_weight_ @ q[:, :k_s].T).astype(np.float32)
        self._texture_to_y = (self.texture_components_.T.astype(np.float64) @ q[:, k_s:].T).astype(np.float32)
        h, w = self.mean_frame_.shape[:2]
        x0, y0 = self.pixels_.min(0)
        x1, y1 = self.pixels_.max(0)
        self._ref_box = (int(x0), int(y0), int(x1) + 1, int(y1) + 1)
        self._ref_flat = (self.pixels_[:, 1] - y0) * (self._ref_box[2] - x0) + (self.pixels_[:, 0] - x0)
        self._grid_y, self._grid_x = np.mgrid[0:h, 0:w].astype(np.float32)
        # y -> the texture image of the reference box (mean frame outside the mesh) in one product
        box = self.mean_frame_[y0 : y1 + 1, x0 : x1 + 1].astype(np.float32).reshape(-1, 3)
        box[self._ref_flat] = self.mean_texture_.reshape(-1, 3)
        self._box_mean = box.reshape(-1)
        to_box = np.zeros((self.n_params, len(box), 3), np.float32)
        to_box[:, self._ref_flat] = self._y_to_texture.reshape(self.n_params, -1, 3)
        self._y_to_box = to_box.reshape(self.n_params, -1)
        self._shape_origin = self.canvas_reference_shape_ + self.motion_shape_mean_
        # y of no motion: the reference itself, (n_params,)
        self.rest_params_ = -(self.motion_shape_mean_ @ self._shape_to_y + self.motion_texture_mean_ @ self._texture_to_y)
        self._hash = None

    @property
    def models_motion(self) -> bool:
        """Whether ``y`` is the motion from a sentence's :class:`Reference` (format 4), not the whole face."""
        return self.format_ >= 4

    def _origin(self, reference: Reference | None) -> tuple[np.ndarray, np.ndarray]:
        """(mesh offsets (vertices * 2,), texture (n_pix * 3,)) at y = 0: the reference (default the canvas
        frame's) plus the mean motion."""
        if reference is None:
            return self._shape_origin, self.mean_texture_
        if not self.models_motion:
            raise AAMError(f"this AAM (format {self.format_}) models whole faces, not motion from sentence "
                           "references; rebuild it with `python -m synthesis features CORPUS --force`")
        if reference.shape.shape != self.mean_shape_.reshape(-1).shape or reference.texture.shape != self.mean_texture_.shape:
            raise AAMError(f"a reference of {reference.shape.shape} and {reference.texture.shape} does not fit this "
                           f"AAM ({self.mean_shape_.size} and {self.mean_texture_.size}): made with another AAM?")
        return reference.shape + self.motion_shape_mean_, reference.texture + self.motion_texture_mean_

    def reference_of(self, frames, landmarks: np.ndarray) -> Reference:
        """The :class:`Reference` of a sentence from its frames at rest (frames, h, w, 3) and their landmarks."""
        landmarks = np.asarray(landmarks, np.float64)
        if len(frames) == 0 or len(frames) != len(landmarks):
            raise AAMError(f"a reference needs frames at rest with their landmarks, got {len(frames)} frames and "
                           f"{len(landmarks)} landmark frames")
        d_shape, textures = self._shape_free(frames, landmarks)
        return Reference(d_shape.mean(0).astype(np.float32), textures.mean(0).astype(np.float32), len(frames))

    def _shape_free(self, frames, landmarks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(aligned mesh offsets from the reference shape (frames, vertices * 2), shape-free textures (frames, n_pix * 3))."""
        if landmarks.ndim != 3 or landmarks.shape[1:] != (self.n_landmarks_, 2):
            raise AAMError(f"landmarks must be (frames, {self.n_landmarks_}, 2), got {landmarks.shape}")
        full = self._augment(landmarks)
        d_shape = np.stack([(_apply(m, self.align(lm)) - self.mean_shape_).reshape(-1) for lm, m in zip(landmarks, full)])
        textures = np.stack([self._sample(self._check_frame(f, self.frame_size), m.astype(np.float32))
                             for f, m in zip(frames, full)])
        return d_shape.astype(np.float32), textures

    # --------------------------------------------------------------------------------------- encoding
    @property
    def n_params(self) -> int:
        """Dimensions of ``y`` (at most ``config.max_dims``)."""
        return len(self.combined_components_)

    @property
    def frame_size(self) -> tuple[int, int]:
        """(height, width) of the canvas, px."""
        return tuple(self.mean_frame_.shape[:2])

    def align(self, landmarks: np.ndarray):
        """The similarity transform taking a frame's landmarks (points, 2) onto the reference shape."""
        landmarks = np.asarray(landmarks, dtype=np.float64)
        if landmarks.shape != (self.n_landmarks_, 2):
            raise AAMError(f"landmarks must be ({self.n_landmarks_}, 2), got {landmarks.shape}")
        return similarity(landmarks, self.mean_shape_[: self.n_landmarks_].astype(np.float64))

    def encode(self, frame: np.ndarray, landmarks: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """The AAM parameters of one frame (its motion from ``reference``, by default the canvas frame's).

        Parameters
        ----------
        frame : np.ndarray [shape=(h, w, 3)], uint8 RGB
        landmarks : np.ndarray [shape=(points, 2)], px

        Returns
        -------
        y : np.ndarray [shape=(n_params,)], float32
        """
        return self.encode_many([frame], np.asarray(landmarks)[None], reference)[0]

    def encode_many(self, frames, landmarks: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """The AAM parameters of a sequence of frames (frames, h, w, 3) with landmarks (frames, points, 2):
        (frames, n_params), their motion from ``reference`` (a sentence's; by default the canvas frame's)."""
        landmarks = np.asarray(landmarks, np.float64)
        if len(frames) != len(landmarks):
            raise AAMError(f"{len(frames)} frames but {len(landmarks)} landmark frames")
        return self._project(*self._shape_free(frames, landmarks), reference)

    def _project(self, d_shape: np.ndarray, textures: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """(frames, n_params) ``y`` of aligned mesh offsets and shape-free textures (:meth:`_shape_free`'s),
        their motion from ``reference`` (by default the canvas frame's)."""
        shape0, texture0 = self._origin(reference)
        return ((d_shape - shape0) @ self._shape_to_y + (textures - texture0) @ self._texture_to_y).astype(np.float32)

    def shape(self, y: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """Landmarks of ``y`` at the mean pose: (n_params,) -> (points, 2) px, or (frames, n_params) -> (frames, points, 2)."""
        return self._mesh_shape(y, reference)[..., : self.n_landmarks_, :]

    def placed(self, y: np.ndarray, landmarks: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """The landmarks of (frames, n_params) ``y`` placed at the head pose of the recorded ``landmarks``
        (frames, points, 2) px, as :meth:`render_many` draws them over those frames: (frames, points, 2) px."""
        shapes = self.shape(y, reference)
        if shapes.ndim != 3 or np.shape(landmarks) != shapes.shape:
            raise AAMError(f"parameters {np.shape(y)} and recorded landmarks {np.shape(landmarks)} do not match")
        return self.place(shapes, landmarks)

    def place(self, shapes: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
        """Shapes at the mean pose (frames, points, 2) px put at the head pose of the recorded ``landmarks``
        (frames, points, 2) px, frame by frame: (frames, points, 2) px."""
        shapes, landmarks = np.asarray(shapes, np.float64), np.asarray(landmarks, np.float64)
        if shapes.shape != landmarks.shape:
            raise AAMError(f"shapes {shapes.shape} and recorded landmarks {landmarks.shape} do not match")
        return np.stack([_apply(s, _invert(self.align(lm))) for s, lm in zip(shapes, landmarks)]).astype(np.float32)

    def shape_offsets(self, landmarks: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """Each frame's landmarks (frames, points, 2) px aligned onto the mean pose, less the landmarks of
        ``y = 0`` (the reference's): (frames, points * 2) px, what the parameters' shape part encodes."""
        landmarks = np.asarray(landmarks, np.float64)
        if landmarks.ndim != 3 or landmarks.shape[1:] != (self.n_landmarks_, 2):
            raise AAMError(f"landmarks must be (frames, {self.n_landmarks_}, 2), got {landmarks.shape}")
        rest = self.shape(np.zeros(self.n_params, np.float32), reference).astype(np.float64)
        return np.stack([(_apply(lm, self.align(lm)) - rest).reshape(-1) for lm in landmarks]).astype(np.float32)

    def drawing_model(self, reference: Reference | None = None) -> dict[str, np.ndarray]:
        """The linear maps :meth:`render` applies, for a renderer elsewhere (the live page's WebGL).

        Returns ``mesh_ref`` (vertices, 2) px, the mesh at the mean pose in the reference box's canvas
        coordinates (the texture coordinates); ``mesh_origin`` (vertices, 2) px and ``mesh_basis``
        (n_params, vertices, 2): the mesh of ``y`` at the mean pose is ``mesh_origin + y @ mesh_basis``, put
        over a frame by that frame's :meth:`pose_of`; ``triangles`` (T, 3); ``box`` (x0, y0, x1, y1): the
        reference box whose image of ``y`` is ``box_mean + y @ box_basis``, (bh, bw, 3) and (n_params, bh,
        bw, 3) RGB float32 (the mean frame outside the mesh). ``reference``: what the motion is drawn onto
        (a sentence's, over its own frames; by default the canvas frame's). What this leaves out of
        :meth:`render` is its light match (never drawn onto a face's own reference) and the exact shape of
        its feathering.
        """
        x0, y0, x1, y1 = self._ref_box
        return {"mesh_ref": self.mean_shape_,  # the same vertices at the mean pose: where the box images lie
                "mesh_origin": self._mesh_shape(np.zeros(self.n_params, np.float32), reference),
                "mesh_basis": self._y_to_shape.reshape(self.n_params, -1, 2),
                "triangles": self.triangles_, "box": np.array(self._ref_box),
                "box_mean": self._box_origin(reference).reshape(y1 - y0, x1 - x0, 3),
                "box_basis": self._y_to_box.reshape(self.n_params, y1 - y0, x1 - x0, 3)}

    def pose_of(self, landmarks: np.ndarray) -> np.ndarray:
        """(2, 3) the affine map (a similarity) that puts the mean pose at the head pose of a frame's
        ``landmarks`` (points, 2) px, as :meth:`render_many` places the mesh over that frame: ``p' = A @ (x, y, 1)``."""
        scale, rot, t = _invert(self.align(landmarks))
        return np.concatenate([scale * rot, np.asarray(t, np.float64)[:, None]], axis=1)

    def _mesh_shape(self, y: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """The mesh vertices of ``y`` (landmarks, then the margin points): (..., points + hull, 2) px."""
        y = self._check_params(y)
        shape0 = self.mean_shape_.reshape(-1) + self._origin(reference)[0]
        return (shape0 + y @ self._y_to_shape).reshape(y.shape[:-1] + self.mean_shape_.shape)

    def texture(self, y: np.ndarray, reference: Reference | None = None) -> np.ndarray:
        """Shape-free texture of ``y``: (..., n_params) -> (..., n_pix * 3) RGB float32."""
        y = self._check_params(y)
        return self._origin(reference)[1] + y @ self._y_to_texture

    def _check_params(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float32)
        if y.ndim not in (1, 2) or y.shape[-1] != self.n_params:
            raise AAMError(f"AAM parameters must be (frames, {self.n_params}) or ({self.n_params},), got shape {y.shape}")
        if not np.isfinite(y).all():
            raise AAMError("AAM parameters contain NaN or infinity")
        return y

    # -------------------------------------------------------------------------------------- rendering
    def render(self, y: np.ndarray, *, frame: np.ndarray | None = None,
               landmarks: np.ndarray | None = None, reference: Reference | None = None) -> np.ndarray:
        """Draw one parameter vector (n_params,) over a real frame: (h, w, 3) uint8 RGB.

        ``frame`` (h, w, 3) uint8 with its ``landmarks`` (points, 2) px: the synthesised lower face is
        placed by that frame's head pose and blended into it; by default the canvas frame. ``reference``:
        the sentence's (:meth:`render_many`).
        """
        y = self._check_params(y)
        if y.ndim != 1:
            raise AAMError(f"render takes one vector ({self.n_params},), got shape {y.shape}; use render_many")
        if (frame is None) != (landmarks is None):
            raise AAMError("render needs a frame and its landmarks together")
        frames = None if frame is None else [frame]
        return next(self.render_many(y[None], frames=frames, landmarks=None if landmarks is None else [landmarks],
                                     reference=reference))

    def render_many(self, params: np.ndarray, *, frames=None, landmarks=None, reference: Reference | None = None,
                    chunk: int = 64):
        """Yield the (h, w, 3) uint8 frames of (frames, n_params) parameters; textures made in batches.

        Parameters
        ----------
        params : np.ndarray [shape=(n, n_params)]
        frames : sequence of np.ndarray [shape=(h, w, 3)], uint8 RGB, or None
            The recorded frames to draw over (a sentence's own video): parameter k is drawn over frame
            ``min(k, len(frames) - 1)`` at that frame's head pose, so blinks and head motion are the
            recording's and the same for every set of parameters. None: the canvas frame, for every k.
        landmarks : np.ndarray [shape=(len(frames), points, 2)], px, or None
            The landmarks of ``frames`` (they give each frame's pose).
        reference : Reference or None
            What the motion ``params`` is drawn onto: the sentence's own reference over its recorded frames;
            by default the canvas frame's.
        """
        params = self._check_params(params)
        if params.ndim != 2:
            raise AAMError(f"AAM parameters must be (frames, {self.n_params}), got shape {params.shape}")
        # a face drawn onto the reference of the frame it is drawn over (a sentence's own, or the canvas's over
        # the canvas) has that frame's light already; only whole faces and borrowed references need matching
        match_light = not self.models_motion or (frames is not None and reference is None)
        if frames is None:
            if landmarks is not None:
                raise AAMError("landmarks given without their frames")
            frames, landmarks = [self.canvas_frame_], self.canvas_landmarks_[None]
        landmarks = np.asarray(landmarks, np.float64)
        if len(frames) == 0 or landmarks.shape != (len(frames), self.n_landmarks_, 2):
            raise AAMError(f"{len(frames)} frames need landmarks of shape ({len(frames)}, {self.n_landmarks_}, 2), "
                           f"got {landmarks.shape}")
        poses = {}
        box0 = self._box_origin(reference)
        for start in range(0, len(params), chunk):
            y = params[start : start + chunk]
            for k, (tex_img, shp) in enumerate(zip(self._box_images(y, box0), self._mesh_shape(y, reference)), start):
                j = min(k, len(frames) - 1)
                if j not in poses:
                    poses = {j: _invert(self.align(landmarks[j]))}  # frame <- reference
                    background = self._check_frame(frames[j], self.frame_size)
                yield self._warp(tex_img, _apply(shp.astype(np.float64), poses[j]), background, feather=True,
                                 match_light=match_light)

    def paint(self, texture: np.ndarray, shape: np.ndarray, background: np.ndarray | None = None) -> np.ndarray:
        """Warp a shape-free texture (n_pix * 3,) onto a mesh ``shape`` (points + hull, 2; canvas px), opaque,
        over ``background`` (h, w, 3) uint8 (default the mean frame)."""
        return self._warp(self._texture_images(np.asarray(texture, np.float32)[None])[0], np.asarray(shape), background)

    def _texture_images(self, textures: np.ndarray) -> np.ndarray:
        """(k, n_pix * 3) textures -> (k, box h, box w, 3) uint8 images of the reference box.

        Outside the mesh they hold the mean frame, so bilinear samples at the mesh edge blend into what
        surrounds it.
        """
        rx0, ry0, rx1, ry1 = self._ref_box
        imgs = np.repeat(self.mean_frame_[None, ry0:ry1, rx0:rx1], len(textures), axis=0)
        flat = imgs.reshape(len(textures), -1, 3)
        flat[:, self._ref_flat] = np.clip(textures.reshape(len(textures), -1, 3) + 0.5, 0, 255).astype(np.uint8)
        return imgs

    def _box_origin(self, reference: Reference | None) -> np.ndarray:
        """The reference box's image at y = 0 (box h * box w * 3,): :meth:`_origin`'s texture, the mean frame around it."""
        if reference is None:
            return self._box_mean
        box = self._box_mean.reshape(-1, 3).copy()
        box[self._ref_flat] = self._origin(reference)[1].reshape(-1, 3)
        return box.reshape(-1)

    def _box_images(self, y: np.ndarray, box0: np.ndarray) -> np.ndarray:
        """:meth:`_texture_images` of :meth:`texture` (k, n_params) in one product, no scatter (for clips)."""
        rx0, ry0, rx1, ry1 = self._ref_box
        out = box0 + y @ self._y_to_box  # (k, box h * box w * 3)
        out += 0.5
        np.clip(out, 0, 255, out=out)
        return out.astype(np.uint8).reshape(len(y), ry1 - ry0, rx1 - rx0, 3)

    def _warp(self, tex_img: np.ndarray, shape: np.ndarray, background: np.ndarray | None = None, *,
              feather: bool = False, match_light: bool = True) -> np.ndarray:
        """Piecewise-affine warp of a reference-box texture image onto ``shape`` (points + hull, 2; px).

        Drawn over ``background`` (default the mean frame), opaque (``feather=False``: what the
        reconstruction is measured on) or with its edge feathered into the background, and with
        ``match_light`` its colour matched to the background's (:meth:`_match_seam`).
        """
        import cv2

        canvas = (self.mean_frame_ if background is None else background).copy()
        ids, (x0, y0) = self._triangle_ids(shape)
        if ids is None:
            return canvas
        aff, ok = _triangle_affines(shape.astype(np.float64), self.mean_shape_.astype(np.float64), self.triangles_)
        aff[~ok] = 0
        aff[:, 2] -= self._ref_box[:2]  # offsets into the reference box's coordinates
        h, w = ids.shape
        xx, yy = self._grid_x[y0 : y0 + h, x0 : x0 + w], self._grid_y[y0 : y0 + h, x0 : x0 + w]
        # per-pixel affine coefficients by table look-up on the triangle id (0: outside, maps anywhere)
        lut = np.zeros((256, 6), np.float32)
        lut[1 : len(aff) + 1] = aff.reshape(len(aff), 6)  # rows: (x, y, 1) coefficient of (map_x, map_y)
        c = [cv2.LUT(ids, lut[:, j].copy()) for j in range(6)]
        map_x = xx * c[0] + yy * c[2] + c[4]
        map_y = xx * c[1] + yy * c[3] + c[5]
        warped = cv2.remap(tex_img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        region = canvas[y0 : y0 + h, x0 : x0 + w]
        inside = (ids > 0).view(np.uint8)
        if not feather:
            cv2.copyTo(warped, inside, region)
            return canvas
        warped, alpha = self._match_seam(warped, region, inside, shape, match_light=match_light)
        region[:] = (warped * alpha[..., None] + region * (1 - alpha[..., None]) + 0.5).astype(np.uint8)
        return canvas

    SEAM_CLIP = 30.0  # grey levels: a larger difference at the mesh edge is a shape mismatch, not light

    def _match_seam(self, warped: np.ndarray, background: np.ndarray, inside: np.ndarray, shape: np.ndarray, *,
                    match_light: bool = True):
        """The warped mesh matched to the frame it is drawn into: (colour-matched (h, w, 3) float32, opacity (h, w)).

        Colour (``match_light``): the difference frame - mesh over the mesh's margin band (the surround of
        the lower face, which the frame shows too) is spread smoothly over the whole mesh and added to it:
        a membrane correction in the manner of Poisson image editing, so a recording whose light or skin
        tone differs from the texture's shows no edge; the mesh keeps all its own detail. That is for a
        face whose light is not the frame's own: a whole face predicted as the sessions' average, or the
        canvas's reference over another recording. A sentence's own reference already carries its light
        (as the canvas's does over the canvas),
        and there the band's difference would be the condition's own jaw line against the recording's,
        spread over the cheeks as a colour that differs between conditions: so none is added.
        Opacity: 0 outside, rising smoothly across the margin band to 1 at the landmarks' hull, so the
        lower face itself is fully drawn and its surround (cheek, neck, background, which depend on the
        head's turn) comes mostly from the frame.
        """
        import cv2

        lm = shape[: self.n_landmarks_]
        radius = float(np.sqrt(((lm - lm.mean(0)) ** 2).sum(1).mean()))  # px
        margin = max(self.config.margin * radius, 2.0)  # px: the band between the landmarks' hull and the mesh edge
        dist = cv2.distanceTransform(np.pad(inside, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]  # px to the nearest outside pixel
        t = np.clip((dist - 0.5) / margin, 0, 1)
        alpha = t * t * (3 - 2 * t)  # smoothstep: no visible kink where the fade begins or ends
        if not match_light:
            return warped.astype(np.float32), alpha
        band = ((dist > 0) & (dist <= margin)).astype(np.float32)
        diff = np.clip(background.astype(np.float32) - warped, -self.SEAM_CLIP, self.SEAM_CLIP) * band[..., None]
        # The correction is smooth (sigma of a third of the face's radius), so it is computed at 1/f of the
        # resolution and scaled back up: the two blurs cost f**2 less, and it differs by well under a grey level.
        sigma = 0.35 * radius
        f = max(1, min(4, int(sigma / 3)))
        h, w = band.shape
        small = (max(1, -(-w // f)), max(1, -(-h // f)))
        num = cv2.GaussianBlur(cv2.resize(diff, small, interpolation=cv2.INTER_AREA), (0, 0), sigma / f,
                               borderType=cv2.BORDER_CONSTANT)
        den = cv2.GaussianBlur(cv2.resize(band, small, interpolation=cv2.INTER_AREA), (0, 0), sigma / f,
                               borderType=cv2.BORDER_CONSTANT)
        correction = num / np.maximum(den, 1e-6)[..., None]
        matched = warped + (correction if f == 1 else cv2.resize(correction, (w, h), interpolation=cv2.INTER_LINEAR))
        return matched, alpha

    def _triangle_ids(self, shape: np.ndarray):
        """1 + the index of the triangle covering each pixel centre of ``shape``'s bounding box (0: outside)."""
        import cv2

        h, w = self.frame_size
        x0 = max(int(np.floor(shape[:, 0].min())), 0)
        y0 = max(int(np.floor(shape[:, 1].min())), 0)
        x1 = min(int(np.ceil(shape[:, 0].max())) + 1, w)
        y1 = min(int(np.ceil(shape[:, 1].max())) + 1, h)
        if x1 <= x0 or y1 <= y0:
            return None, (0, 0)
        ids = np.zeros((y1 - y0, x1 - x0), np.uint8)  # at most 254 triangles (checked at fit)
        pts = np.round((shape - [x0, y0]) * 16).astype(np.int32)  # 4 sub-pixel bits
        for t, tri in enumerate(self.triangles_):
            cv2.fillConvexPoly(ids, pts[tri], t + 1, lineType=cv2.LINE_8, shift=4)
        return ids, (x0, y0)

    def mesh_mask(self, landmarks: np.ndarray) -> np.ndarray:
        """(h, w) bool: the pixels of the canvas inside the mesh (with its margin) of ``landmarks`` (points, 2)."""
        mask = np.zeros(self.frame_size, bool)
        ids, (x0, y0) = self._triangle_ids(self._augment(np.asarray(landmarks, np.float64)))
        if ids is not None:
            mask[y0 : y0 + ids.shape[0], x0 : x0 + ids.shape[1]] = ids > 0
        return mask

    def reconstruct(self, frame: np.ndarray, landmarks: np.ndarray,
                    reference: Reference | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The model's reconstruction of a frame at its own pose, drawn opaque over the mean frame (what PSNR
        inside the mesh measures, with no help from the frame's own pixels): (image (h, w, 3) uint8, landmarks
        (points, 2) px). ``reference``: the frame's sentence's."""
        y = self.encode(frame, landmarks, reference)
        mesh = _apply(self._mesh_shape(y, reference).astype(np.float64), _invert(self.align(landmarks)))
        return self.paint(self.texture(y, reference), mesh), mesh[: self.n_landmarks_].astype(np.float32)

    # ------------------------------------------------------------------------------------------ files
    _ARRAYS = ("mean_shape_", "hull_", "shape_components_", "shape_variances_", "triangles_", "pixels_", "pixel_vertices_",
               "barycentric_", "mean_texture_", "texture_components_", "texture_variances_",
               "combined_components_", "combined_variances_", "mean_frame_", "canvas_frame_", "canvas_landmarks_",
               "motion_shape_mean_", "motion_texture_mean_", "canvas_reference_shape_", "canvas_reference_texture_")
    _SCALARS = ("n_landmarks_", "shape_weight_", "shape_share_", "texture_share_", "combined_share_")

    def _state(self) -> dict[str, np.ndarray]:
        meta = {"format": FORMAT, "config": asdict(self.config), **{k: getattr(self, k) for k in self._SCALARS}}
        state = {k: np.ascontiguousarray(getattr(self, k)) for k in self._ARRAYS}
        state["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
        return state

    @property
    def hash(self) -> str:
        """Content hash (sha256, 16 hex digits) of the model's arrays and settings."""
        if getattr(self, "_hash", None) is None:
            self._hash = _content_hash(self._state())
        return self._hash

    def save(self, path: str | os.PathLike) -> None:
        """Write ``aam.npz`` atomically, with the content hash of what it holds."""
        from synthesis.media import atomic_path

        state = self._state()
        self._hash = _content_hash(state)
        state["hash"] = np.frombuffer(self._hash.encode(), dtype=np.uint8)
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **state)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AAM":
        """Read ``aam.npz``; the stored hash must match the stored content. Formats 1 (no mesh margin), 2
        (no canvas frame: it draws over the mean frame at the mean pose, as it did), 3 (whole faces) and 4
        (the canvas nearest the mean shape) load too (:attr:`format_` says which); ``features`` rebuilds a format 4."""
        path = Path(path)
        if not path.is_file():
            raise AAMError(f"{path}: no such AAM file (run `python -m synthesis features` first)")
        try:
            with np.load(path, allow_pickle=False) as z:
                state = {k: z[k] for k in z.files}
            stored = bytes(state.pop("hash")).decode()
            meta = json.loads(bytes(state["meta"]).decode())
        except Exception as exc:
            raise AAMError(f"{path}: not an AAM file ({exc})") from exc
        if _content_hash(state) != stored:
            raise AAMError(f"{path}: content does not match its hash (corrupt or edited)")
        if meta.get("format") == 1:  # before the mesh margin: same model with no margin points
            meta["config"]["margin"] = 0.0
            meta["n_landmarks_"] = len(state["mean_shape_"])
            state["hull_"] = np.zeros(0, np.int32)
        if meta.get("format") in (1, 2):  # before the canvas frame: the mean frame at the mean pose
            state["canvas_frame_"] = state["mean_frame_"]
            state["canvas_landmarks_"] = state["mean_shape_"][: meta["n_landmarks_"]]
        if meta.get("format") in (1, 2, 3):  # whole faces, no references: y = 0 is the mean face, as it was
            state["motion_shape_mean_"] = np.zeros(state["mean_shape_"].size, np.float32)
            state["motion_texture_mean_"] = np.zeros_like(state["mean_texture_"])
            state["canvas_reference_shape_"] = state["motion_shape_mean_"]
            state["canvas_reference_texture_"] = state["mean_texture_"] - state["motion_texture_mean_"]
        elif meta.get("format") not in (4, FORMAT):  # 4: the same model, its canvas a half-open mouth
            raise AAMError(f"{path}: AAM format {meta.get('format')} is not {FORMAT}; rebuild it with "
                           f"`python -m synthesis features CORPUS --force`")
        try:
            aam = cls(AAMConfig(**meta["config"]))
            for k in cls._ARRAYS:
                setattr(aam, k, state[k])
            for k in cls._SCALARS:
                setattr(aam, k, meta[k])
            aam.format_ = meta["format"]
        except (KeyError, TypeError) as exc:
            raise AAMError(f"{path}: not a complete AAM file (no {exc})") from exc
        aam._prepare()
        aam._hash = stored
        return aam

    def summary(self) -> str:
        return (f"AAM: {self.n_params} parameters{' of the speech motion' if self.models_motion else ''} keeping {100 * self.combined_share_:.2f}% of the combined variance; "
                f"shape {len(self.shape_components_)} modes ({100 * self.shape_share_:.2f}%), appearance "
                f"{len(self.texture_components_)} modes ({100 * self.texture_share_:.2f}%) over "
                f"{len(self.pixels_)} pixels, {len(self.triangles_)} triangles")


def _content_hash(state: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(state):
        a = np.ascontiguousarray(state[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def aam_hash(path: str | os.PathLike) -> str:
    """The content hash stored in an ``aam.npz`` (read without loading the model)."""
    path = Path(path)
    if not path.is_file():
        raise AAMError(f"{path}: no such AAM file")
    try:
        with np.load(path, allow_pickle=False) as z:
            return bytes(z["hash"]).decode()
    except Exception as exc:
        raise AAMError(f"{path}: not an AAM file ({exc})") from exc


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Peak signal-to-noise ratio, dB, of two uint8 images (peak 255), over the pixels of ``mask`` (h, w)."""
    d = a.astype(np.float64) - b.astype(np.float64)
    if mask is not None:
        d = d[mask]
    mse = float(np.mean(d**2))
    return float("inf") if mse == 0 else 10 * np.log10(255.0**2 / mse)
