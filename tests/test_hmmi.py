"""The HMM-inversion baseline on synthetic joint data with a known answer (fast), and its file and errors."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from synthesis.corpus import Phone
from synthesis.models.hmmi import HMMIConfig, HMMIError, HMMIModel
from synthesis.models.hmmi.chains import chain_forward_backward
from synthesis.models.hmmi.decoding import phone_scores
from synthesis.models.hmmi.features import feature_rate_to_video, frame_ranges, visual_to_feature_rate
from synthesis.models.hmmi.gaussians import gaussian_logpdf, logsumexp

PHONES = ["aa", "b", "iy", "s", "m", "uw"]
N_VISUAL = 3


def synthetic_utterances(n: int, seed: int = 0, fps: int = 30, rare: str | None = None):
    """``n`` sentences of a made-up talker: per phone an MFCC target and a visual target, with a linear
    glide through the phone in both (so audio and visual are correlated inside a phone), plus noise.

    Returns a list of (mfcc (frames at 100 Hz, 40), visual (video frames, N_VISUAL), phones).
    """
    talker = np.random.default_rng(1234)  # the same talker whatever the seed
    labels = PHONES + ["sil", "zh"]
    mfcc_target = {p: talker.normal(0, 2, 40) for p in labels}
    visual_target = {p: talker.normal(0, 3, N_VISUAL) for p in labels}
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        words = [str(p) for p in rng.choice(PHONES, rng.integers(5, 9))]
        if rare and i % 10 == 0:
            words[1] = rare
        seq = ["sil"] + words + ["sil"]
        durations = [int(rng.integers(20, 30)) if p == "sil" else int(rng.integers(6, 14)) for p in seq]
        T = sum(durations)
        mf, v100, phones, t = np.zeros((T, 40)), np.zeros((T, N_VISUAL)), [], 0
        for p, d in zip(seq, durations):
            glide = np.linspace(-1, 1, d)[:, None]
            mf[t:t + d] = mfcc_target[p] + 0.5 * glide + rng.normal(0, 0.4, (d, 40))
            v100[t:t + d] = visual_target[p] + 0.3 * glide
            phones.append(Phone(t / 100, (t + d) / 100, p))
            t += d
        v100 += rng.normal(0, 0.1, v100.shape)
        n_video = int(np.floor(T / 100 * fps + 0.5))
        at = np.minimum(np.round(np.arange(n_video) / fps * 100).astype(int), T - 1)  # frame k at k / fps
        out.append((mf.astype(np.float32), v100[at].astype(np.float32), phones))
    return out


@pytest.fixture(scope="module")
def model():
    return HMMIModel(HMMIConfig(n_mfcc=6, iterations=4)).fit_features(synthetic_utterances(40), fps=30,
                                                                      progress=False)


@pytest.fixture(scope="module")
def held_out():
    return synthetic_utterances(4, seed=99)


# ------------------------------------------------------------------------------------- the algorithms
def test_forward_backward_equals_hmmlearn():
    from hmmlearn.hmm import GMMHMM

    rng = np.random.default_rng(0)
    S, M, D, T = 3, 3, 5, 40
    ref = GMMHMM(n_components=S, n_mix=M, covariance_type="full", init_params="", params="")
    ref.n_features = D
    ref.startprob_ = np.array([1.0, 0.0, 0.0])
    ref.transmat_ = np.array([[0.7, 0.3, 0.0], [0.0, 0.6, 0.4], [0.0, 0.0, 1.0]])
    ref.weights_ = rng.dirichlet(np.ones(M), S)
    ref.means_ = rng.normal(size=(S, M, D))
    a = rng.normal(size=(S, M, D, D))
    ref.covars_ = a @ a.transpose(0, 1, 3, 2) + 0.5 * np.eye(D)
    x = rng.normal(size=(T, D))
    ll_ref, post_ref = ref.score_samples(x)

    lbm = gaussian_logpdf(x, ref.means_.reshape(-1, D), ref.covars_.reshape(-1, D, D)).reshape(T, S, M)
    log_b = logsumexp(lbm + np.log(ref.weights_), 2)
    log_self = np.log(np.diag(ref.transmat_))
    log_next = np.log(np.r_[np.diag(ref.transmat_, 1), 1.0])  # last entry unused: hmmlearn has no exit
    ll, gamma = chain_forward_backward(log_b[None], np.array([T]), log_self[None], log_next[None],
                                       np.zeros((1, S)))
    assert ll[0] == pytest.approx(ll_ref, rel=1e-10)
    np.testing.assert_allclose(gamma[0], post_ref, atol=1e-9)


def test_forward_backward_of_a_padded_batch_equals_each_sequence_alone():
    rng = np.random.default_rng(1)
    N, lengths = 4, [9, 5]
    log_b = rng.normal(size=(2, 9, N))
    log_self, log_next = np.log(np.full((2, N), 0.6)), np.log(np.full((2, N), 0.4))
    log_end = np.full((2, N), -np.inf)
    log_end[:, -1] = np.log(0.4)
    ll, gamma = chain_forward_backward(log_b, np.array(lengths), log_self, log_next, log_end)
    for b, n in enumerate(lengths):
        ll1, gamma1 = chain_forward_backward(log_b[b:b + 1, :n], np.array([n]), log_self[:1], log_next[:1],
                                             log_end[:1])
        assert ll[b] == pytest.approx(ll1[0], rel=1e-12)
        np.testing.assert_allclose(gamma[b, :n], gamma1[0], atol=1e-12)
        assert np.all(gamma[b, n:] == 0)
    np.testing.assert_allclose(gamma.sum(2)[0], 1.0, atol=1e-12)


def test_gaussian_logpdf_equals_scipy():
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(2)
    a = rng.normal(size=(2, 4, 4))
    cov = a @ a.transpose(0, 2, 1) + np.eye(4)
    mu, x = rng.normal(size=(2, 4)), rng.normal(size=(7, 4))
    got = gaussian_logpdf(x, mu, cov)
    for g in range(2):
        np.testing.assert_allclose(got[:, g], multivariate_normal(mu[g], cov[g]).logpdf(x), rtol=1e-10)


def test_visual_upsampling_is_a_cubic_spline_through_the_video_frame_times():
    fps, k = 30, np.arange(12)
    visual = np.stack([2.0 * k / fps, (k / fps) ** 3], axis=1)  # frame k shows time k / fps
    up = visual_to_feature_rate(visual, fps, 40)
    t = np.arange(40) / 100
    inside = t <= 11 / fps
    np.testing.assert_allclose(up[inside, 0], 2.0 * t[inside], atol=1e-12)
    assert np.all(up[t > 11 / fps] == visual[-1])  # held, not extrapolated


def test_downsampling_to_the_video_rate_reads_frame_k_at_k_over_fps():
    t = np.arange(100) / 100
    video = feature_rate_to_video(np.stack([t, 3 * t], axis=1), 25, 20)
    np.testing.assert_allclose(video[:, 0], np.arange(20) / 25, atol=1e-12)
    up = visual_to_feature_rate(video, 25, 100)  # and back: the last video frame, 19, is at 0.76 s
    np.testing.assert_allclose(up[:77, 1], 3 * t[:77], atol=1e-9)
    np.testing.assert_allclose(up[77:], np.broadcast_to(video[-1], up[77:].shape), atol=1e-12)  # held


def test_frame_ranges_tile_the_frames_by_phone():
    phones = [Phone(0.0, 0.05, "sil"), Phone(0.05, 0.12, "b"), Phone(0.12, 0.3, "aa")]
    assert frame_ranges(phones, 25) == [("sil", 0, 5), ("b", 5, 12), ("aa", 12, 25)]


def test_phone_scores_are_htk_correct_and_accuracy():
    assert phone_scores(list("abcd"), list("abcd")) == (1.0, 1.0)
    assert phone_scores(list("abcd"), list("axcd")) == (0.75, 0.75)  # a substitution
    assert phone_scores(list("abcd"), list("abd")) == (0.75, 0.75)  # a deletion
    assert phone_scores(list("abcd"), list("abxcd")) == (1.0, 0.75)  # an insertion costs accuracy only


# ------------------------------------------------------------------------------------------ the model
def test_decoding_a_training_utterance_finds_most_of_its_phones(model):
    mf, vis, phones = synthetic_utterances(40)[3]
    model.predict_features(mf, len(vis))
    hyp = [u for u, _, _ in model.last_inversion_["phones"]]
    assert phone_scores([p.label for p in phones], hyp)[0] >= 0.8


def test_no_inversion_iteration_lowers_the_joint_likelihood(model, held_out):
    for mf, vis, _ in held_out:
        model.predict_features(mf, len(vis))
        history = np.array(model.last_inversion_["loglik"])
        assert len(history) >= 2
        gains = np.diff(history) / np.abs(history[:-1])
        assert gains.min() > -1e-6, history


def test_inversion_beats_always_predicting_the_training_mean(model, held_out):
    mean = np.concatenate([v for _, v, _ in synthetic_utterances(40)]).mean(0)
    mse, mse_mean = [], []
    for mf, vis, _ in held_out:
        pred = model.predict_features(mf, len(vis))
        assert pred.shape == vis.shape
        mse.append(np.mean((pred - vis) ** 2))
        mse_mean.append(np.mean((mean - vis) ** 2))
    assert np.mean(mse) < 0.3 * np.mean(mse_mean)


def test_oracle_mode_inverts_with_the_given_phones_and_boundaries(model, held_out):
    mf, vis, phones = held_out[0]
    pred = model.predict_features(mf, len(vis), phones=phones)
    assert model.last_inversion_["phones"] == frame_ranges(phones, len(mf))
    good = np.mean((pred - vis) ** 2)
    # the right phones in the wrong places must do worse: the oracle really uses the labels
    shifted = [Phone(p.start, p.end, phones[(i + 3) % len(phones)].label) for i, p in enumerate(phones)]
    bad = np.mean((model.predict_features(mf, len(vis), phones=shifted) - vis) ** 2)
    assert good < 0.5 * bad


def test_the_grammar_scale_is_chosen_on_validation_sentences():
    m = HMMIModel(HMMIConfig(n_mfcc=6, iterations=1)).fit_features(
        synthetic_utterances(20), fps=30, validation=[(mf, ph) for mf, _, ph in synthetic_utterances(3, seed=5)],
        progress=False)
    from synthesis.models.hmmi import LM_SCALES, PHONE_PENALTIES

    assert m.config.lm_scale in LM_SCALES and m.config.phone_penalty in PHONE_PENALTIES
    assert any(line.startswith("grammar scale") for line in m.training_log_)


def test_a_rare_phone_backs_off_to_its_broad_class_and_the_log_says_so():
    m = HMMIModel(HMMIConfig(n_mfcc=6, iterations=1)).fit_features(
        synthetic_utterances(20, rare="zh"), fps=30, progress=False)
    assert m.phone_unit_["zh"] == "postalveolar"
    assert "postalveolar" in m.units_ and "zh" not in m.units_
    assert any("back-off: 'zh'" in line for line in m.training_log_)


def test_predict_from_audio_gives_the_contracted_number_of_video_frames(model):
    from synthesis.media import frame_count

    audio = np.random.default_rng(3).normal(0, 0.1, 16000 + 123).astype(np.float32)
    pred = model.predict(audio, 16000)
    assert pred.shape == (frame_count((16000 + 123) / 16000, 30), N_VISUAL)
    assert pred.dtype == np.float32 and np.all(np.isfinite(pred))


def test_save_and_load_round_trip(model, held_out, tmp_path):
    from synthesis.models import load_model

    path = tmp_path / "hmmi.pt"
    model.save(path)
    state = torch.load(path, weights_only=True)
    assert state["kind"] == "hmmi"
    loaded = load_model(path)
    assert isinstance(loaded, HMMIModel) and loaded.fps == 30 and loaded.config == model.config
    mf, vis, phones = held_out[1]
    np.testing.assert_array_equal(loaded.predict_features(mf, len(vis)), model.predict_features(mf, len(vis)))
    np.testing.assert_array_equal(loaded.predict_features(mf, len(vis), phones=phones),
                                  model.predict_features(mf, len(vis), phones=phones))


# -------------------------------------------------------------------------------------------- errors
def test_bad_settings_are_refused_with_the_value():
    with pytest.raises(HMMIError, match=r"n_mfcc=41 must be in 1\.\.40"):
        HMMIConfig(n_mfcc=41)
    with pytest.raises(HMMIError, match="n_mix=0 must be at least 1"):
        HMMIConfig(n_mix=0)


def test_oracle_labels_with_an_unknown_phone_are_refused(model, held_out):
    mf, vis, phones = held_out[0]
    wrong = phones[:1] + [Phone(phones[1].start, phones[1].end, "xx")] + phones[2:]
    with pytest.raises(HMMIError, match="oracle label 'xx' is not a phone of this model"):
        model.predict_features(mf, len(vis), phones=wrong)


def test_too_short_audio_is_refused(model):
    with pytest.raises(HMMIError, match="too short"):
        model.predict_features(np.zeros((2, 40), np.float32), 1)


def test_a_corpus_without_features_is_refused(tmp_path):
    import json

    from synthesis.corpus import Corpus, CorpusError

    (tmp_path / "u1").mkdir()
    (tmp_path / "corpus.json").write_text(json.dumps(
        {"name": "x", "fps": 30, "audio_rate": 16000, "split": {"train": ["u1"], "val": [], "test": []}}))
    with pytest.raises(CorpusError, match=r"u1/mfcc\.npy: missing \(run `python -m synthesis features"):
        HMMIModel().fit(Corpus(tmp_path))


def test_loading_a_model_file_of_another_kind_is_refused(tmp_path):
    from synthesis.models import ModelError

    path = tmp_path / "other.pt"
    torch.save({"kind": "swdnn"}, path)
    with pytest.raises(ModelError, match="a 'swdnn' model, not 'hmmi'"):
        HMMIModel.load(path)


def test_with_one_gaussian_the_inversion_is_the_conditional_mean():
    """One phone, one state, one mixture: the visual frames maximising the joint likelihood are
    E[v | a] = mu_v + Sigma_va Sigma_aa^-1 (a - mu_a), a known answer."""
    rng = np.random.default_rng(4)
    utts = []
    for _ in range(6):
        mf = rng.normal(size=(80, 40)).astype(np.float32)
        v100 = mf[:, :3] @ rng.normal(size=(3, N_VISUAL)) * 0.5 + rng.normal(0, 0.2, (80, N_VISUAL))
        at = np.minimum(((np.arange(24) + 0.5) / 30 * 100).astype(int), 79)
        utts.append((mf, v100[at].astype(np.float32), [Phone(0.0, 0.8, "aa")]))
    m = HMMIModel(HMMIConfig(n_mfcc=4, n_states=1, n_mix=1, iterations=2)).fit_features(utts, fps=30, progress=False)
    a = rng.normal(size=(50, 4))
    v, history = m.invert(a, [(["aa"], 0, 50)])
    mu, cov = m._means[0], m._covars[0]
    expected = mu[4:] + (a - mu[:4]) @ np.linalg.solve(cov[:4, :4], cov[:4, 4:])
    np.testing.assert_allclose(v, expected, atol=1e-8)
    assert len(history) == 2 and history[1] == pytest.approx(history[0], rel=1e-12)  # converged at once
