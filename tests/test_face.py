"""The demo talker's face: geometry from the articulators, landmarks, rest posture, rendering."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import Delaunay

from synthesis.corpus.demo_talker import face
from synthesis.corpus import Phone

# the range of each control VocalTractLab allows (LD, LP, JA, TTX, TTY)
GRID = list(itertools.product([-0.5, -0.05, 0.0, 0.3, 1.0, 2.5], [-1.0, 0.0, 0.5, 1.0], [-7.0, -4.0, -2.0, 0.0],
                              [1.5, 5.5], [-3.0, 2.5]))


def _geom(ld=0.0, lp=0.0, ja=-2.4, ttx=4.0, tty=-1.0):
    return face.geometry(ld, lp, ja, ttx, tty)


def _signed_areas(points, triangles):
    a, b, c = (points[..., triangles[:, i], :] for i in range(3))
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def test_there_are_34_named_landmarks_inside_the_frame():
    lm = np.stack([face.geometry(*g).landmarks for g in GRID])
    assert lm.shape == (len(GRID), 34, 2) and lm.dtype == np.float32
    assert len(set(face.LANDMARK_NAMES)) == 34
    assert (lm >= 0).all() and (lm <= face.SIZE).all()


def test_no_mesh_triangle_flips_anywhere_in_the_control_range():
    lm = np.stack([face.geometry(*g).landmarks for g in GRID]).astype(np.float64)
    mean = lm.mean(0)
    tri = Delaunay(mean).simplices
    ref = np.sign(_signed_areas(mean, tri))
    areas = _signed_areas(lm, tri)
    assert (np.sign(areas) == ref).all()
    assert np.abs(areas).min() > 0.5  # px^2: none degenerates either


def test_pressed_lips_never_cross_and_get_thinner():
    rest, pressed = _geom(ld=0.0), _geom(ld=-0.5)
    op = face.inner_lip_opening(np.stack([rest.landmarks, pressed.landmarks]))
    assert op == pytest.approx([face.MIN_GAP, face.MIN_GAP], abs=1e-4)
    assert (pressed.inner_lower[:, 1] >= pressed.inner_upper[:, 1]).all()
    thickness = lambda g: (g.outer_lower[:, 1] - g.outer_upper[:, 1]).max()  # noqa: E731
    assert thickness(pressed) < thickness(rest)


def test_the_outer_contour_encloses_the_inner_one():
    for g in map(lambda c: face.geometry(*c), GRID):
        x = g.inner_upper[:, 0]
        assert (np.interp(x, g.outer_upper[:, 0], g.outer_upper[:, 1]) < g.inner_upper[:, 1]).all()
        assert (np.interp(x, g.outer_lower[:, 0], g.outer_lower[:, 1]) > g.inner_lower[:, 1]).all()


def test_lip_distance_opens_protrusion_narrows_and_the_jaw_lowers_the_chin():
    lm = lambda **kw: _geom(**kw).landmarks[None]  # noqa: E731
    assert face.inner_lip_opening(lm(ld=1.0))[0] > 20 * face.inner_lip_opening(lm(ld=0.0))[0]
    assert face.mouth_width(lm(lp=1.0))[0] < 0.85 * face.mouth_width(lm(lp=0.0))[0]
    chin = face.LANDMARK_NAMES.index("jaw_05")
    assert lm(ja=-6.0)[0, chin, 1] > lm(ja=-2.0)[0, chin, 1] + 10


def test_the_rest_weight_is_one_in_pauses_zero_in_speech_and_blends_smoothly():
    phones = [Phone(0.0, 0.5, "sil"), Phone(0.5, 0.7, "aa"), Phone(0.7, 0.9, "sp"), Phone(0.9, 1.1, "n"),
              Phone(1.1, 1.5, "sil")]
    t = np.arange(0, 1.5, 0.001)
    w = face.rest_weight(phones, t)
    assert w[t < 0.42].min() == 1.0 and w[(t > 1.18)].min() == 1.0  # the utterance ends stay at rest
    assert w[(t >= 0.5) & (t < 0.7)].max() == 0.0 and w[(t >= 0.9) & (t < 1.1)].max() == 0.0
    assert w[np.argmin(np.abs(t - 0.8))] == 1.0  # the middle of the pause
    assert np.abs(np.diff(w)).max() < 0.05  # no jumps at 1 ms steps
    assert 0 < w[np.argmin(np.abs(t - 0.46))] < 1  # ramping in before speech starts


def test_a_bilabial_next_to_a_pause_keeps_the_lips_closed_and_releases_at_its_end():
    phones = [Phone(0.0, 0.5, "sil"), Phone(0.5, 0.6, "b"), Phone(0.6, 0.8, "aa"), Phone(0.8, 0.9, "m"),
              Phone(0.9, 1.2, "sil")]
    t = np.arange(0, 1.2, 0.001)
    w = face.rest_weight(phones, t)
    assert w[(t >= 0.5) & (t < 0.55)].min() == 1.0  # the first half of the /b/ is closed
    assert 0 < w[np.argmin(np.abs(t - 0.58))] < 1 and w[(t >= 0.6) & (t < 0.8)].max() == 0.0
    assert w[(t >= 0.85) & (t < 1.2)].min() == 1.0 and 0 < w[np.argmin(np.abs(t - 0.82))] < 1


def test_face_params_mix_in_the_closed_rest_posture():
    tract = {n: np.full(3, 0.9 if n == "LD" else 0.0) for n in ("LD", "LP", "JA", "TTX", "TTY")}
    p = face.face_params(tract, np.array([0.0, 0.5, 1.0]))
    assert p.LD == pytest.approx([0.9, (0.9 + face.REST["LD"]) / 2, face.REST["LD"]])


def test_rendered_frames_show_a_dark_cavity_teeth_and_tongue_only_when_open():
    r = face.Renderer()
    closed, open_ = r.render(_geom(ld=0.0)), r.render(_geom(ld=1.0, ja=-4.0, tty=0.5))
    assert closed.shape == open_.shape == (face.SIZE, face.SIZE, 3) and closed.dtype == np.uint8
    mouth = (slice(int(face.MOUTH_Y) - 8, int(face.MOUTH_Y) + 20), slice(int(face.CX) - 20, int(face.CX) + 20))
    dark = lambda im: (im[mouth].sum(-1) < 150).mean()  # noqa: E731
    bright = lambda im: (im[mouth].min(-1) > 200).mean()  # noqa: E731
    assert dark(closed) < 0.05 < 0.1 < dark(open_)  # the closed lips leave a dark line, the open mouth a cavity
    assert bright(closed) < 0.01 < bright(open_)  # the teeth
    tongue_hi, tongue_lo = r.render(_geom(ld=1.0, tty=2.0)), r.render(_geom(ld=1.0, tty=-3.0))
    assert np.abs(tongue_hi.astype(int) - tongue_lo.astype(int))[mouth].mean() > 2


def test_rendering_is_anti_aliased_and_shaded():
    im = face.Renderer().render(_geom(ld=0.6)).astype(int)
    row = im[int(face.MOUTH_Y) - 30 : int(face.MOUTH_Y) + 40, int(face.CX), 0]
    assert len(np.unique(row)) > 20  # edges and shading give intermediate values, not flat colours
    cheek_left, cheek_mid = im[100, 40].sum(), im[100, 128].sum()
    assert cheek_mid > cheek_left + 20  # lit from the front
