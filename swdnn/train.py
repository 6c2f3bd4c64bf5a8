"""Training the SW-DNN (paper section 3.3): MSE on z-scored windows, SGD with Nesterov momentum, the
epoch with the lowest validation MSE kept, optional early stopping, a checkpoint every epoch to resume.

Validation MSE is measured as the model is used: every frame of each validation recording predicted,
the windows overlap-averaged (Eq. 4), and the squared error taken over the speech frames, in z-scored
units. So a frame-wise network (visual window 1) and a windowed one are scored on the same targets.

A resumed run repeats an uninterrupted one exactly on the same device: each epoch's shuffle and dropout
draw from generators seeded by ``(seed, epoch)``.
"""
from __future__ import annotations

import copy
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from .network import SWDNN, Normaliser, SWDNNConfig, predict_windows
from .windows import Recording, WindowedData, overlap_average, windowed


class TrainError(ValueError):
    """Training data or settings that cannot be used; the message says what and why."""


@dataclass
class TrainConfig:
    epochs: int = 200  # the paper: 20 for selection, then 180 more
    batch_size: int = 128  # not given in the paper
    lr: float = 1e-4
    momentum: float = 0.9  # Nesterov; not given in the paper
    patience: int | None = None  # stop after this many epochs without a better validation MSE
    seed: int = 0
    weight_decay: float = 0.0  # L2 penalty on every weight (SGD's); not in the paper, which regularises by dropout
    rest_frames: bool = False  # train on every frame, silences too; the paper trains on the speech frames

    def __post_init__(self):
        if self.epochs < 1:
            raise TrainError(f"epochs={self.epochs} must be at least 1")
        if self.batch_size < 2:
            raise TrainError(f"batch_size={self.batch_size} must be at least 2 (batch normalisation)")
        if not self.lr > 0:
            raise TrainError(f"lr={self.lr} must be positive")
        if not 0 <= self.momentum < 1:
            raise TrainError(f"momentum={self.momentum} must be in [0, 1)")
        if not self.weight_decay >= 0:
            raise TrainError(f"weight_decay={self.weight_decay} must be zero or positive")
        if self.patience is not None and self.patience < 1:
            raise TrainError(f"patience={self.patience} must be at least 1")


@dataclass
class TrainResult:
    net: SWDNN  # the network of the best validation epoch, in evaluation mode
    normaliser: Normaliser
    best_epoch: int  # 1-based
    best_val_mse: float  # z-scored units
    history: list[dict] = field(default_factory=list)  # per epoch: epoch, train_mse, val_mse, seconds


def default_device() -> str:
    return "cuda" if torch.cuda.is_available() else "cpu"


def normaliser_for(recordings: list[Recording], *, input_floor: float = 1e-6) -> Normaliser:
    """Training statistics: MFCCs over all frames (the audio windows reach into the silence), AAM
    parameters over the speech frames (the targets), so that z = 0 is the training mean the paper's
    "always the mean" baseline predicts and that baseline scores an MSE of about 1."""
    return Normaliser.fit(np.concatenate([r.mfcc for r in recordings]),
                          np.concatenate([r.visual[r.speech_rows] for r in recordings]), input_floor=input_floor)


def mean_baseline_mse(data: WindowedData) -> float:
    """Validation MSE of always predicting the training mean (z = 0) over the speech frames, z-scored."""
    return float(np.mean(np.square(data.visual[data.frame[data.speech]].astype(np.float64))))


def _z(data: WindowedData, norm: Normaliser) -> WindowedData:
    return WindowedData(**{**data.__dict__, "audio": norm.mfcc_z(data.audio), "visual": norm.visual_z(data.visual)})


def validation_mse(net: SWDNN, data: WindowedData) -> float:
    """MSE over the speech frames of the overlap-averaged predictions of every frame of every recording.

    ``data`` holds all frames of each recording (``windowed(..., speech_only=False)``), z-scored.
    """
    cfg = net.config
    windows = predict_windows(net, data.inputs(np.arange(len(data))))
    sq, n, start = 0.0, 0, 0
    for length in data.lengths:
        rows = np.arange(start, start + length)
        frames = overlap_average(windows[rows], cfg.visual_shift)
        speech = data.speech[rows]
        err = frames[speech] - data.visual[data.frame[rows][speech]]
        sq += float(np.square(err.astype(np.float64)).sum())
        n += err.size
        start += length
    assert start == len(data) and cfg.visual_dims == data.visual.shape[1]
    return sq / max(n, 1)


