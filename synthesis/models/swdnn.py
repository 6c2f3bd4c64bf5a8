"""The SW-DNN behind the shared model interface: a corpus read into arrays for :mod:`swdnn`, prediction
from any audio file, streaming from audio chunks, one self-contained model file, and the ``train swdnn``
and ``bench swdnn`` commands.

A model file (``torch.save`` of plain values and tensors, loadable with ``weights_only=True``) holds the
network configuration and weights, the MFCC front-end settings, the z-scoring statistics, the hash of
the ``aam.npz`` it was trained for, and the training history.
"""
from __future__ import annotations

import os
import time
from dataclasses import asdict, replace
from math import gcd
from pathlib import Path

import numpy as np
import torch
from torch import nn

from swdnn.network import SWDNN, Normaliser, SWDNNConfig, predict
from swdnn.stream import StreamingPredictor, lookahead_ms
from swdnn.train import TrainConfig, default_device, fit
from swdnn.windows import Recording, speech_frames

from synthesis.corpus import Corpus, CorpusError, speech_span
from synthesis.media import frame_count, mono
from synthesis.features.phones import FILE as ANY_VOICE_FILE, PHONES, PosteriorFrontEnd, corpus_training_frames
from synthesis.models.rest import CHUNK_S, StreamingGate, corpus_rest, rest_outside_speech

KIND = "swdnn"
FILE_FORMAT = 1
PAPER_MS_PER_PREDICTION = 0.1  # Taylor et al. 2016, section 4: about 0.1 ms per prediction on a GPU


class SWDNNError(ValueError):
    """Audio or settings the SW-DNN cannot use; the message says what was expected and what came."""


# ------------------------------------------------------------------------------------------ corpus
def corpus_recordings(corpus: Corpus, split: str, *, n_mfcc: int, inputs: str = "mfcc.npy") -> list[Recording]:
    """The utterances of one split as :class:`swdnn.windows.Recording` (the first ``n_mfcc`` columns of the
    100 Hz ``inputs``: the cepstra, or the any-voice model's training phones,
    :data:`synthesis.features.phones.FILE`; AAM parameters at video rate; the speech frames from
    ``phones.lab``)."""
    recs = []
    for utt in corpus.ids(split):
        for name in (inputs, "visual.npy", "phones.lab"):
            if not corpus.path(utt, name).is_file():
                raise CorpusError(f"{corpus.path(utt, name)}: missing (run `python -m synthesis features "
                                  f"{corpus.root}` first)")
        mfcc, visual = np.load(corpus.path(utt, inputs), allow_pickle=False), corpus.visual(utt)
        if mfcc.ndim != 2 or mfcc.shape[1] < n_mfcc:
            raise CorpusError(f"{corpus.path(utt, inputs)}: shape {mfcc.shape}, needs at least {n_mfcc} columns")
        start, end = speech_span(corpus.phones(utt))
        recs.append(Recording(mfcc=np.ascontiguousarray(mfcc[:, :n_mfcc], dtype=np.float32), n_frames=len(visual),
                              visual=visual.astype(np.float32),
                              speech=speech_frames(start, end, n_frames=len(visual), fps=corpus.fps)))
    return recs


# ----------------------------------------------------------------------------- the two voices' networks
LOG_FLOOR = -20.0  # the training talker's network's inputs: log posteriors, no lower than this


def log_phones(x: torch.Tensor) -> torch.Tensor:
    """Input frames (..., dims) with the phone posteriors as their logarithms, floored at ``LOG_FLOOR`` and
    mapped to [0, 1]: the inputs of the training talker's network."""
    n = len(PHONES)
    logged = torch.clamp(torch.log(torch.clamp(x[..., :n], min=1e-30)), min=LOG_FLOOR) / -LOG_FLOOR + 1
    return torch.cat([logged, x[..., n:]], dim=-1)


