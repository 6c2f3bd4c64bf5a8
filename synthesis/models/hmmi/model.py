"""The HMMI model behind the shared interface: its state, inference entry points and files."""
from __future__ import annotations

import os
import time
from dataclasses import asdict, fields

import numpy as np

from synthesis.corpus import Phone
from synthesis.media import frame_count, mono
from synthesis.models.hmmi.config import FILE_FORMAT, KIND, PHONE_CLASS, HMMIConfig, HMMIError
from synthesis.models.hmmi.decoding import Decoding
from synthesis.models.hmmi.features import audio_vectors, feature_rate_to_video, frame_ranges
from synthesis.models.hmmi.gaussians import GaussianBank, logsumexp
from synthesis.models.hmmi.inversion import Inversion
from synthesis.models.hmmi.training import Training, Unit
from synthesis.models.rest import rest_outside_speech


class HMMIModel(Training, Decoding, Inversion):
    """The HMM-inversion baseline behind the shared model interface (kind ``"hmmi"``).

    Learned state (after :meth:`fit` or :meth:`load`): ``units_`` (names of the trained HMMs),
    ``phone_unit_`` (phone -> unit name: itself or its broad class), ``mean_``/``std_`` (joint feature
    z-scoring, (D,)), the per-unit parameters, ``log_bigram_`` ((U + 1, U + 1): row/column ``U`` is the
    sentence boundary), ``training_log_`` (lines, including every back-off).
    """

    kind = KIND

    def __init__(self, config: HMMIConfig | None = None, *, frontend=None):
        self.config = config or HMMIConfig()
        self.frontend = frontend  # audio_features.FrontEnd; taken from the corpus at fit when None
        self.fps = 30
        self.aam_hash = ""
        self.rest_ = None  # (dims,) the AAM's parameters of no motion; None in files from before the gate
        self.last_inversion_: dict | None = None

    # ---------------------------------------------------------------------------------------- shapes
    @property
    def n_audio(self) -> int:
        """Audio dims of the joint vector."""
        return self.config.n_mfcc * (2 if self.config.deltas else 1)

    @property
    def n_visual(self) -> int:
        return len(self.mean_) - self.n_audio

    # ------------------------------------------------------------------------------------ inference
    def _prepare(self) -> None:
        """Stack all units' Gaussians, with the precisions and audio marginals the inversion needs."""
        S, M = self.config.n_states, self.config.n_mix
        units = [self._units[u] for u in self.units_]
        self._means = np.stack([u.means for u in units]).reshape(-1, len(self.mean_))  # (U*S*M, D)
        self._covars = np.stack([u.covars for u in units]).reshape(-1, len(self.mean_), len(self.mean_))
        self._log_w = np.stack([u.log_weights for u in units])  # (U, S, M)
        self._log_self = np.stack([u.log_self for u in units])  # (U, S)
        self._log_next = np.stack([u.log_next for u in units])  # (U, S)
        Da = self.n_audio
        self._bank_joint = GaussianBank(self._means, self._covars)
        self._bank_audio = GaussianBank(self._means[:, :Da], self._covars[:, :Da, :Da])
        prec = np.linalg.inv(self._covars)
        self._p_vv = prec[:, Da:, Da:]  # (G, V, V)
        self._p_va = prec[:, Da:, :Da]  # (G, V, Da)
        # c_g = P_vv mu_v + P_va mu_a, so that P_vv E[v | a] = c_g - P_va a
        self._c = (np.einsum("gij,gj->gi", self._p_vv, self._means[:, Da:])
                   + np.einsum("gij,gj->gi", self._p_va, self._means[:, :Da]))
        self._index = {u: i for i, u in enumerate(self.units_)}
        assert self._log_w.shape[1:] == (S, M)

    def _state_log_b(self, x: np.ndarray, units: np.ndarray | None = None, *, audio_only: bool):
        """Per-frame state and mixture log-likelihoods of the given units (all when None).

        Returns (frames, U', S) state log-likelihoods and (frames, U', S, M) mixture terms.
        """
        U, S, M = self._log_w.shape
        units = np.arange(U) if units is None else units
        g = (units[:, None] * S * M + np.arange(S * M)[None]).ravel()
        if audio_only:
            lp = self._bank_audio.logpdf(x[:, :self.n_audio], g)
        else:
            lp = self._bank_joint.logpdf(x, g)
        lbm = lp.reshape(len(x), len(units), S, M) + self._log_w[units][None]
        return logsumexp(lbm, 3), lbm

    def predict_features(self, mfcc: np.ndarray, n_out: int, phones: list[Phone] | None = None) -> np.ndarray:
        """Visual parameters at the video rate from (frames at 100 Hz, >= n_mfcc) cepstra.

        Returns (n_out, dims) raw AAM units. With ``phones``, the oracle mode: inverted with the true
        phone sequence and boundaries instead of the decoded ones.
        """
        t0 = time.time()
        cfg = self.config
        a = audio_vectors(mfcc, n_mfcc=cfg.n_mfcc, use_deltas=cfg.deltas)
        Da = self.n_audio
        a = (a - self.mean_[:Da]) / self.std_[:Da]
        T = len(a)
        if T < cfg.n_states:
            raise HMMIError(f"audio of {T} frames ({T * 10} ms) is too short for HMMI (at least {cfg.n_states})")
        if phones is None:
            decoded = self.decode(a)
            chains = [([u for u, _, _ in decoded], 0, T)]
        else:
            decoded = []
            for lab, s, e in frame_ranges(phones, T):
                if lab not in self.phone_unit_ and lab not in PHONE_CLASS:
                    raise HMMIError(f"oracle label {lab!r} is not a phone of this model "
                                    f"(known: {' '.join(sorted(self.phone_unit_))})")
                unit = self.phone_unit_.get(lab) or PHONE_CLASS[lab]
                if unit not in self._index:
                    raise HMMIError(f"oracle label {lab!r}: neither it nor its class {unit!r} was trained")
                decoded.append((unit, s, e))
            chains = [([u], s, e) for u, s, e in decoded]
        vz, history = self.invert(a, chains)
        v = vz * self.std_[Da:] + self.mean_[Da:]
        self.last_inversion_ = {"phones": decoded, "loglik": history, "iterations": len(history),
                                "seconds": time.time() - t0, "frames": T}
        return feature_rate_to_video(v, self.fps, n_out).astype(np.float32)

    def predict(self, audio: np.ndarray, rate: int, phones: list[Phone] | None = None) -> np.ndarray:
        """AAM parameters (media.frame_count(len(audio) / rate, fps), dims) from audio, raw units.

        ``phones`` (labels in seconds) switches to the oracle mode.
        """
        from synthesis.features.mfcc import mfcc

        samples = mono(np.asarray(audio))
        mf = mfcc(samples, rate, frontend=self.frontend)
        v = self.predict_features(mf, frame_count(len(samples) / rate, self.fps), phones)
        return rest_outside_speech(v, samples, rate, fps=self.fps, rest=self.rest_)

    # ------------------------------------------------------------------------------------------ files
    def state_dict(self) -> dict:
        import torch

        t = lambda x: torch.as_tensor(np.asarray(x, dtype=np.float64))  # noqa: E731
        return {
            "kind": KIND, "format": FILE_FORMAT, "config": asdict(self.config),
            "frontend": self.frontend.to_dict(), "fps": self.fps, "aam_hash": self.aam_hash,
            "units": list(self.units_), "phone_unit": dict(self.phone_unit_),
            "n_mix": [self._units[u].n_mix for u in self.units_],
            "mean": t(self.mean_), "std": t(self.std_),
            "log_self": t(self._log_self), "log_next": t(self._log_next), "log_weights": t(self._log_w),
            "means": t(self._means), "covars": t(self._covars), "log_bigram": t(self.log_bigram_),
            "training_log": list(self.training_log_),
            "rest": None if self.rest_ is None else [float(v) for v in self.rest_],
        }

    def save(self, path: str | os.PathLike) -> None:
        from synthesis.models import write_model_file

        write_model_file(path, self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "HMMIModel":
        from synthesis.models import read_model_state

        return cls.from_state(read_model_state(path, kind=KIND, file_format=FILE_FORMAT))

    @classmethod
    def from_state(cls, state: dict) -> "HMMIModel":
        from synthesis.features.mfcc import FrontEnd

        known = {f.name for f in fields(HMMIConfig)}
        model = cls(HMMIConfig(**{k: v for k, v in state["config"].items() if k in known}),
                    frontend=FrontEnd.from_dict(state["frontend"]))
        model.fps, model.aam_hash = int(state["fps"]), str(state["aam_hash"])
        model.units_, model.phone_unit_ = list(state["units"]), dict(state["phone_unit"])
        model.training_log_ = list(state["training_log"])
        if state.get("rest") is not None:
            model.rest_ = np.asarray(state["rest"], np.float32)
        a = lambda k: state[k].numpy()  # noqa: E731
        model.mean_, model.std_, model.log_bigram_ = a("mean"), a("std"), a("log_bigram")
        U, S, M = a("log_weights").shape
        D = len(model.mean_)
        means, covars = a("means").reshape(U, S, M, D), a("covars").reshape(U, S, M, D, D)
        model._units = {u: Unit(u, int(state["n_mix"][i]), a("log_self")[i], a("log_next")[i],
                                 a("log_weights")[i], means[i], covars[i]) for i, u in enumerate(model.units_)}
        model._prepare()
        return model