def fit(
    model_config: SWDNNConfig,
    train: list[Recording],
    val: list[Recording],
    train_config: TrainConfig = TrainConfig(),
    *,
    device: str | None = None,
    checkpoint: str | os.PathLike | None = None,
    progress: Callable[[dict], None] | None = None,
) -> TrainResult:
    """Train a network on ``train``, keep the epoch with the lowest validation MSE on ``val``.

    Parameters
    ----------
    model_config : SWDNNConfig; ``n_mfcc`` and ``visual_dims`` must match the recordings' arrays
    train, val : list of Recording with ``visual`` set; ``speech`` picks the training samples
    checkpoint : path or None; written after every epoch, and resumed from when it exists and was made
        with the same configuration and data
    progress : callable or None; called once before the first epoch (with ``start`` True, the epochs
        already done, more than 0 when resumed, ``train_samples``, ``val_frames`` and
        ``val_mse_of_mean``, the score of always predicting the training mean) and after every epoch,
        with a dict of ``epoch`` (done), ``epochs``, ``train_mse``, ``val_mse``, ``best_val_mse``,
        ``best_epoch``
    """
    if not train:
        raise TrainError("no training recordings")
    if not val:
        raise TrainError("no validation recordings: the best epoch is chosen on validation MSE")
    for name, recs in (("train", train), ("val", val)):
        for r, rec in enumerate(recs):
            if rec.mfcc.ndim != 2 or rec.mfcc.shape[1] != model_config.n_mfcc:
                raise TrainError(f"{name} recording {r}: mfcc must be (frames, {model_config.n_mfcc}), "
                                 f"got shape {rec.mfcc.shape}")
            if rec.visual is None or rec.visual.ndim != 2 or rec.visual.shape[1] != model_config.visual_dims:
                got = None if rec.visual is None else rec.visual.shape
                raise TrainError(f"{name} recording {r}: visual must be (frames, {model_config.visual_dims}), "
                                 f"got {got}")
    device = device or default_device()
    windows = dict(audio_window=model_config.audio_window, visual_window=model_config.visual_window,
                   fps=model_config.fps, mfcc_rate=model_config.mfcc_rate, audio_shift=model_config.audio_shift,
                   visual_shift=model_config.visual_shift)
    norm = normaliser_for(train, input_floor=model_config.input_std_floor)
    train_data = _z(windowed(train, speech_only=not train_config.rest_frames, **windows), norm)
    val_data = _z(windowed(val, speech_only=False, **windows), norm)
    if len(train_data) < 2:
        raise TrainError(f"only {len(train_data)} training sample(s): the recordings hold too little speech")
    fingerprint = [len(train_data), len(val_data), float(train_data.audio.sum()), float(train_data.visual.sum())]

    torch.manual_seed(train_config.seed)
    net = SWDNN(model_config).to(device)
    opt = sgd(net, lr=train_config.lr, momentum=train_config.momentum, weight_decay=train_config.weight_decay)
    state = {"epoch": 0, "history": [], "best_val_mse": float("inf"), "best_epoch": 0, "best_state": None}

    ckpt_path = Path(checkpoint) if checkpoint is not None else None
    if ckpt_path is not None and ckpt_path.exists():
        ckpt = torch.load(ckpt_path, map_location=device, weights_only=True)
        same = (ckpt.get("model_config") == model_config.to_dict()
                # a checkpoint made before a setting existed was made at its default
                and {**asdict(TrainConfig()), **ckpt.get("train_config", {}), "epochs": None}
                == {**asdict(train_config), "epochs": None}
                and ckpt.get("fingerprint") == fingerprint)
        if not same:
            raise TrainError(f"{ckpt_path}: a checkpoint of another configuration or other data; delete it "
                             "to start afresh, or rerun with the settings it was made with")
        net.load_state_dict(ckpt["net"])
        opt.load_state_dict(ckpt["opt"])
        state = {k: ckpt[k] for k in state}

    # The frames live on the device once; mini-batches are gathered there by index.
    audio = torch.from_numpy(train_data.audio).to(device)
    visual = torch.from_numpy(train_data.visual).to(device)
    audio_index = torch.from_numpy(train_data.audio_index).to(device)
    visual_index = torch.from_numpy(train_data.visual_index).to(device)
    bs = train_config.batch_size
    n = len(train_data)

    if progress:
        last = state["history"][-1] if state["history"] else {"train_mse": None, "val_mse": None}
        progress({**last, "epoch": state["epoch"], "epochs": train_config.epochs, "start": True, **_best(state),
                  "train_samples": len(train_data), "val_frames": int(val_data.speech.sum()),
                  "val_mse_of_mean": mean_baseline_mse(val_data)})
    while state["epoch"] < train_config.epochs:
        if train_config.patience and state["epoch"] - state["best_epoch"] >= train_config.patience:
            break
        epoch = state["epoch"] + 1
        t0 = time.perf_counter()
        order = torch.from_numpy(np.random.default_rng([train_config.seed, epoch]).permutation(n)).to(device)
        torch.manual_seed(train_config.seed * 1_000_003 + epoch)
        train_mse = train_epoch(net, opt, audio, visual, audio_index, visual_index, order, bs)
        if not np.isfinite(train_mse):
            raise TrainError(f"epoch {epoch}: the training loss diverged ({train_mse}); lower the learning rate")
        val_mse = validation_mse(net, val_data)
        if val_mse < state["best_val_mse"]:
            state["best_val_mse"], state["best_epoch"] = val_mse, epoch
            state["best_state"] = copy.deepcopy(net.state_dict())
        record = {"epoch": epoch, "train_mse": train_mse, "val_mse": val_mse,
                  "seconds": time.perf_counter() - t0}
        state["history"].append(record)
        state["epoch"] = epoch
        if ckpt_path is not None:
            _save_checkpoint(ckpt_path, {**state, "net": net.state_dict(), "opt": opt.state_dict(),
                                         "model_config": model_config.to_dict(),
                                         "train_config": asdict(train_config), "fingerprint": fingerprint})
        if progress:
            progress({**record, "epochs": train_config.epochs, **_best(state)})

    best = SWDNN(model_config).to(device)
    best.load_state_dict(state["best_state"])
    best.eval()
    return TrainResult(best, norm, state["best_epoch"], state["best_val_mse"], state["history"])


