"""docs/grid-render-over-frames.png: a test sentence recorded; its GT drawn over its own frames; another
sentence's lower face over the same frames; the GT over the mean frame (the canvas before this change).
Usage: python tests/grid/render_figure.py CORPUS OUT.png"""
import sys
sys.path.insert(0, ".")
import cv2
import numpy as np
from synthesis.corpus import Corpus
from synthesis.features.aam import AAM
from synthesis.render import recorded_frames

c = Corpus(sys.argv[1])
aam = AAM.load(c.aam_path)
utt, other = c.ids("test")[:2]
video, lms, ref = recorded_frames(c, utt)
gt = c.visual(utt)
oth = c.visual(other)[np.minimum(np.arange(len(gt)), len(c.visual(other)) - 1)]
ks = np.linspace(8, len(gt) - 12, 4).round().astype(int)
rows = {"recorded": [video[k] for k in ks],
        "GT over the sentence's own frames": [f for k, f in enumerate(aam.render_many(gt, frames=video, landmarks=lms, reference=ref)) if k in ks],
        f"another sentence's lower face ({other}) over the same frames":
            [f for k, f in enumerate(aam.render_many(oth, frames=video, landmarks=lms, reference=ref)) if k in ks],
        "GT over the mean training frame at the mean pose (before)":
            [aam.render(gt[k], frame=aam.mean_frame_, landmarks=aam.mean_shape_[: aam.n_landmarks_]) for k in ks]}
lm = lms.reshape(-1, 2)
(x0, y0), (x1, y1) = lm.min(0), lm.max(0)
x0, y0, x1, y1 = int(max(x0 - 30, 0)), int(max(y0 - 0.9 * (y1 - y0), 0)), int(x1 + 30), int(y1 + 20)
grid = []
for label, imgs in rows.items():
    row = np.concatenate([cv2.resize(np.ascontiguousarray(i[y0:y1, x0:x1]), None, fx=1.5, fy=1.5,
                                     interpolation=cv2.INTER_CUBIC) for i in imgs], 1)
    bar = np.full((22, row.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    grid += [bar, row]
title = np.full((24, grid[0].shape[1], 3), 255, np.uint8)
cv2.putText(title, f"{c.name} {utt}: frames {', '.join(map(str, ks))}. GRID (Cooke et al. 2006), CC BY 4.0",
            (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
cv2.imwrite(sys.argv[2], cv2.cvtColor(np.concatenate([title] + grid, 0), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
print(sys.argv[2], utt, other)
