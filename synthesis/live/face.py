"""The AAM as the page draws it: one description (JSON) and one blob of images (bytes), sent once.

The page's WebGL (``static/face-gl.js``) makes the image of ``y`` in the reference box, ``box_mean + y @
box_basis``, and draws the mesh ``mesh_origin + y @ mesh_basis`` textured with it over each frame of the
rest loop (``loop.py``) at that frame's head pose: :meth:`synthesis.features.aam.AAM.render_many` on the
GPU of the viewer, so the server sends 47 numbers a frame instead of an image. The texture basis is
quantised to 8 bits per value with one scale per parameter (``value = (byte - 128) * scale``): 0.25 grey
levels RMS from the float basis on the demo talker's frames (1.3 at most), a quarter the bytes of float32.
The loop's frames travel as JPEG (quality :data:`JPEG_QUALITY`).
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


JPEG_QUALITY = 92
#: above this many pixels in the reference box, the page makes the image of the motion (``y @ box_basis``) at
#: half resolution and adds it to the full-resolution reference: a quarter of the work where software WebGL
#: (headless Chromium) pays for every pixel. The demo talker's 256 x 256 face has 51,000; GRID's 6,700.
MOTION_PIXELS = 20_000


def motion_basis(basis: np.ndarray, sub: int) -> np.ndarray:
    """(n, bh, bw, 3) -> (n, ceil(bh / sub), ceil(bw / sub), 3): the means of sub x sub blocks (edges repeated)."""
    if sub == 1:
        return basis
    n, bh, bw, _ = basis.shape
    padded = np.pad(basis, ((0, 0), (0, -bh % sub), (0, -bw % sub), (0, 0)), mode="edge")
    return padded.reshape(n, padded.shape[1] // sub, sub, padded.shape[2] // sub, sub, 3).mean((2, 4))


def face_payload(aam, loop, *, landmark_names: list[str] | None, fps: float, rate: int, lookahead_ms: float,
                 model: str, models: list[dict] | None = None) -> tuple[bytes, bytes]:
    """(``face.json``, ``face.bin``) of an AAM drawn over a :class:`synthesis.live.loop.RestLoop`: the
    description with the blob's layout, and the blob."""
    import cv2

    d = aam.drawing_model(loop.reference)
    names = list(landmark_names) if landmark_names and len(landmark_names) == aam.n_landmarks_ else \
        [f"landmark_{i:02d}" for i in range(aam.n_landmarks_)]
    sub = 2 if d["box_mean"].shape[0] * d["box_mean"].shape[1] > MOTION_PIXELS else 1
    basis = motion_basis(d["box_basis"], sub)
    scale = np.maximum(np.abs(basis).reshape(len(basis), -1).max(1), 1e-12) / 127  # (n_params,)
    quantised = np.clip(np.round(basis / scale[:, None, None, None]) + 128, 0, 255).astype(np.uint8)
    box_mean = np.clip(np.round(d["box_mean"]), 0, 255).astype(np.uint8)
    parts, layout, offset = [], {}, 0
    for name, a in (("box_mean", box_mean), ("box_basis", quantised)):
        a = np.ascontiguousarray(a, np.uint8)
        layout[name] = {"offset": offset, "shape": list(a.shape)}
        parts.append(a.tobytes())
        offset += a.nbytes
    layout["loop_frames"] = []
    for frame in loop.frames:
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise ValueError(f"a rest loop frame of {loop.describe()} could not be encoded as JPEG")
        layout["loop_frames"].append({"offset": offset, "length": len(jpeg)})
        parts.append(jpeg.tobytes())
        offset += len(jpeg)
    h, w = aam.frame_size
    x0, y0, x1, y1 = (int(v) for v in d["box"])
    rounded = lambda a: np.round(np.asarray(a, np.float64), 4).tolist()
    doc = {
        "format": 2, "model": model, "aam_hash": aam.hash, "fps": fps, "rate": rate,
        "lookahead_ms": round(lookahead_ms, 1), "n_params": aam.n_params, "canvas": [w, h],
        "models": models or [{"name": model, "lookahead_ms": round(lookahead_ms, 1)}],
        "box": [x0, y0, x1 - x0, y1 - y0], "basis_scale": scale.astype(np.float64).tolist(),
        "motion_sub": sub, "motion_size": [basis.shape[2], basis.shape[1]],
        "mesh_ref": rounded(d["mesh_ref"]), "mesh_origin": rounded(d["mesh_origin"]),
        "mesh_basis": d["mesh_basis"].reshape(aam.n_params, -1).astype(np.float64).tolist(),
        "triangles": d["triangles"].astype(int).tolist(), "n_landmarks": int(aam.n_landmarks_),
        "landmark_names": names, "mouth": mouth_points(names), "blob": layout,
        "loop": {"fps": float(loop.fps), "utt": loop.utt, "start": loop.start, "blinks": loop.blinks,
                 "about": loop.describe(), "poses": [rounded(aam.pose_of(lm)) for lm in loop.landmarks],
                 "eye_ratio": None if loop.eye_ratio is None else rounded(loop.eye_ratio), "open_eye": loop.open_eye},
    }
    return json.dumps(doc).encode(), b"".join(parts)