def sgd(net: nn.Module, *, lr: float, momentum: float, weight_decay: float = 0.0) -> torch.optim.SGD:
    """SGD with Nesterov momentum and an optional L2 penalty; the fused kernel (one pass over the weights,
    ~7x faster a step on the CPU than the per-tensor loop) where this torch has it."""
    kw = dict(lr=lr, momentum=momentum, nesterov=True, weight_decay=weight_decay)
    try:
        return torch.optim.SGD(net.parameters(), fused=True, **kw)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.SGD(net.parameters(), **kw)


def train_epoch(net: SWDNN, opt: torch.optim.Optimizer, audio: torch.Tensor, visual: torch.Tensor,
                audio_index: torch.Tensor, visual_index: torch.Tensor, order: torch.Tensor,
                batch_size: int) -> float:
    """One pass over the samples in ``order``, mini-batches gathered by index; the mean training MSE.

    ``audio`` (frames, n_mfcc) and ``visual`` (frames, dims) are z-scored frames; ``audio_index``
    (samples, audio_window) and ``visual_index`` (samples, visual_window) index into them.
    """
    net.train()
    loss_fn = nn.MSELoss()
    total, seen = torch.zeros((), device=audio.device), 0
    for i in range(0, len(order), batch_size):
        rows = order[i:i + batch_size]
        if len(rows) < 2:  # batch normalisation needs two samples
            continue
        x = audio[audio_index[rows]].reshape(len(rows), -1)  # (batch, audio_window * n_mfcc)
        y = visual[visual_index[rows]].reshape(len(rows), -1)  # (batch, visual_window * dims)
        loss = loss_fn(net(x), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += loss.detach() * len(rows)
        seen += len(rows)
    return float(total) / max(seen, 1)


def _best(state: dict) -> dict:
    return {"best_val_mse": state["best_val_mse"], "best_epoch": state["best_epoch"]}


def _save_checkpoint(path: Path, ckpt: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(ckpt, tmp)
    os.replace(tmp, path)
