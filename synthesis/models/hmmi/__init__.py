"""The HMM-inversion baseline (HMMI) of the paper (section 3.6), after Choi, Luo and Hwang (2001).

Joint audio-visual phone HMMs are trained on the phone-aligned training split; for new audio the
visual half is recovered by *HMM inversion*: the visual frames that maximise the joint likelihood of
the audio and themselves under the models, found by EM (Baum-Welch with the visual frames as the
unknowns).

Features (what the paper's HMMI saw)
    ``o_t = [a_t; v_t]`` at 100 Hz: ``a_t`` the first ``n_mfcc`` MFCCs of frame ``t`` (frame ``t``
    centred at ``t * 10`` ms; deltas optional, off by default), ``v_t`` the AAM parameters upsampled from
    the video rate by a cubic spline. Both are z-scored with the training statistics.
Models
    One left-to-right HMM per phone (``sil`` and ``sp`` included), ``n_states`` emitting states with
    self-loops and no skips, each a mixture of ``n_mix`` full-covariance Gaussians over the joint vector
    (so audio and visual are coupled inside a mixture). Initialised from the phone segments (uniform
    state segmentation, k-means per state), then Baum-Welch re-estimated on the segments, each forced to
    start in the first state and leave from the last (as HTK's HRest). Covariance eigenvalues and
    mixture weights are floored. A phone with too few frames for ``n_mix`` full-covariance mixtures
    gets fewer; one with too few for one mixture backs off to a broad-class model (grouped by place of
    articulation, since the output is visual), and the training log says so.
Decoding (no transcript)
    Viterbi through a phone loop of the models' audio marginals (``a_t`` only), with phone bigram
    probabilities from the training labels.
Inversion
    The decoded phones, concatenated into one left-to-right sentence HMM, are inverted: the E-step gives
    state and mixture posteriors from the audio and the current visual estimate (at first from the audio
    alone); the M-step sets every visual frame to the maximiser of the expected joint log-likelihood,
    in closed form ``v_t = (sum_g gamma_tg P^vv_g)^-1 sum_g gamma_tg P^vv_g E_g[v | a_t]``, the
    precision-weighted average of the mixtures' conditional means. Repeated until the relative gain in
    likelihood falls under ``tol``. The 100 Hz estimate is resampled to the video rate.
Oracle mode
    ``predict(audio, rate, phones=[...])`` inverts with the true phone sequence and boundaries: one
    phone HMM per labelled segment.

The forward-backward, the Viterbi decoding and the inversion are vectorised numpy; ``hmmlearn`` is not
used (its HMMs have no exit state, which left-to-right phone models need); the tests check this
forward-backward against hmmlearn's.

Where each part lives: :mod:`.config` (settings, phone classes), :mod:`.features` (the joint vectors),
:mod:`.gaussians`, :mod:`.chains` (forward-backward, Viterbi), :mod:`.training`, :mod:`.decoding`,
:mod:`.inversion`, :mod:`.model` (:class:`HMMIModel`, which combines the three), :mod:`.commands`
(``train hmmi``, ``bench hmmi``).
"""
from synthesis.models.hmmi.config import (  # noqa: F401
    BROAD_CLASSES,
    FEATURE_RATE,
    KIND,
    LM_SCALES,
    PHONE_CLASS,
    PHONE_PENALTIES,
    HMMIConfig,
    HMMIError,
)
from synthesis.models.hmmi.model import HMMIModel  # noqa: F401
