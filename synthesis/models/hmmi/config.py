"""Settings, constants and the phone classes of the HMMI baseline."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KIND = "hmmi"
FILE_FORMAT = 1
FEATURE_RATE = 100.0  # joint feature frames per second (the MFCC hop of 10 ms)
LOG_2PI = math.log(2 * math.pi)
NEG_INF = -np.inf
LM_SCALES = (1.0, 2.0, 4.0, 8.0)  # grammar scales tried on the validation split
PHONE_PENALTIES = (0.0, -5.0, -10.0)  # log-probability per decoded phone, tried with each scale

#: Broad classes a phone with too little data backs off to: grouped by place of articulation (visemes),
#: because what HMMI has to get right is the face.
BROAD_CLASSES = {
    "bilabial": ("p", "b", "m"),
    "labiodental": ("f", "v"),
    "dental": ("th", "dh"),
    "alveolar": ("t", "d", "n", "l", "s", "z"),
    "postalveolar": ("sh", "zh", "ch", "jh", "y"),
    "velar": ("k", "g", "ng", "hh"),
    "rounded": ("w", "r", "uw", "uh", "ow", "oy", "ao", "er"),
    "open": ("aa", "ae", "ah", "aw", "ay", "eh"),
    "close": ("ih", "iy", "ey"),
    "silence": ("sil", "sp"),
}
PHONE_CLASS = {p: c for c, ps in BROAD_CLASSES.items() for p in ps}


class HMMIError(ValueError):
    """Bad input to the HMMI baseline (settings, features, labels); the message names the value and why."""


@dataclass
class HMMIConfig:
    """Hyper-parameters of the HMMI baseline; saved in the model file and rebuilt with ``HMMIConfig(**d)``."""

    n_mfcc: int = 25  # MFCCs kept per frame, c0 .. c(n_mfcc-1), as the SW-DNN
    deltas: bool = False  # append delta MFCCs (regression over +-2 frames)
    n_states: int = 3  # emitting states per phone HMM, left to right, no skips
    n_mix: int = 3  # full-covariance Gaussian mixtures per state
    iterations: int = 10  # Baum-Welch re-estimation iterations
    var_floor: float = 1e-3  # floor on covariance eigenvalues, z-scored units (global variance = 1)
    weight_floor: float = 1e-3  # floor on mixture weights
    min_frames_per_gaussian: float = 3.0  # x feature dims: frames one full-covariance mixture needs
    bigram_smoothing: float = 1.0  # Dirichlet prior weight of the unigram in the phone bigram
    # decoding: grammar scale of the bigram and log-probability per decoded phone (chosen on the validation
    # split by fit when it has one; see tune_grammar)
    lm_scale: float = 1.0
    phone_penalty: float = 0.0
    max_inversion_iterations: int = 50
    tol: float = 1e-5  # stop inverting when the relative likelihood gain is below this
    seed: int = 0

    def __post_init__(self):
        def bad(name, why):
            raise HMMIError(f"{name}={getattr(self, name)!r} {why}")

        if not 1 <= self.n_mfcc <= 40:
            bad("n_mfcc", "must be in 1..40 (the front end gives 40 cepstra)")
        for name in ("n_states", "n_mix", "max_inversion_iterations"):
            if getattr(self, name) < 1:
                bad(name, "must be at least 1")
        if self.iterations < 0:
            bad("iterations", "must be >= 0")
        for name in ("var_floor", "weight_floor", "min_frames_per_gaussian", "bigram_smoothing", "lm_scale",
                     "tol"):
            if not getattr(self, name) > 0:
                bad(name, "must be positive")
        if self.weight_floor * self.n_mix >= 1:
            bad("weight_floor", f"must be below 1 / n_mix = {1 / self.n_mix:.3g}")

