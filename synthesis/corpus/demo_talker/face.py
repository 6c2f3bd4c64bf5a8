"""The demo talker's face: lower-face geometry from the synthesiser's articulators, 34 landmarks, rendering.

A frontal, stylised lower face (no real person's likeness): outer and inner lip contours, upper and
lower teeth, the tongue tip, the dark oral cavity, the jaw and chin line and the nostrils. The geometry
is one function of four VocalTractLab tract parameters per frame:

- ``LD`` lip distance, cm: the inner-lip opening (negative: pressed lips, thinner, contours never cross),
- ``LP`` lip protrusion, cm: a narrower, rounder, fuller mouth,
- ``JA`` jaw angle, degrees (0 closed .. -7 open): chin and lower teeth,
- ``TTX``, ``TTY`` tongue tip, cm: where the tip shows inside the open mouth.

The synthesiser leaves the lips apart in silence, so :func:`rest_weight` gives a closed, relaxed rest
posture in ``sil`` and ``sp``, blended in and out, and :func:`face_params` mixes it in. The 34 landmarks
(:data:`LANDMARK_NAMES`) are points of the very curves that are drawn, so they follow the image exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIZE = 256  # output frames are SIZE x SIZE RGB
_SS = 2  # supersampling factor of the renderer (anti-aliasing on top of LINE_AA)
_SHIFT = 4  # sub-pixel bits for cv2 polygon coordinates

CX = 128.0  # face midline, px
MOUTH_Y = 150.0  # mouth line (lip corners at rest), px
LIP_PX_PER_CM = 28.0  # inner-lip opening per cm of VocalTractLab lip distance
MOUTH_HALF_WIDTH = 54.0  # px at LP = 0
MIN_GAP = 0.6  # px: pressed lips keep this sliver so that no landmark triangle degenerates
JAW_PX_PER_DEG = 3.5  # chin drop per degree of jaw opening beyond JAW_CLOSED_DEG
JAW_CLOSED_DEG = -2.0

#: The closed, relaxed rest posture of sil and sp (VocalTractLab units).
REST = {"LD": -0.03, "LP": 0.0, "JA": -2.4, "TTX": 4.0, "TTY": -1.0}
REST_RAMP_S = 0.08  # blend in and out of the rest posture over this time (inside the pause)
BILABIALS = ("p", "b", "m")

# parameters (u in [-1, 1] along the mouth width) of the landmark points on each curve
_OUTER_U = (-0.7, -0.35, 0.0, 0.35, 0.7)
_INNER_U = (-0.5, 0.0, 0.5)
_JAW_N = 11

LANDMARK_NAMES = (
    ["outer_lip_left_corner"] + [f"outer_lip_upper_{i}" for i in range(5)] + ["outer_lip_right_corner"]
    + [f"outer_lip_lower_{i}" for i in range(5)]  # right to left
    + ["inner_lip_left_corner"] + [f"inner_lip_upper_{i}" for i in range(3)] + ["inner_lip_right_corner"]
    + [f"inner_lip_lower_{i}" for i in range(3)]  # right to left
    + [f"jaw_{i:02d}" for i in range(_JAW_N)]  # left to right through the chin
    + ["nostril_left", "subnasale", "nostril_right"]
)
assert len(LANDMARK_NAMES) == 34

SKIN = np.array([222, 178, 150], np.float32)
NECK = np.array([170, 128, 104], np.float32)
UPPER_LIP = np.array([168, 84, 88], np.float32)
LOWER_LIP = np.array([190, 100, 102], np.float32)
CAVITY = np.array([46, 12, 18], np.float32)
TEETH = np.array([236, 232, 218], np.float32)
TONGUE = np.array([200, 92, 104], np.float32)
NOSTRIL = np.array([96, 52, 46], np.float32)


@dataclass(frozen=True)
class FaceParams:
    """Per-frame face controls, arrays of shape (frames,), in VocalTractLab units (see module doc)."""

    LD: np.ndarray
    LP: np.ndarray
    JA: np.ndarray
    TTX: np.ndarray
    TTY: np.ndarray

    def __len__(self) -> int:
        return len(self.LD)

    def frame(self, k: int) -> dict[str, float]:
        return {n: float(getattr(self, n)[k]) for n in ("LD", "LP", "JA", "TTX", "TTY")}


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def rest_weight(phones, times: np.ndarray, *, ramp_s: float = REST_RAMP_S) -> np.ndarray:
    """Weight of the rest posture at ``times`` (s): 1 inside ``sil``/``sp``, 0 in speech, smooth ramps.

    The ramps lie inside the pause (at most half of it each side), so speech phones keep the
    synthesiser's articulation, with one exception: a bilabial (/p b m/) next to a pause keeps the
    closed rest lips through it and ramps inside its own half nearest the speech. (The synthesiser
    starts every phrase from its open neutral posture, so its lips would still be closing during a
    phrase-initial /b/.)

    Parameters
    ----------
    phones : list of Phone (start, end seconds; label)
    times : np.ndarray [shape=(frames,)], seconds
    """
    w = np.zeros(len(times))
    for i, p in enumerate(phones):
        if p.label not in ("sil", "sp"):
            continue
        a, b = p.start, p.end
        r_in = r_out = min(ramp_s, (p.end - p.start) / 2)
        if i > 0 and phones[i - 1].label in BILABIALS:
            a, r_in = phones[i - 1].start, min(ramp_s, phones[i - 1].duration / 2)
        if i < len(phones) - 1 and phones[i + 1].label in BILABIALS:
            b, r_out = phones[i + 1].end, min(ramp_s, phones[i + 1].duration / 2)
        up = _smoothstep((times - a) / r_in) if i > 0 else np.ones_like(times)
        down = _smoothstep((b - times) / r_out) if i < len(phones) - 1 else np.ones_like(times)
        inside = (times >= a) & (times < b)
        w = np.maximum(w, np.where(inside, np.minimum(up, down), 0.0))
    return w


def face_params(tract: dict[str, np.ndarray], rest: np.ndarray) -> FaceParams:
    """Mix the synthesiser's trajectories (frames,) with the rest posture by weight ``rest`` (frames,)."""
    return FaceParams(**{n: (1 - rest) * np.asarray(tract[n], float) + rest * REST[n] for n in REST})


