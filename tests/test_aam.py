"""The Active Appearance Model: reconstruction quality, Procrustes invariance, the warp, files and errors."""
from __future__ import annotations

import numpy as np
import pytest

from synthesis.corpus.demo_talker import face
from synthesis.features.aam import AAM, AAMConfig, AAMError, aam_hash, psnr


def face_clip(n: int, seed: int):
    """``n`` frames of the demo talker's face moving smoothly at random: (frames list, (n, 34, 2) landmarks)."""
    rng = np.random.default_rng(seed)

    def smooth(lo, hi):
        x = np.convolve(np.cumsum(rng.standard_normal(n + 20)), np.ones(9) / 9, "same")[10:-10]
        return lo + (hi - lo) * (x - x.min()) / (np.ptp(x) + 1e-9)

    params = face.FaceParams(LD=smooth(-0.05, 1.4), LP=smooth(0, 0.8), JA=smooth(-7, -2),
                             TTX=smooth(3.5, 4.5), TTY=smooth(-1.5, 0))
    return face.render_frames(params)


@pytest.fixture(scope="module")
def training():
    return face_clip(360, seed=1)


@pytest.fixture(scope="module")
def trained(training):
    return AAM(AAMConfig(max_frames=240)).fit(*training)


@pytest.fixture(scope="module")
def unseen():
    return face_clip(12, seed=2)


def test_unseen_frames_are_reconstructed_within_30_db_and_1_px(trained, unseen):
    psnrs = []
    for frame, lm in zip(*unseen):
        image, shape = trained.reconstruct(frame, lm)
        psnrs.append(psnr(image, frame, trained.mesh_mask(lm)))
        assert np.sqrt(((shape - lm) ** 2).sum(1).mean()) <= 1.0
    # 360 training frames cover the widest openings thinly: those few frames reach ~28 dB
    assert np.mean(psnrs) >= 30 and min(psnrs) >= 25, psnrs


def test_it_keeps_the_stated_variance_in_at_most_47_dimensions(trained):
    assert 1 <= trained.n_params <= 47
    assert trained.combined_share_ >= 0.995 - 1e-9
    assert trained.shape_share_ >= 0.999 - 1e-9 and trained.texture_share_ >= 0.99 - 1e-9
    small = AAM(AAMConfig(max_dims=3, max_frames=40)).fit(*face_clip(40, seed=3))
    assert small.n_params == 3 and small.combined_share_ < 0.995


def test_the_warp_into_the_mean_shape_and_back_is_faithful(trained, unseen):
    # sampled into the mean shape and painted back onto its own landmarks, a frame loses only what two
    # bilinear resamplings lose (most where a wide-open mouth is squeezed into the mean mouth)
    for frame, lm in zip(*unseen):
        mesh = trained._augment(lm)
        back = trained.paint(trained._sample(frame, mesh), mesh)
        assert psnr(back, frame, trained.mesh_mask(lm)) > 35


