"""The AAM as the page draws it: one description (JSON) and one blob of images (bytes), sent once.

The page's WebGL draws ``mesh_mean + y @ mesh_basis`` as a triangle mesh textured with ``box_mean + y @
box_basis`` over the canvas frame, at its head pose: :meth:`synthesis.features.aam.AAM.render` on the GPU of the viewer, so the server
sends 47 numbers a frame instead of an image. The texture basis is quantised to 8 bits per value with one
scale per parameter (``value = (byte - 128) * scale``): 0.25 grey levels RMS from the float basis on the
demo talker's frames (1.3 at most), a quarter the bytes of float32, and any WebGL 2 samples it linearly.
"""
from __future__ import annotations

import json

import numpy as np


def mouth_points(names: list[str]) -> dict[str, list[int]]:
    """Indices of the landmarks whose mean gives the upper and lower lip (the inner lip where named)."""
    for upper, lower in (("inner_lip_upper", "inner_lip_lower"), ("lip_upper", "lip_lower"), ("upper", "lower")):
        u = [i for i, n in enumerate(names) if upper in n]
        lo = [i for i, n in enumerate(names) if lower in n]
        if u and lo:
            return {"upper": u, "lower": lo}
    return {"upper": [], "lower": []}


def face_payload(aam, *, landmark_names: list[str] | None, fps: float, rate: int, lookahead_ms: float,
                 model: str, models: list[dict] | None = None) -> tuple[bytes, bytes]:
    """(``face.json``, ``face.bin``) of an AAM: the description with the blob's layout, and the blob."""
    d = aam.drawing_model()
    names = list(landmark_names) if landmark_names and len(landmark_names) == aam.n_landmarks_ else \
        [f"landmark_{i:02d}" for i in range(aam.n_landmarks_)]
    basis = d["box_basis"]
    scale = np.maximum(np.abs(basis).reshape(len(basis), -1).max(1), 1e-12) / 127  # (n_params,)
    quantised = np.clip(np.round(basis / scale[:, None, None, None]) + 128, 0, 255).astype(np.uint8)
    box_mean = np.clip(np.round(d["box_mean"]), 0, 255).astype(np.uint8)
    parts, layout, offset = [], {}, 0
    for name, a in (("background", d["background"]), ("box_mean", box_mean), ("box_basis", quantised)):
        a = np.ascontiguousarray(a, np.uint8)
        layout[name] = {"offset": offset, "shape": list(a.shape)}
        parts.append(a.tobytes())
        offset += a.nbytes
    h, w = aam.frame_size
    x0, y0, x1, y1 = (int(v) for v in d["box"])
    doc = {
        "format": 1, "model": model, "aam_hash": aam.hash, "fps": fps, "rate": rate,
        "lookahead_ms": round(lookahead_ms, 1), "n_params": aam.n_params, "canvas": [w, h],
        "models": models or [{"name": model, "lookahead_ms": round(lookahead_ms, 1)}],
        "box": [x0, y0, x1 - x0, y1 - y0], "basis_scale": scale.astype(np.float64).tolist(),
        "mesh_ref": np.round(d["mesh_ref"].astype(np.float64), 4).tolist(),
        "mesh_mean": np.round(d["mesh_mean"].astype(np.float64), 4).tolist(),
        "mesh_basis": d["mesh_basis"].reshape(aam.n_params, -1).astype(np.float64).tolist(),
        "triangles": d["triangles"].astype(int).tolist(), "n_landmarks": int(aam.n_landmarks_),
        "landmark_names": names, "mouth": mouth_points(names), "blob": layout,
    }
    return json.dumps(doc).encode(), b"".join(parts)