# ------------------------------------------------------------------------------------------ geometry
@dataclass(frozen=True)
class Geometry:
    """One frame's face curves, px in the SIZE x SIZE frame; each curve an (n, 2) array of (x, y)."""

    outer_upper: np.ndarray  # left corner -> right corner
    outer_lower: np.ndarray  # left corner -> right corner
    inner_upper: np.ndarray
    inner_lower: np.ndarray
    jaw: np.ndarray  # left -> right through the chin
    upper_teeth_y: float  # bottom edge of the upper teeth
    lower_teeth_y: float  # top edge of the lower teeth
    teeth_half_width: float
    tongue: tuple[float, float, float, float]  # centre x, centre y, radius x, radius y
    gap: float  # inner-lip opening at the midline, px
    landmarks: np.ndarray  # (34, 2)


def _shape(u: np.ndarray, p: float) -> np.ndarray:
    return np.clip(1 - u * u, 0, 1) ** p


def geometry(ld: float, lp: float, ja: float, ttx: float, tty: float, *, n_curve: int = 33) -> Geometry:
    """The face curves and the 34 landmarks for one frame of controls (VocalTractLab units)."""
    gap = max(LIP_PX_PER_CM * min(ld, 2.0), MIN_GAP)  # inner opening at the midline, px
    pressed = float(np.clip(-ld / 0.3, 0, 1))
    rnd = float(np.clip(lp, 0, 1.2))
    hw = MOUTH_HALF_WIDTH * (1 - 0.22 * float(np.clip(lp, -1, 1.2))) * (1 - 0.06 * gap / LIP_PX_PER_CM)
    hwi = hw - 5.0  # inner corners sit inside the outer ones
    p = 0.85 - 0.45 * min(rnd, 1.0)  # smaller: a fuller, rounder opening
    t_up = 11.0 * (1 + 0.25 * rnd) * (1 - 0.35 * pressed)
    t_lo = 14.0 * (1 + 0.3 * rnd) * (1 - 0.35 * pressed)
    g_up, g_lo = 0.3 * gap, 0.7 * gap
    y0 = MOUTH_Y

    def upper_outer(u):
        u = np.asarray(u, float)
        bow = 1.6 * np.exp(-(u / 0.12) ** 2) - 1.2 * np.exp(-((np.abs(u) - 0.3) / 0.15) ** 2)
        return np.stack([CX + hw * u, y0 - g_up * _shape(u, p) - t_up * (0.35 + 0.65 * _shape(u, 0.7)) + bow], 1)

    def lower_outer(u):
        u = np.asarray(u, float)
        return np.stack([CX + hw * u, y0 + g_lo * _shape(u, p) + t_lo * (0.3 + 0.7 * _shape(u, 0.6))], 1)

    def upper_inner(u):
        u = np.asarray(u, float)
        return np.stack([CX + hwi * u, y0 - g_up * _shape(u, p)], 1)

    def lower_inner(u):
        u = np.asarray(u, float)
        return np.stack([CX + hwi * u, y0 + g_lo * _shape(u, p)], 1)

    uc = np.linspace(-1, 1, n_curve)
    ou, ol = upper_outer(uc), lower_outer(uc)
    ou[[0, -1], 1] = ol[[0, -1], 1] = y0
    iu, il = upper_inner(uc), lower_inner(uc)

    jaw_open = float(np.clip(JAW_CLOSED_DEG - ja, 0, 5))
    chin_y = 222.0 + JAW_PX_PER_DEG * jaw_open + 0.25 * gap
    phi = np.linspace(0, np.pi, _JAW_N)
    jaw = np.stack([CX - 118.0 * np.cos(phi), 64.0 + (chin_y - 64.0) * np.sin(phi) ** 0.55], 1)

    upper_teeth_y = y0 + 1.0
    lower_teeth_y = y0 + 2.5 + 3.0 * jaw_open + 0.3 * gap
    tip_high = float(np.clip((tty + 1.5) / 2.0, 0, 1))
    tip_front = float(np.clip((ttx - 3.0) / 2.5, 0, 1))
    ty = lower_teeth_y + 5.0 - tip_high * (lower_teeth_y - upper_teeth_y + 4.0)
    tongue = (CX, ty, 11.0 + 9.0 * tip_front, 5.0 + 4.0 * tip_front)

    nose = np.array([[CX - 17.0, 58.0], [CX, 66.0], [CX + 17.0, 58.0]])
    ou_l, ol_l = upper_outer(_OUTER_U), lower_outer(_OUTER_U)[::-1]
    iu_l, il_l = upper_inner(_INNER_U), lower_inner(_INNER_U)[::-1]
    landmarks = np.concatenate([
        [[CX - hw, y0]], ou_l, [[CX + hw, y0]], ol_l,
        [[CX - hwi, y0]], iu_l, [[CX + hwi, y0]], il_l,
        jaw, nose,
    ]).astype(np.float32)
    return Geometry(ou, ol, iu, il, jaw, upper_teeth_y, lower_teeth_y, 0.62 * hw, tongue, gap, landmarks)