def test_encoding_ignores_head_pose(trained, unseen):
    import cv2

    frame, lm = unseen[0][5], unseen[1][5]
    # the same face moved 6 px right, 4 px up and turned 3 degrees about the mouth
    m = cv2.getRotationMatrix2D((128.0, 150.0), 3.0, 1.0)
    m[:, 2] += [6, -4]
    moved = cv2.warpAffine(frame, m, (256, 256), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    moved_lm = lm @ m[:, :2].T + m[:, 2]
    y, y_moved = trained.encode(frame, lm), trained.encode(moved, moved_lm)
    assert np.abs(trained.shape(y) - trained.shape(y_moved)).max() < 0.3  # px
    # the moved face is encoded nearer to itself than to any other frame (resampling blurs it a little)
    others = np.stack([trained.encode(f, l) for f, l in zip(*unseen)])
    dist = np.linalg.norm(others - y_moved, axis=1)
    assert np.argmin(dist) == 5 and np.sort(dist)[1] > 3 * dist[5]


def _placed(aam, y, landmarks):
    """The landmarks of ``y`` placed at the head pose of a frame with ``landmarks``."""
    from synthesis.features.aam import _apply, _invert

    return _apply(aam.shape(y).astype(np.float64), _invert(aam.align(landmarks)))


def test_render_draws_over_a_real_training_frame_at_its_pose(trained, training):
    frames, landmarks = training
    (k,) = [i for i, f in enumerate(frames) if np.array_equal(f, trained.canvas_frame_)]
    assert np.array_equal(trained.canvas_landmarks_, landmarks[k])
    zero = trained.render(np.zeros(trained.n_params, np.float32))
    assert zero.shape == trained.canvas_frame_.shape and zero.dtype == np.uint8
    changed = (zero != trained.canvas_frame_).any(-1)
    mesh = trained.mesh_mask(_placed(trained, np.zeros(trained.n_params), trained.canvas_landmarks_))
    assert changed.any() and not (changed & ~mesh).any()  # only the mesh is drawn, nothing around it
    frames = list(trained.render_many(np.zeros((3, trained.n_params), np.float32)))
    assert all(np.array_equal(f, zero) for f in frames)


def test_over_recorded_frames_the_face_follows_each_frames_head_pose(trained, unseen):
    import cv2

    frame, lm = unseen[0][5], unseen[1][5]
    m = cv2.getRotationMatrix2D((128.0, 150.0), 3.0, 1.0)  # the head turned 3 degrees, moved 6 px right, 4 up
    m[:, 2] += [6, -4]
    moved = cv2.warpAffine(frame, m, (256, 256), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    moved_lm = lm @ m[:, :2].T + m[:, 2]
    y = trained.encode(unseen[0][2], unseen[1][2])  # another frame's mouth
    still, turned = trained.render(y, frame=frame, landmarks=lm), trained.render(y, frame=moved, landmarks=moved_lm)
    expected = cv2.warpAffine(still, m, (256, 256), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    mesh = trained.mesh_mask(_placed(trained, y, moved_lm))
    assert psnr(turned, expected, mesh) > 30
    assert np.array_equal(turned[~mesh], moved[~mesh])  # the recorded frame itself everywhere else
    # drawn over its own frame, a frame's encoding gives that frame back
    own = trained.render(trained.encode(frame, lm), frame=frame, landmarks=lm)
    assert psnr(own, frame) > 30


def test_the_seam_fades_into_the_recorded_frame_and_follows_its_light(trained, unseen):
    import cv2

    frame, lm = unseen[0][8], unseen[1][8]
    y = trained.encode(unseen[0][0], unseen[1][0])  # another frame's lower face
    drawn = trained.render(y, frame=frame, landmarks=lm).astype(np.float32)
    placed = _placed(trained, y, lm)
    opaque = trained.paint(trained.texture(y), trained._augment(placed)).astype(np.float32)  # as the AAM draws it
    mesh = trained.mesh_mask(placed).astype(np.uint8)
    edge = (mesh - cv2.erode(mesh, np.ones((3, 3), np.uint8))).astype(bool)
    assert np.abs(drawn - frame)[edge].mean() < 0.2 * np.abs(opaque - frame)[edge].mean()
    hull = np.zeros_like(mesh)
    cv2.fillConvexPoly(hull, cv2.convexHull(placed.round().astype(np.int32)), 1)
    hull = cv2.erode(hull, np.ones((5, 5), np.uint8)).astype(bool)
    # inside the lower face only a smooth colour offset is added: every detail of the AAM's drawing stays
    offset = drawn - opaque
    assert np.abs(offset - cv2.GaussianBlur(offset, (0, 0), 2.0))[hull].mean() < 1.0
    # a recording lit 20 grey levels darker than the frames the AAM learnt gets a lower face 20 levels darker
    own = trained.encode(frame, lm)
    darker = (frame.astype(int) - 20).clip(0, 255).astype(np.uint8)
    as_lit = trained.render(own, frame=frame, landmarks=lm).astype(np.float32)
    dim = trained.render(own, frame=darker, landmarks=lm).astype(np.float32)
    unclipped = hull & (frame > 20).all(-1)
    assert abs(float((as_lit - dim)[unclipped].mean()) - 20) < 2
    outside = ~trained.mesh_mask(_placed(trained, own, lm))
    assert np.array_equal(dim[outside], darker[outside])


def test_save_and_load_keep_the_model_and_its_hash(trained, tmp_path):
    path = tmp_path / "aam.npz"
    trained.save(path)
    loaded = AAM.load(path)
    assert aam_hash(path) == trained.hash == loaded.hash and len(trained.hash) == 16
    y = np.linspace(-1, 1, trained.n_params).astype(np.float32) * np.sqrt(trained.combined_variances_).astype(np.float32)
    assert np.array_equal(loaded.render(y), trained.render(y))
    # a model fitted to other frames has another hash
    other = AAM(AAMConfig(max_frames=40)).fit(*face_clip(40, seed=4))
    assert other.hash != trained.hash


def test_a_damaged_or_missing_file_is_refused(trained, tmp_path):
    with pytest.raises(AAMError, match="no such AAM file"):
        AAM.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(AAMError, match="not an AAM file"):
        AAM.load(bad)
    state = trained._state()
    state["hash"] = np.frombuffer(b"0" * 16, np.uint8)
    with open(tmp_path / "edited.npz", "wb") as f:
        np.savez(f, **state)
    with pytest.raises(AAMError, match="does not match its hash"):
        AAM.load(tmp_path / "edited.npz")


def test_bad_input_is_refused_with_the_shape_expected(trained, unseen):
    with pytest.raises(AAMError, match=rf"must be \(frames, {trained.n_params}\) or \({trained.n_params},\), got shape \(5, 99\)"):
        trained.render(np.zeros((5, 99)))
    with pytest.raises(AAMError, match="NaN"):
        trained.render(np.full(trained.n_params, np.nan))
    with pytest.raises(AAMError, match=r"landmarks must be \(frames, 34, 2\)"):
        trained.encode(unseen[0][0], np.zeros((30, 2)))
    with pytest.raises(AAMError, match="frames must be"):
        trained.encode(unseen[0][0][..., 0], unseen[1][0])
    with pytest.raises(AAMError, match=r"landmarks must be \(frames, points >= 3, 2\)"):
        AAM().fit([], np.zeros((4, 34)))
    frames, lm = face_clip(6, seed=5)
    with pytest.raises(AAMError, match="got 5 frames for 6 landmark frames"):
        AAM().fit(frames[:5], lm)
    with pytest.raises(AAMError, match="shape_variance=1.5"):
        AAMConfig(shape_variance=1.5)
    y = np.zeros(trained.n_params, np.float32)
    with pytest.raises(AAMError, match="a frame and its landmarks together"):
        trained.render(y, frame=unseen[0][0])
    with pytest.raises(AAMError, match=r"2 frames need landmarks of shape \(2, 34, 2\), got \(1, 34, 2\)"):
        next(trained.render_many(y[None], frames=unseen[0][:2], landmarks=unseen[1][:1]))


def test_a_format_1_file_without_mesh_margin_still_loads_with_its_hash(tmp_path):
    import json

    from synthesis.features.aam import _content_hash

    frames, lm = face_clip(40, seed=6)
    old = AAM(AAMConfig(max_frames=40, margin=0.0)).fit(frames, lm)
    state = old._state()
    meta = json.loads(bytes(state["meta"]).decode())
    del meta["n_landmarks_"], meta["config"]["margin"], state["hull_"], state["canvas_frame_"], state["canvas_landmarks_"]
    for k in ("motion_shape_mean_", "motion_texture_mean_", "canvas_reference_shape_", "canvas_reference_texture_"):
        del state[k]
    meta["format"] = 1
    # a format 1 model drew whole faces: y = 0 is the mean face (no reference, no mean motion)
    old.motion_shape_mean_ = old.canvas_reference_shape_ = np.zeros_like(old.motion_shape_mean_)
    old.motion_texture_mean_, old.canvas_reference_texture_ = np.zeros_like(old.mean_texture_), old.mean_texture_
    old._prepare()
    state["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8)
    h = _content_hash(state)
    with open(tmp_path / "aam.npz", "wb") as f:
        np.savez(f, hash=np.frombuffer(h.encode(), np.uint8), **state)
    loaded = AAM.load(tmp_path / "aam.npz")
    assert loaded.hash == h == aam_hash(tmp_path / "aam.npz")
    y = loaded.encode(frames[3], lm[3])
    # with no canvas frame of its own it draws over the mean frame at the mean pose, as it always did
    mean_pose = old.mean_shape_[: old.n_landmarks_]
    assert np.array_equal(loaded.render(y), old.render(y, frame=old.mean_frame_, landmarks=mean_pose))


def test_onto_a_sentences_own_reference_the_face_takes_its_colour_from_the_reference_not_the_frames_seam(trained, unseen):
    """The reference already carries the recording's light, so nothing of the frame's margin band is spread over
    the cheeks: the lower face is the reference plus the motion whatever surrounds it, and without a reference
    (the canvas's, drawn over another recording) the colour is still matched to the frame."""
    import cv2

    frames, lms = unseen
    reference = trained.reference_of(frames[:4], lms[:4])
    frame, lm = frames[8], lms[8]
    y = trained.encode(frame, lm, reference)
    darker = (frame.astype(int) - 20).clip(0, 255).astype(np.uint8)
    as_lit = trained.render(y, frame=frame, landmarks=lm, reference=reference).astype(np.float32)
    dim = trained.render(y, frame=darker, landmarks=lm, reference=reference).astype(np.float32)
    placed = trained.placed(y[None], lm[None], reference)[0]
    hull = np.zeros(frame.shape[:2], np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(placed.round().astype(np.int32)), 1)
    hull = cv2.erode(hull, np.ones((9, 9), np.uint8)).astype(bool)  # where the face is opaque
    assert np.abs(as_lit - dim)[hull].max() <= 1  # the same lower face over either frame
    assert psnr(as_lit.astype(np.uint8), frame, trained.mesh_mask(lm)) > 30  # and its own frame's, near enough
    canvas_ref = trained.render(trained.encode(frame, lm), frame=darker, landmarks=lm).astype(np.float32)
    assert float((as_lit - canvas_ref)[hull].mean()) > 15  # no reference: matched to the darker frame's light
