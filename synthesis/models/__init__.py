"""The one interface every model kind shares, and loading a model file of any kind.

A model file is a ``torch.save`` of a dict of plain values, tensors and numpy-free containers, loadable
with ``torch.load(weights_only=True)``; its ``"kind"`` key says which class reads it. Every model
computes its own features from audio with the front-end settings it stores, so ``predict`` needs only
the file and the audio.
"""
from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

#: kind -> "module:Class"; a new model kind drops in here and everything downstream takes it.
MODEL_KINDS = {
    "swdnn": "synthesis.models.swdnn:SWDNNModel",
    "hmmi": "synthesis.models.hmmi:HMMIModel",
}
#: The condition name a model's clips get in a study bundle unless the user names it.
DISPLAY_NAMES = {"swdnn": "SW-DNN", "hmmi": "HMMI"}


class ModelError(ValueError):
    """A model file that cannot be used; the message names the file and the reason."""


@runtime_checkable
class Model(Protocol):
    kind: str  # a key of MODEL_KINDS
    fps: int  # video rate of the predictions, frames per second
    aam_hash: str  # content hash of the aam.npz the model was trained for

    def fit(self, corpus) -> "Model": ...

    def predict(self, audio: np.ndarray, rate: int) -> np.ndarray:
        """AAM parameters, (media.frame_count(len(audio) / rate, fps), dims), raw (not z-scored) units."""
        ...

    def save(self, path: str | os.PathLike) -> None: ...

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Model": ...


def model_class(kind: str):
    if kind not in MODEL_KINDS:
        raise ModelError(f"unknown model kind {kind!r}; known: {', '.join(MODEL_KINDS)}")
    module, name = MODEL_KINDS[kind].split(":")
    return getattr(importlib.import_module(module), name)


def read_model_file(path: str | os.PathLike) -> dict:
    """The saved dict of a model file, checked for a known ``kind``."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelError(f"{path}: not a model file of this project ({exc})") from exc
    if not isinstance(state, dict) or "kind" not in state:
        raise ModelError(f"{path}: not a model file of this project (no 'kind')")
    if state["kind"] not in MODEL_KINDS:
        raise ModelError(f"{path}: unknown model kind {state['kind']!r}; known: {', '.join(MODEL_KINDS)}")
    return state


def write_model_file(path: str | os.PathLike, state: dict) -> None:
    """Save a model's dict (with its ``kind`` and ``format``) atomically: no half-written model file."""
    import torch

    from synthesis.media import atomic_path

    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def read_model_state(path: str | os.PathLike, *, kind: str, file_format: int) -> dict:
    """:func:`read_model_file`, refused unless it holds a model of ``kind`` in ``file_format``."""
    state = read_model_file(path)
    if state["kind"] != kind:
        raise ModelError(f"{path}: a {state['kind']!r} model, not {kind!r}")
    if state.get("format") != file_format:
        raise ModelError(f"{path}: {DISPLAY_NAMES.get(kind, kind)} file format {state.get('format')!r}, "
                         f"this code reads {file_format}")
    return state


def load_model(path: str | os.PathLike) -> Model:
    """Load a model file of any kind."""
    kind = read_model_file(path)["kind"]
    return model_class(kind).load(path)


def display_name(model: Model) -> str:
    return DISPLAY_NAMES.get(model.kind, model.kind)


def load_models_for(aam_path: str | os.PathLike, named: list[tuple[str | None, str]], *,
                    taken: tuple[str, ...] = ()) -> dict[str, Model]:
    """Load ``(name or None, path)`` model files for the corpus whose AAM is ``aam_path``.

    A model without a name is named by its kind (``SW-DNN``, ``HMMI``). Refused: two models of one name,
    a name in ``taken``, and a model trained for another AAM (its recorded hash differs).
    """
    from synthesis.features.aam import aam_hash

    expected = aam_hash(aam_path)
    models: dict[str, Model] = {}
    for name, path in named:
        model = load_model(path)
        name = name or display_name(model)
        if name in models or name in taken:
            raise ModelError(f"condition name {name!r} is taken: name the model with NAME=MODEL")
        if model.aam_hash != expected:
            raise ModelError(f"{path}: trained for another AAM (hash {model.aam_hash[:12]}), "
                             f"{aam_path} has {expected[:12]}")
        models[name] = model
    return models


def parse_named_models(specs: list[str]) -> list[tuple[str | None, str]]:
    """``["SW-DNN=a.pt", "b.pt"]`` -> ``[("SW-DNN", "a.pt"), (None, "b.pt")]``."""
    out = []
    for spec in specs:
        name, sep, path = spec.partition("=")
        out.append((name, path) if sep and name and not Path(spec).exists() else (None, spec))
    return out
