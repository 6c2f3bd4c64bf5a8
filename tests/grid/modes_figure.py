"""docs/grid-aam-modes.png: the first AAM modes at -2 and +2 standard deviations, drawn over the canvas frame
(crop of the lower face). Usage: python tests/grid/modes_figure.py CORPUS OUT.png [MODES]"""
import sys
sys.path.insert(0, ".")
import cv2
import numpy as np
from synthesis.corpus import Corpus
from synthesis.features.aam import AAM
c = Corpus(sys.argv[1]); aam = AAM.load(c.aam_path)
modes = int(sys.argv[3]) if len(sys.argv) > 3 else 4
lm = aam.canvas_landmarks_
(x0, y0), (x1, y1) = lm.min(0), lm.max(0)
x0, y0, x1, y1 = int(x0 - 22), int(y0 - 25), int(x1 + 22), int(y1 + 15)
cols = []
for k in range(modes):
    imgs = []
    for s in (-2, 0, 2):
        y = np.zeros(aam.n_params, np.float32); y[k] = s * np.sqrt(aam.combined_variances_[k])
        im = np.ascontiguousarray(aam.render(y)[y0:y1, x0:x1])
        im = cv2.resize(im, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
        cv2.putText(im, f"mode {k + 1}: {s:+d} sd" if s else f"mode {k + 1}: mean", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(im, f"mode {k + 1}: {s:+d} sd" if s else f"mode {k + 1}: mean", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        imgs.append(im)
    cols.append(np.concatenate(imgs, 0))
cv2.imwrite(sys.argv[2], cv2.cvtColor(np.concatenate(cols, 1), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