class TwoVoices(nn.Module):
    """The any-voice SW-DNN with its training talker's network (docs/swdnn.md): windows of the front
    end's frames, whose last column is :mod:`synthesis.features.talker`'s weight ``w``, in; ``any`` (on
    the posteriors) where ``w`` is 0, ``own`` (on their logarithms) where it is 1, and between them in
    proportion, out. Each network runs only on the windows that need it. The inputs come z-scored with
    the ``any`` network's statistics (the weight column with mean 0 and scale 1); the ``own`` network
    gets its own. Both are trained on the same visual frames, so their outputs are z-scored alike."""

    def __init__(self, config: SWDNNConfig):
        super().__init__()
        self.config = config
        expert = replace(config, n_mfcc=config.n_mfcc - 1)
        self.any, self.own = SWDNN(expert), SWDNN(expert)
        for name in ("any_mean", "any_std", "own_mean", "own_std"):
            self.register_buffer(name, torch.zeros(expert.n_mfcc))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        frames = z.view(len(z), self.config.audio_window, self.config.n_mfcc)
        w, x = frames[:, :, -1].mean(1, keepdim=True), frames[:, :, :-1]
        out = torch.zeros(len(z), self.config.n_outputs, dtype=z.dtype, device=z.device)
        anyone, own = w[:, 0] < 1, w[:, 0] > 0
        if anyone.any():
            out[anyone] = (1 - w[anyone]) * self.any(x[anyone].flatten(1))
        if own.any():
            heard = log_phones(x[own] * self.any_std + self.any_mean)
            out[own] += w[own] * self.own(((heard - self.own_mean) / self.own_std).flatten(1))
        return out


def two_voices(config: SWDNNConfig, any_net, any_norm: Normaliser, own_net, own_norm: Normaliser):
    """The :class:`TwoVoices` network of two trained networks, and its normaliser (``config`` counts the
    weight column among its inputs)."""
    if not (np.allclose(any_norm.visual_mean, own_norm.visual_mean) and np.allclose(any_norm.visual_std, own_norm.visual_std)):
        raise SWDNNError("the two networks were trained on different visual frames")
    net = TwoVoices(config)
    net.any.load_state_dict(any_net.state_dict())
    net.own.load_state_dict(own_net.state_dict())
    for name, v in (("any_mean", any_norm.mfcc_mean), ("any_std", any_norm.mfcc_std), ("own_mean", own_norm.mfcc_mean),
                    ("own_std", own_norm.mfcc_std)):
        getattr(net, name).copy_(torch.from_numpy(v))
    norm = Normaliser(np.append(any_norm.mfcc_mean, 0).astype(np.float32), np.append(any_norm.mfcc_std, 1).astype(np.float32),
                      any_norm.visual_mean, any_norm.visual_std)
    return net.eval(), norm


