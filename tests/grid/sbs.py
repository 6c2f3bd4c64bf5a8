"""docs/grid-side-by-side.png: four frames of evaluate's side_by_side.mp4 (GT | SW-DNN | HMMI | ...), cropped
to the faces. Usage: python tests/grid/sbs.py EVAL_DIR OUT.png"""
import sys
sys.path.insert(0, ".")
import cv2
import numpy as np
from synthesis.media import read_video_frames
v = read_video_frames(f"{sys.argv[1]}/side_by_side.mp4")
ks = np.linspace(15, len(v) - 15, 4).round().astype(int)
w = 360
rows = []
for k in ks:
    panels = [v[k][:, i * w:(i + 1) * w][0:272, 0:330] for i in range(v.shape[2] // w)]
    row = np.concatenate(panels, 1).copy()
    cv2.putText(row, f"{k / 25:.2f} s", (row.shape[1] - 70, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    rows.append(row)
cv2.imwrite(sys.argv[2], cv2.cvtColor(np.concatenate(rows, 0), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
print(ks)
