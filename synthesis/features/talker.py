"""Is this the voice the model was trained on? A talker's GMM against a background of many voices.

The any-voice SW-DNN carries two networks over the same phone posteriors (docs/swdnn.md, "A face for any
voice"): one on the posteriors, which follows any voice, and one on their logarithms, which follows the
training talker's own voice nearly as well as the paper's SW-DNN but carries that talker with it (another
voice moves its face less faithfully than the posteriors do). This module says, frame by frame and
causally, how sure it is that the voice is the training talker's, so that the face takes the second
network only then.

It is the classic GMM-UBM speaker verification (Reynolds, Quatieri and Dunn, 2000): a frame's score is its
log likelihood under a Gaussian mixture of the training talker's frames less its log likelihood under a
background model of many voices. The background is PocketSphinx's acoustic model itself (its best
senone, which the posteriors score anyway), over the same 39-dimensional streams of mean-removed
cepstra, so the talker's GMM is fitted (scikit-learn's ``GaussianMixture``, diagonal) on those streams of
its training sentences' speech frames. Scores are averaged over the speech frames heard so far (loudness
within ``SPEECH_DB`` of its running peak), remembering the last ``MEMORY`` of them. The weight is 0 up to
``low``, the training talker's own validation sentences' mean score less ``LOW_SPREADS`` standard
deviations, 1 from ``high`` (less ``HIGH_SPREADS``), and in proportion between. The running score starts
at ``low`` as if heard for ``PRIOR`` frames: a new voice starts on the network for any voice, and the
training talker's is taken for its own after about as many speech frames.

Measured, a sentence's mean score over its speech frames (docs/swdnn.md): the demo talker's model (66
training sentences; 0 up to -4.7, 1 from -1.5) scores its own test sentences -0.3 to 4.3 and all 891 GRID s1
recordings -17.5 to -10.6; GRID s1's (691 clips; -6.0 and -4.0) its own test clips -5.7 to 0.2 and the demo
talker's sentences -20.7 to -11.0.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

COMPONENTS = 32  # Gaussians of the talker's mixture
MAX_FRAMES = 60_000  # training frames the mixture is fitted on at most (a random subset beyond)
MIN_FRAMES = 3_000  # speech frames of training (30 s) a talker model needs at least
MIN_VAL = 3  # validation sentences with speech it needs at least, to place the gate
SPEECH_DB = 20.0  # a frame is speech when its loudness is within this of the running peak
MEMORY = 300  # speech frames the running score remembers (3 s)
PRIOR = 20  # frames the starting score counts for
LOW_SPREADS = 4.0  # weight 0 below the validation sentences' mean score less this many standard deviations,
HIGH_SPREADS = 2.0  # ... 1 above the mean less this many
MIN_SPREAD = 1.0  # the standard deviation taken as at least this


class TalkerError(ValueError):
    """Too little speech to model a talker."""


@dataclass(frozen=True)
class TalkerModel:
    """The training talker's mixture over the acoustic model's streams, and the scores where the gate's weight
    leaves 0 and reaches 1."""

    weights: tuple  # (K,)
    means: tuple  # (K, 39)
    variances: tuple  # (K, 39)
    low: float
    high: float

    def to_dict(self) -> dict:
        return {"weights": list(self.weights), "means": [list(m) for m in self.means],
                "variances": [list(v) for v in self.variances], "low": self.low, "high": self.high}

    @classmethod
    def from_dict(cls, d: dict) -> "TalkerModel":
        return cls(tuple(float(w) for w in d["weights"]), tuple(tuple(float(x) for x in m) for m in d["means"]),
                   tuple(tuple(float(x) for x in v) for v in d["variances"]), float(d["low"]), float(d["high"]))

    @classmethod
    def fit(cls, train: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
            val: list[tuple[np.ndarray, np.ndarray, np.ndarray]], *, seed: int = 0) -> "TalkerModel":
        """From (streams (n, 39), background scores (n,), speech (n,) bool) of the training sentences, and of
        the validation sentences for where the weight leaves 0 and reaches 1."""
        from sklearn.mixture import GaussianMixture

        x = np.concatenate([s[speech] for s, _, speech in train]) if train else np.empty((0, 39))
        n_val = sum(bool(speech.any()) for _, _, speech in val)
        if len(x) < MIN_FRAMES or n_val < MIN_VAL:
            raise TalkerError(f"{len(x) / 100:.0f} s of training speech and {n_val} validation sentences are too "
                              f"few to tell the training talker's voice from others (a talker model needs "
                              f"{MIN_FRAMES / 100:.0f} s and {MIN_VAL})")
        rng = np.random.default_rng(seed)
        if len(x) > MAX_FRAMES:
            x = x[rng.choice(len(x), MAX_FRAMES, replace=False)]
        g = GaussianMixture(COMPONENTS, covariance_type="diag", reg_covar=1e-3, max_iter=200,
                            random_state=seed).fit(x)
        model = cls.from_dict({"weights": g.weights_, "means": g.means_, "variances": g.covariances_, "low": 0, "high": 1})
        scores = [float(np.mean(model.scores(s, b)[speech])) for s, b, speech in val if speech.any()]
        mean, spread = float(np.mean(scores)), max(float(np.std(scores)), MIN_SPREAD)
        return cls(model.weights, model.means, model.variances, mean - LOW_SPREADS * spread, mean - HIGH_SPREADS * spread)

    @cached_property
    def _gaussians(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(means (K, 39), 1 / variances (K, 39), each Gaussian's log weight and normalisation (K,)), made once."""
        v = np.asarray(self.variances)
        return np.asarray(self.means), 1 / v, np.log(np.asarray(self.weights)) - 0.5 * np.log(2 * np.pi * v).sum(1)

    def scores(self, streams: np.ndarray, background: np.ndarray) -> np.ndarray:
        """(n,) log likelihood ratios of frames ``streams`` (n, 39) against the ``background`` (n,)."""
        m, precision, log_norm = self._gaussians
        x = np.asarray(streams, np.float64)
        ll = log_norm - 0.5 * (((x[:, None, :] - m[None]) ** 2) * precision[None]).sum(2)
        top = ll.max(1)
        return top + np.log(np.exp(ll - top[:, None]).sum(1)) - background

    def gate(self) -> "TalkerGate":
        return TalkerGate(self)


def is_speech(loudness: np.ndarray) -> np.ndarray:
    """Which frames of the front end's loudness column (dB below the running peak / 10) are speech."""
    return np.asarray(loudness) > -SPEECH_DB / 10


class TalkerGate:
    """The weight of the training talker's network a frame (module docstring), carried from call to call."""

    def __init__(self, model: TalkerModel):
        self.model = model
        self.score, self.count = model.low, float(PRIOR)

    def weight(self) -> float:
        return float(np.clip((self.score - self.model.low) / (self.model.high - self.model.low), 0, 1))

    def frames(self, scores: np.ndarray, speech: np.ndarray) -> np.ndarray:
        """(n,) the weights after each of the frames whose :meth:`TalkerModel.scores` and :func:`is_speech`
        are given."""
        out = np.empty(len(scores), np.float32)
        for t, (s, spoken) in enumerate(zip(scores, speech)):
            if spoken:
                self.count = min(self.count + 1, MEMORY)
                self.score += (s - self.score) / self.count
            out[t] = self.weight()
        return out
