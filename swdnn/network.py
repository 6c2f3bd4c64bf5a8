"""The sliding-window DNN (paper section 2): a window of MFCC frames in, a window of AAM frames out.

Fully connected: ``layers`` hidden layers of ``hidden`` ReLU units, each followed by batch normalisation
and dropout, then a linear output of ``visual_window * visual_dims`` values. Inputs and outputs are
z-scored with training statistics (:class:`Normaliser`); :func:`predict` turns the overlapping output
windows of a whole recording into one trajectory in raw AAM units (paper Eq. 4).

Loading a saved network is ``SWDNN(SWDNNConfig(**d["config"]))`` then ``load_state_dict(d["state"])``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from .windows import MFCC_RATE, audio_window_indices, check_windows, overlap_average


@dataclass
class SWDNNConfig:
    audio_window: int = 32  # MFCC frames per input window (32 = 340 ms)
    n_mfcc: int = 25  # cepstra kept per MFCC frame (the paper's best, Figure 1)
    visual_window: int = 3  # video frames per output window, odd (3 = 100 ms at 30 fps)
    visual_dims: int = 47  # AAM parameters per video frame; fit sets it from the data
    hidden: int = 2000  # units per hidden layer
    layers: int = 3  # hidden layers
    dropout: float = 0.5  # on every hidden layer
    batch_norm: bool = True
    fps: int = 30  # video frames per second
    mfcc_rate: int = MFCC_RATE  # MFCC frames per second (10 ms hop)
    audio_shift: int = 0  # MFCC frames the audio window lies in the past of centred (a shorter look-ahead)
    visual_shift: int = 0  # video frames the visual window lies in the future of centred, at most its half
    # inputs are z-scored with their training std, floored here: 1 for phone posteriors (the any-voice inputs),
    # which are then only centred, so that a phone the training never heard cannot reach the network a million
    # strong
    input_std_floor: float = 1e-6

    def __post_init__(self):
        check_windows(audio_window=self.audio_window, visual_window=self.visual_window)
        for name in ("n_mfcc", "visual_dims", "hidden", "layers", "fps", "mfcc_rate"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name}={getattr(self, name)} must be a positive integer")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout={self.dropout} must be in [0, 1)")
        if int(self.audio_shift) != self.audio_shift or self.audio_shift < 0:
            raise ValueError(f"audio_shift={self.audio_shift} must be a whole number of MFCC frames, 0 or more")
        if int(self.visual_shift) != self.visual_shift or not 0 <= self.visual_shift <= (self.visual_window - 1) // 2:
            raise ValueError(f"visual_shift={self.visual_shift} must be between 0 and {(self.visual_window - 1) // 2} "
                             f"video frames for a {self.visual_window}-frame visual window")

    @property
    def n_inputs(self) -> int:
        return self.audio_window * self.n_mfcc

    @property
    def n_outputs(self) -> int:
        return self.visual_window * self.visual_dims

    def to_dict(self) -> dict:
        return asdict(self)

    def flops_per_prediction(self) -> int:
        """Multiply-adds x 2 of one forward pass (the linear layers; the rest is negligible)."""
        sizes = [self.n_inputs] + [self.hidden] * self.layers + [self.n_outputs]
        return 2 * sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


class SWDNN(nn.Module):
    def __init__(self, config: SWDNNConfig):
        super().__init__()
        self.config = config
        blocks, width = [], config.n_inputs
        for _ in range(config.layers):
            blocks += [nn.Linear(width, config.hidden)]
            if config.batch_norm:
                blocks += [nn.BatchNorm1d(config.hidden)]
            blocks += [nn.ReLU(), nn.Dropout(config.dropout)]
            width = config.hidden
        blocks += [nn.Linear(width, config.n_outputs)]
        self.net = nn.Sequential(*blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: (batch, audio_window * n_mfcc) z-scored -> (batch, visual_window * visual_dims) z-scored
        return self.net(x)


@dataclass
class Normaliser:
    """Per-coefficient z-scoring of MFCC frames and AAM frames with training statistics."""

    mfcc_mean: np.ndarray  # (n_mfcc,)
    mfcc_std: np.ndarray  # (n_mfcc,)
    visual_mean: np.ndarray  # (dims,)
    visual_std: np.ndarray  # (dims,)

    @classmethod
    def fit(cls, mfcc: np.ndarray, visual: np.ndarray, *, input_floor: float = 1e-6) -> "Normaliser":
        """From all training frames: ``mfcc`` (frames, n_mfcc), ``visual`` (frames, dims); the inputs' std
        floored at ``input_floor``."""
        floor = 1e-6  # a constant coefficient must not divide by zero
        return cls(mfcc.mean(0).astype(np.float32), np.maximum(mfcc.std(0), input_floor).astype(np.float32),
                   visual.mean(0).astype(np.float32), np.maximum(visual.std(0), floor).astype(np.float32))

    def mfcc_z(self, mfcc: np.ndarray) -> np.ndarray:
        return ((mfcc - self.mfcc_mean) / self.mfcc_std).astype(np.float32)

    def visual_z(self, visual: np.ndarray) -> np.ndarray:
        return ((visual - self.visual_mean) / self.visual_std).astype(np.float32)

    def visual_raw(self, visual_z: np.ndarray) -> np.ndarray:
        return (visual_z * self.visual_std + self.visual_mean).astype(np.float32)

    def to_dict(self) -> dict:
        """Tensors, so that a model file loads with ``torch.load(weights_only=True)``."""
        return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> "Normaliser":
        return cls(**{k: np.asarray(v, dtype=np.float32) for k, v in d.items()})


@torch.inference_mode()
def predict_windows(net: SWDNN, inputs: np.ndarray, *, batch_size: int = 4096) -> np.ndarray:
    """Forward passes in evaluation mode (batch-norm running statistics, no dropout).

    Parameters
    ----------
    inputs : np.ndarray [shape=(samples, audio_window * n_mfcc)], z-scored

    Returns
    -------
    np.ndarray [shape=(samples, visual_window, visual_dims)], z-scored
    """
    net.eval()
    device = next(net.parameters()).device
    cfg = net.config
    out = np.empty((len(inputs), cfg.visual_window, cfg.visual_dims), dtype=np.float32)
    for i in range(0, len(inputs), batch_size):
        x = torch.as_tensor(inputs[i:i + batch_size], dtype=torch.float32, device=device)
        out[i:i + batch_size] = net(x).view(len(x), cfg.visual_window, cfg.visual_dims).cpu().numpy()
    return out


def predict_z(net: SWDNN, mfcc_z: np.ndarray, n_frames: int, *, batch_size: int = 4096) -> np.ndarray:
    """A whole recording's trajectory, z-scored.

    Parameters
    ----------
    mfcc_z : np.ndarray [shape=(n_mfcc_frames, n_mfcc)], z-scored MFCC frames at ``mfcc_rate`` Hz
    n_frames : int, video frames to predict

    Returns
    -------
    np.ndarray [shape=(n_frames, visual_dims)], the overlap-average of the predicted windows
    """
    cfg = net.config
    if mfcc_z.ndim != 2 or mfcc_z.shape[1] != cfg.n_mfcc:
        raise ValueError(f"mfcc must be (frames, {cfg.n_mfcc}), got shape {mfcc_z.shape}")
    index = audio_window_indices(n_frames, len(mfcc_z), audio_window=cfg.audio_window, fps=cfg.fps,
                                 mfcc_rate=cfg.mfcc_rate, audio_shift=cfg.audio_shift)
    windows = predict_windows(net, mfcc_z[index].reshape(n_frames, -1), batch_size=batch_size)
    return overlap_average(windows, cfg.visual_shift)


def predict(net: SWDNN, norm: Normaliser, mfcc: np.ndarray, n_frames: int) -> np.ndarray:
    """A whole recording's AAM trajectory in raw units, (n_frames, visual_dims), from raw MFCCs
    (n_mfcc_frames, n_mfcc)."""
    return norm.visual_raw(predict_z(net, norm.mfcc_z(mfcc), n_frames))