def landmarks_for(params: FaceParams) -> np.ndarray:
    """(frames, 34, 2) float32 landmark positions, px."""
    return np.stack([geometry(**{k.lower(): v for k, v in params.frame(i).items()}).landmarks
                     for i in range(len(params))])


# ------------------------------------------------------------------------------------------ rendering
class Renderer:
    """Draws :class:`Geometry` frames: (SIZE, SIZE, 3) uint8 RGB, anti-aliased and shaded."""

    def __init__(self):
        import cv2

        self.cv2 = cv2
        n = SIZE * _SS
        yy, xx = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32)
        # soft light from above-front: brighter on the midline and the upper face, darker to the sides
        r2 = ((xx - CX) / 150.0) ** 2 + ((yy - 110.0) / 190.0) ** 2
        self.shade = (1.08 - 0.35 * r2).clip(0.55, 1.1)[..., None].astype(np.float32)
        base = np.empty((n, n, 3), np.float32)
        base[:] = NECK * (0.85 + 0.15 * np.linspace(1, 0, n)[:, None, None])
        self.neck = base.astype(np.uint8)

    def _poly(self, img, pts, color):
        s = _SS * (1 << _SHIFT)
        self.cv2.fillPoly(img, [np.round(np.asarray(pts) * s).astype(np.int32)], color=tuple(float(c) for c in color),
                          lineType=self.cv2.LINE_AA, shift=_SHIFT)

    def _ellipse(self, img, cx, cy, rx, ry, color):
        s = _SS * (1 << _SHIFT)
        self.cv2.ellipse(img, (int(round(cx * s)), int(round(cy * s))), (int(round(rx * s)), int(round(ry * s))),
                         0, 0, 360, tuple(float(c) for c in color), -1, self.cv2.LINE_AA, _SHIFT)

    def render(self, g: Geometry) -> np.ndarray:
        cv2 = self.cv2
        img = self.neck.copy()
        face = np.concatenate([[[0, 0], [SIZE, 0], [SIZE, g.jaw[-1, 1] - 4]], g.jaw[::-1], [[0, g.jaw[0, 1] - 4]]])
        self._poly(img, face + [0, 3], SKIN * 0.8)  # the shadow under the jaw line
        self._poly(img, face, SKIN)
        # nose: the tip's underside, alae and nostrils
        self._ellipse(img, CX, 40, 34, 22, SKIN * 1.04)
        self._ellipse(img, CX - 24, 52, 13, 10, SKIN * 0.9)
        self._ellipse(img, CX + 24, 52, 13, 10, SKIN * 0.9)
        self._ellipse(img, CX - 14, 57, 8, 4.5, NOSTRIL)
        self._ellipse(img, CX + 14, 57, 8, 4.5, NOSTRIL)
        self._ellipse(img, CX, 86, 9, 14, SKIN * 0.92)  # philtrum
        # lips: the whole mouth in the lower-lip colour, the upper lip over it, then the opening
        self._poly(img, np.concatenate([g.outer_upper, g.outer_lower[::-1]]), LOWER_LIP)
        mid = g.outer_lower[len(g.outer_lower) // 2]
        self._ellipse(img, mid[0], mid[1] - 0.45 * (mid[1] - g.inner_lower[len(g.inner_lower) // 2, 1]),
                      0.35 * (g.outer_lower[-1, 0] - g.outer_lower[0, 0]) / 2, 2.2, LOWER_LIP * 1.12)  # highlight
        self._poly(img, np.concatenate([g.outer_upper, g.inner_upper[::-1]]), UPPER_LIP)
        self._mouth_inside(img, g)
        out = cv2.resize(img, (SIZE, SIZE), interpolation=cv2.INTER_AREA)
        return np.clip(out.astype(np.float32) * self.shade, 0, 255).astype(np.uint8)

    def _mouth_inside(self, img, g: Geometry) -> None:
        inner = np.concatenate([g.inner_upper, g.inner_lower[::-1]])
        x0, y0 = np.floor(inner.min(0)).astype(int) - 2
        x1, y1 = np.ceil(inner.max(0)).astype(int) + 2
        if y1 - y0 < 3:
            self._poly(img, np.concatenate([g.inner_upper, g.inner_lower[::-1]]), (UPPER_LIP + LOWER_LIP) * 0.35)
            return
        s = _SS
        box = (slice(y0 * s, y1 * s), slice(x0 * s, x1 * s))
        layer = np.empty((( y1 - y0) * s, (x1 - x0) * s, 3), np.uint8)
        layer[:] = CAVITY.astype(np.uint8)
        off = np.array([x0, y0], float)
        cx = g.tongue[0] - x0
        tongue = CAVITY + float(np.clip((g.gap - 2.0) / 4.0, 0.0, 1.0)) * (TONGUE - CAVITY)
        self._ellipse(layer, cx, g.tongue[1] - y0, g.tongue[2], g.tongue[3], tongue)
        self._ellipse(layer, cx, g.tongue[1] - y0 - 0.4 * g.tongue[3], g.tongue[2] * 0.6, g.tongue[3] * 0.35,
                      tongue * 1.12)
        tw = g.teeth_half_width
        # in a barely parted mouth the teeth are in shadow: they fade in as the lips open
        lit = float(np.clip((g.gap - 2.0) / 4.0, 0.0, 1.0))
        teeth = CAVITY + lit * (TEETH - CAVITY)
        self._poly(layer, np.array([[CX - tw, y0 - 20], [CX + tw, y0 - 20], [CX + tw, g.upper_teeth_y - 1.5],
                                    [CX, g.upper_teeth_y], [CX - tw, g.upper_teeth_y - 1.5]]) - off, teeth)
        self._poly(layer, np.array([[CX - tw * 0.9, g.lower_teeth_y + 1.2], [CX, g.lower_teeth_y],
                                    [CX + tw * 0.9, g.lower_teeth_y + 1.2], [CX + tw * 0.9, y1 + 20],
                                    [CX - tw * 0.9, y1 + 20]]) - off, teeth * 0.93)
        mask = np.zeros(layer.shape[:2], np.uint8)
        self._poly(mask, inner - off, (255,))
        region = img[box]
        a = (mask.astype(np.float32) / 255.0)[..., None]
        region[:] = (layer * a + region * (1 - a)).astype(np.uint8)


def render_frames(params: FaceParams) -> tuple[list[np.ndarray], np.ndarray]:
    """Render every frame of ``params``: (list of (SIZE, SIZE, 3) uint8 frames, (frames, 34, 2) landmarks)."""
    r = Renderer()
    frames, lms = [], []
    for k in range(len(params)):
        g = geometry(**{n.lower(): v for n, v in params.frame(k).items()})
        frames.append(r.render(g))
        lms.append(g.landmarks)
    return frames, np.stack(lms)


def inner_lip_opening(landmarks: np.ndarray) -> np.ndarray:
    """Inner-lip opening at the midline, px: (frames,) from (frames, 34, 2) landmarks."""
    i = LANDMARK_NAMES.index
    return landmarks[:, i("inner_lip_lower_1"), 1] - landmarks[:, i("inner_lip_upper_1"), 1]


def mouth_width(landmarks: np.ndarray) -> np.ndarray:
    """Outer lip corner to corner, px: (frames,)."""
    i = LANDMARK_NAMES.index
    return landmarks[:, i("outer_lip_right_corner"), 0] - landmarks[:, i("outer_lip_left_corner"), 0]