# --------------------------------------------------------------------------------------------- model
class SWDNNModel:
    """The sliding-window DNN (kind ``"swdnn"``).

    The constructor stores its arguments; :meth:`fit` sets ``visual_dims`` and ``fps`` from the corpus.
    Learned state: ``net_`` (:class:`swdnn.network.SWDNN`; :class:`TwoVoices` for an any-voice model with its
    training talker's network), ``normaliser_``, ``history_`` (per epoch), ``best_epoch_``, ``best_val_mse_``
    (z-scored units), ``own_voice_`` (the talker's network's best epoch, validation MSE and history).
    """

    kind = KIND

    def __init__(self, config: SWDNNConfig | None = None, train_config: TrainConfig | None = None, *,
                 frontend=None, phones=None, own_voice: bool = True, device: str | None = None):
        self.config = config or SWDNNConfig()
        self.train_config = train_config or TrainConfig()
        self.frontend = frontend  # audio_features.FrontEnd; the corpus's when None
        # features.phones.PosteriorFrontEnd: the any-voice model's inputs, phone posteriors; None: the paper's MFCCs
        self.phones = phones
        # with phones: train the training talker's network too, and the talker gate that picks it (TwoVoices)
        self.own_voice = own_voice and phones is not None
        self.own_voice_ = None  # the training talker's network's training, or why it was not trained
        self.device = device
        self.fps = self.config.fps
        self.aam_hash = ""
        self.rest_ = None  # (visual_dims,) the AAM's parameters of no motion; None in files from before the gate

    def fit(self, corpus: Corpus, *, checkpoint: str | os.PathLike | None = None, progress=None) -> "SWDNNModel":
        """Train on the corpus's training split, keeping the epoch with the lowest validation MSE."""
        from synthesis.features.aam import aam_hash

        if not corpus.aam_path.is_file():
            raise CorpusError(f"{corpus.aam_path}: missing (run `python -m synthesis features {corpus.root}` first)")
        from synthesis.features.extract import corpus_frontend

        self.frontend = self.frontend or corpus_frontend(corpus)
        self.aam_hash = aam_hash(corpus.aam_path)
        inputs = "mfcc.npy"
        if self.phones is not None:
            corpus_training_frames(corpus, self.phones, progress=progress is not None)
            inputs = ANY_VOICE_FILE
        train = corpus_recordings(corpus, "train", n_mfcc=self.config.n_mfcc, inputs=inputs)
        val = corpus_recordings(corpus, "val", n_mfcc=self.config.n_mfcc, inputs=inputs)
        if not train:
            raise CorpusError(f"{corpus.root}: the training split is empty")
        if not val:
            raise CorpusError(f"{corpus.root}: the validation split is empty (the best epoch is chosen on it)")
        self.config = replace(self.config, visual_dims=train[0].visual.shape[1], fps=corpus.fps)
        self.fps = corpus.fps
        self.rest_ = corpus_rest(corpus)
        device = self.device or default_device()
        result = fit(self.config, train, val, self.train_config, device=device, checkpoint=checkpoint, progress=progress)
        self.net_, self.normaliser_ = result.net.cpu().eval(), result.normaliser
        self.history_, self.best_epoch_, self.best_val_mse_ = result.history, result.best_epoch, result.best_val_mse
        if self.own_voice:
            self._fit_own_voice(corpus, train, val, device=device, checkpoint=checkpoint, progress=progress)
        return self

    def _fit_own_voice(self, corpus: Corpus, train, val, *, device, checkpoint, progress) -> None:
        """The training talker's network on the log posteriors, its talker gate, and the two made one; with
        too little speech to tell its voice from others, the network for any voice alone."""
        import sys

        from tqdm import tqdm

        from synthesis.features.talker import TalkerError, TalkerModel

        bar = tqdm(total=len(train) + len(val), desc="the training talker's voice", unit="utt", file=sys.stderr,
                   disable=progress is None)

        def heard(split):
            out = []
            for utt in corpus.ids(split):
                audio, rate = corpus.audio(utt)
                out.append(self.phones.talker_frames(mono(audio), rate))
                bar.update(1)
            return out

        try:
            with bar:
                talker = TalkerModel.fit(heard("train"), heard("val"))
        except TalkerError as exc:
            self.own_voice_ = {"skipped": f"{corpus.root}: {exc}; the model is the network for any voice alone"}
            return

        def logged(recs):
            return [replace(r, mfcc=log_phones(torch.from_numpy(r.mfcc)).numpy()) for r in recs]

        own = fit(self.config, logged(train), logged(val), self.train_config, device=device,
                  checkpoint=None if checkpoint is None else Path(str(checkpoint) + ".own"),
                  progress=None if progress is None else lambda r: progress({**r, "desc": "train swdnn, own voice"}))
        self.own_voice_ = {"best_epoch": int(own.best_epoch), "best_val_mse": float(own.best_val_mse),
                           "history": list(own.history)}
        self.phones = replace(self.phones, talker=talker)
        self.config = replace(self.config, n_mfcc=self.phones.dims)
        self.net_, self.normaliser_ = two_voices(self.config, self.net_, self.normaliser_, own.net.cpu().eval(),
                                                 own.normaliser)

    def features(self, audio: np.ndarray, rate: int) -> tuple[np.ndarray, int]:
        """(input frames at 100 Hz (n, n_mfcc) raw: MFCCs, or phone posteriors; video frames) of an audio array,
        refusing audio too short."""
        from synthesis.features.mfcc import mfcc, n_mfcc_frames

        samples = np.asarray(audio)
        if samples.ndim == 2 and samples.shape[1] > 2:
            raise SWDNNError(f"audio must be mono or stereo, got {samples.shape[1]} channels")
        samples = mono(samples)
        duration = len(samples) / rate
        n_frames = frame_count(duration, self.fps)
        if duration < 1 / self.fps or n_frames < 1:
            raise SWDNNError(f"audio of {duration:.3f} s is too short: the SW-DNN needs at least one video frame "
                             f"({1 / self.fps:.3f} s at {self.fps} fps)")
        if self.phones is not None:
            return self.phones.features(samples, rate, n_mfcc_frames(duration, self.frontend)), n_frames
        return mfcc(samples, rate, frontend=self.frontend)[:, :self.config.n_mfcc], n_frames

    def predict(self, audio: np.ndarray, rate: int) -> np.ndarray:
        """AAM parameters, (media.frame_count(len(audio) / rate, fps), visual_dims), raw units.

        Parameters
        ----------
        audio : np.ndarray [shape=(n,) or (n, 2)], float in [-1, 1], any rate
        rate : int, Hz
        """
        mf, n_frames = self.features(audio, rate)
        return rest_outside_speech(predict(self.net_, self.normaliser_, mf, n_frames), mono(np.asarray(audio)), rate,
                                   fps=self.fps, rest=self.rest_, reach_s=self.gate_reach_s)

    @property
    def gate_reach_s(self) -> float:
        """How far ahead the rest gate looks (:mod:`synthesis.models.rest`): within the look-ahead, so the
        gate never holds a live frame back."""
        return self.lookahead_ms / 1000 - CHUNK_S

    def stream(self, rate: int, *, z_scored: bool = False) -> "AudioStream":
        """A streaming predictor for audio at ``rate`` Hz fed in chunks."""
        return AudioStream(self, rate, z_scored=z_scored)

    @property
    def lookahead_ms(self) -> float:
        """Audio past a frame's time needed before it can be drawn, ms: the windows (with the audio
        window's shift into the past) plus what the inputs need past their frame (:func:`input_analysis_ms`);
        chunking and compute come on top."""
        cfg = self.config
        return (lookahead_ms(audio_window=cfg.audio_window, visual_window=cfg.visual_window, fps=cfg.fps,
                             mfcc_rate=cfg.mfcc_rate, audio_shift=cfg.audio_shift, visual_shift=cfg.visual_shift)
                + input_analysis_ms(self.frontend, self.phones))

    # ------------------------------------------------------------------------------------------ files
    def state_dict(self) -> dict:
        return {
            "kind": KIND, "format": FILE_FORMAT, "config": self.config.to_dict(),
            "train_config": asdict(self.train_config), "frontend": self.frontend.to_dict(),
            "normaliser": self.normaliser_.to_dict(),
            "state": {k: v.detach().cpu() for k, v in self.net_.state_dict().items()},
            "fps": self.fps, "aam_hash": self.aam_hash, "history": list(self.history_),
            "best_epoch": self.best_epoch_, "best_val_mse": self.best_val_mse_,
            "lookahead_ms": self.lookahead_ms,  # derived from config and frontend, for readers of the file
            "rest": None if self.rest_ is None else [float(v) for v in self.rest_],
            "inputs": {"kind": "mfcc"} if self.phones is None else self.phones.to_dict(),
            "own_voice": self.own_voice_,
        }

    def save(self, path: str | os.PathLike) -> None:
        from synthesis.models import write_model_file

        write_model_file(path, self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "SWDNNModel":
        from synthesis.features.mfcc import FrontEnd
        from synthesis.models import read_model_state

        state = read_model_state(path, kind=KIND, file_format=FILE_FORMAT)
        inputs = dict(state.get("inputs") or {"kind": "mfcc"})  # files from before any voice: the paper's MFCCs
        if inputs.get("kind") not in ("mfcc", PosteriorFrontEnd.kind):
            raise SWDNNError(f"{path}: inputs of kind {inputs.get('kind')!r}; this version knows 'mfcc' and "
                             f"{PosteriorFrontEnd.kind!r} (retrain it with `train swdnn --any-voice`)")
        model = cls(SWDNNConfig(**state["config"]), TrainConfig(**state["train_config"]),
                    frontend=FrontEnd.from_dict(state["frontend"]),
                    phones=None if inputs["kind"] == "mfcc" else PosteriorFrontEnd.from_dict(inputs))
        two = model.phones is not None and model.phones.talker is not None
        model.net_ = TwoVoices(model.config) if two else SWDNN(model.config)
        model.net_.load_state_dict(state["state"])
        model.own_voice, model.own_voice_ = two, state.get("own_voice")
        model.net_.eval()
        model.normaliser_ = Normaliser.from_dict(state["normaliser"])
        model.fps, model.aam_hash = int(state["fps"]), str(state["aam_hash"])
        model.history_, model.best_epoch_ = list(state["history"]), int(state["best_epoch"])
        model.best_val_mse_ = float(state["best_val_mse"])
        if state.get("rest") is not None:
            model.rest_ = np.asarray(state["rest"], np.float32)
        return model


def input_analysis_ms(frontend, phones=None) -> float:
    """Sound past an input frame's time that the frame needs, ms: half an MFCC analysis window, or for phone
    posteriors the acoustic model's whole window and the frames its delta-deltas look ahead."""
    return frontend.frame_ms / 2 if phones is None else phones.analysis_ms


# ----------------------------------------------------------------------------------------- streaming
class StreamingMFCC:
    """MFCC frames of audio arriving in chunks, each returned once no later audio can change it.

    Frame ``i`` is computed by :func:`synthesis.features.mfcc.mfcc` on a stretch of the audio that
    starts far enough before its window for the resampler's filter and the pre-emphasis, at a sample
    where the resampler's phase and the 10 ms frame grid line up with the whole recording's, so it
    equals the offline frame (to float rounding).
    """

    def __init__(self, rate: int, frontend):
        if not rate or rate <= 0:
            raise SWDNNError(f"rate={rate!r} must be positive")
        self.rate, self.fe = int(rate), frontend
        g = gcd(self.rate, frontend.rate)
        self.up, self.down = frontend.rate // g, self.rate // g
        # resample_poly's filter reaches 10 * max(up, down) upsampled samples each side: this many inputs
        self.margin = 0 if self.up == self.down else int(np.ceil(10 * max(self.up, self.down) / self.up)) + 2
        self.step = self.down * frontend.hop // gcd(self.up, frontend.hop)  # aligned start points, input samples
        self._buf = np.empty(0, dtype=np.float32)
        self._base = 0  # input sample index of _buf[0]
        self.received = 0  # input samples so far
        self.emitted = 0  # MFCC frames returned so far

    def _in_samples(self, r: float) -> float:
        """Resampled sample index -> input sample index."""
        return r * self.down / self.up

    def _compute(self, first: int, upto: int | None) -> np.ndarray:
        from synthesis.features.mfcc import mfcc

        hop, L = self.fe.hop, self.fe.frame_len
        lo = int(np.floor(self._in_samples(first * hop - L // 2 - 1))) - self.margin
        s0 = max(0, (lo // self.step) * self.step)
        s0 = max(s0, self._base)
        seg = self._buf[s0 - self._base:]
        offset = (s0 * self.up // self.down) // hop  # frames before the segment's start
        mf = mfcc(seg, self.rate, frontend=self.fe)
        end = len(mf) + offset if upto is None else upto
        self._buf, self._base = self._buf[s0 - self._base:], s0  # nothing before s0 is needed again
        return mf[first - offset:end - offset]

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Next chunk, (n,) or (n, 2); returns the MFCC frames now final, (m, n_ceps)."""
        x = mono(np.asarray(samples)).astype(np.float32)
        self._buf = np.concatenate([self._buf, x])
        self.received += len(x)
        hop, L = self.fe.hop, self.fe.frame_len
        # frame i is final when input reaches past its window's last resampled sample plus the filter
        ready = int(np.floor(((self._buf_end_r()) - (L - L // 2)) / hop)) + 1
        if ready <= self.emitted:
            return np.empty((0, self.fe.n_ceps), dtype=np.float32)
        out = self._compute(self.emitted, ready)
        self.emitted = ready
        return out

    def _buf_end_r(self) -> float:
        """The last resampled sample index no later input can change, plus one."""
        return (self.received - self.margin) * self.up / self.down

    def finish(self) -> np.ndarray:
        """The remaining frames, up to ``n_mfcc_frames(duration)``."""
        from synthesis.features.mfcc import n_mfcc_frames

        total = n_mfcc_frames(self.received / self.rate, self.fe)
        if total <= self.emitted:
            return np.empty((0, self.fe.n_ceps), dtype=np.float32)
        out = self._compute(self.emitted, None)
        self.emitted = total
        return out


class AudioStream:
    """Audio chunks in, final visual frames out (raw AAM units, or z-scored): the SW-DNN in streaming use."""

    def __init__(self, model: SWDNNModel, rate: int, *, z_scored: bool = False):
        self.model, self.rate = model, int(rate)
        # the inputs as they become final: cepstra, or the any-voice model's phone posteriors
        self.mfcc = StreamingMFCC(rate, model.frontend) if model.phones is None else model.phones.stream(rate)
        self.predictor = StreamingPredictor(model.net_, model.normaliser_, z_scored=z_scored)
        # raw frames rest outside speech as predict's do; z-scored ones (for benches) are the network's own
        self.gate = None if z_scored or model.rest_ is None else StreamingGate(
            rate, fps=model.fps, rest=model.rest_, reach_s=model.gate_reach_s)

    def _gated(self, frames: np.ndarray) -> np.ndarray:
        return frames if self.gate is None else self.gate.take(frames)

    def _heard(self, samples: np.ndarray) -> np.ndarray:
        if self.gate is not None:
            self.gate.push(mono(np.asarray(samples)))
        return self.mfcc.push(samples)[:, :self.model.config.n_mfcc]

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Next chunk of audio, (n,) or (n, 2); returns the visual frames now final, (m, dims)."""
        return self._gated(self.predictor.push(self._heard(samples)))

    def feed(self, samples: np.ndarray) -> np.ndarray:
        """:meth:`push` without the network: the z-scored inputs of the windows now complete,
        (m, audio_window * n_mfcc), whose predicted windows go to :meth:`take` (for batching streams)."""
        return self.predictor.feed(self._heard(samples))

    def take(self, windows: np.ndarray) -> np.ndarray:
        """The predicted windows of the last :meth:`feed`, (m, visual_window, dims); the frames now final."""
        return self._gated(self.predictor.take(windows))

    def finish(self) -> np.ndarray:
        """End of the audio: the remaining visual frames."""
        n_frames = frame_count(self.mfcc.received / self.rate, self.model.fps)
        last = self.predictor.push(self.mfcc.finish()[:, :self.model.config.n_mfcc])
        if self.gate is None:
            return np.concatenate([last, self.predictor.finish(n_frames)])
        held = self.gate.take(last)
        self.gate.finish()
        return np.concatenate([held, self.gate.take(self.predictor.finish(n_frames))])

    def lookahead_ms(self) -> float:
        """Audio past a frame's time needed before it is emitted, ms: :attr:`SWDNNModel.lookahead_ms`
        (chunking and compute come on top)."""
        return self.model.lookahead_ms


# ------------------------------------------------------------------------------------------ commands
class EpochBar:
    """A tqdm bar over epochs showing train and validation MSE (z-scored) and the best epoch so far;
    the ``progress`` callback of :func:`swdnn.train.fit`."""

    def __init__(self, desc: str = "train swdnn", **tqdm_kw):
        self.desc, self.kw, self.bar = desc, tqdm_kw, None

    def __call__(self, r: dict) -> None:
        from tqdm import tqdm

        if self.bar is None or r.get("start"):  # a second training (the any-voice model's own voice) a second bar
            self.close()
            self.bar = tqdm(total=r["epochs"], initial=r["epoch"], desc=r.get("desc", self.desc), unit="epoch",
                            **self.kw)
            if "train_samples" in r and self.kw.get("leave", True):
                self.bar.write(f"{r['train_samples']} training samples (speech frames), {r['val_frames']} "
                               f"validation speech frames (always predicting the training mean scores "
                               f"{r['val_mse_of_mean']:.4f})" + (f"; resumed after epoch {r['epoch']}" if r["epoch"] else ""))
        else:
            self.bar.update(r["epoch"] - self.bar.n)
        if r.get("val_mse") is not None:
            self.bar.set_postfix_str(f"train {r['train_mse']:.4f} val {r['val_mse']:.4f} "
                                     f"best {r['best_val_mse']:.4f} @{r['best_epoch']}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def cmd_train(args) -> int:
    from swdnn.stream import shifts_for

    from synthesis.features.extract import corpus_frontend

    corpus = Corpus(args.corpus)
    frontend = corpus_frontend(corpus)
    phones = PosteriorFrontEnd() if getattr(args, "any_voice", False) else None
    target = getattr(args, "lookahead_ms", None)
    if target is None and phones is not None:
        # phone posteriors need more sound past their frame than cepstra: the audio window moves into the past by
        # as much, so that the look-ahead stays the paper's SW-DNN's at the same windows
        target = round(lookahead_ms(audio_window=args.audio_window, visual_window=args.visual_window, fps=corpus.fps)
                       + input_analysis_ms(frontend))
    shift, visual_shift = 0, 0
    if target is not None:
        try:
            shift, visual_shift = shifts_for(target, audio_window=args.audio_window,
                                             visual_window=args.visual_window, fps=corpus.fps,
                                             analysis_ms=input_analysis_ms(frontend, phones))
        except ValueError as exc:
            raise SWDNNError(f"--lookahead-ms {target:g}: {exc}") from None
    config = SWDNNConfig(audio_window=args.audio_window, visual_window=args.visual_window,
                         n_mfcc=args.mfcc if phones is None else phones.dims,
                         hidden=args.hidden, layers=args.layers, dropout=args.dropout, fps=corpus.fps,
                         audio_shift=shift, visual_shift=visual_shift,
                         input_std_floor=1e-6 if phones is None else 1.0)
    train_config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                               momentum=args.momentum, patience=args.patience, seed=args.seed,
                               weight_decay=args.weight_decay, rest_frames=args.rest_frames)
    if phones is None and not 1 <= args.mfcc <= 40:
        raise SWDNNError(f"--mfcc {args.mfcc} must be between 1 and 40")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    checkpoint = out.with_name(out.name + ".ckpt")
    device = args.device or default_device()
    centred = "centred" if not shift else f"{shift} frames into the past"
    if visual_shift:
        centred += f"; the visual window {visual_shift} frame(s) ahead of its frame"
    look = SWDNNModel(config, frontend=frontend, phones=phones).lookahead_ms
    inputs = (f"{config.n_mfcc} MFCCs" if phones is None else
              f"any voice: {phones.dims - 1} phone posteriors from PocketSphinx's acoustic model and the loudness")
    print(f"SW-DNN: audio window {config.audio_window} frames (~{10 * config.audio_window + 20} ms, {centred}; "
          f"look-ahead {look:.1f} ms), visual "
          f"window {config.visual_window} frames ({1000 * config.visual_window / corpus.fps:.0f} ms), "
          f"{inputs}, {config.layers} x {config.hidden} hidden, dropout {config.dropout}"
          + (f", weight decay {train_config.weight_decay:g}" if train_config.weight_decay else "")
          + (", trained on every frame" if train_config.rest_frames else "") + "; "
          f"device {device}" + (f"; resuming from {checkpoint}" if checkpoint.exists() else ""))
    bar = EpochBar()
    t0 = time.time()
    try:
        model = SWDNNModel(config, train_config, phones=phones, own_voice=not getattr(args, "no_own_voice", False),
                           device=device).fit(corpus, checkpoint=checkpoint, progress=bar)
    finally:
        bar.close()
    model.save(out)
    checkpoint.unlink(missing_ok=True)
    Path(str(checkpoint) + ".own").unlink(missing_ok=True)
    h = model.history_
    per_epoch = np.mean([e["seconds"] for e in h]) if h else float("nan")
    own = model.own_voice_ or {}
    print(f"{out}: best epoch {model.best_epoch_} of {len(h)}, validation MSE {model.best_val_mse_:.4f} (z-scored)"
          + (f"; the training talker's network {own['best_val_mse']:.4f} at epoch {own['best_epoch']}, taken as a "
             f"voice scores from {model.phones.talker.low:.1f} to {model.phones.talker.high:.1f} against the "
             f"training talker's model" if "best_epoch" in own else "")
          + f"; {per_epoch:.1f} s per epoch, {time.time() - t0:.0f} s this run")
    if "skipped" in own:
        print(own["skipped"])
    return 0
