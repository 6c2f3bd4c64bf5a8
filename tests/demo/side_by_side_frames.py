"""docs/side-by-side-frames.png: chosen frames of evaluate's side_by_side.mp4 (GT | SW-DNN | HMMI), one row
each under its caption. Usage: python tests/demo/side_by_side_frames.py EVAL_DIR OUT.png FRAME=CAPTION ...
(the docs' figure: 33="1.10 s, inside the first pause (sp)" 55="1.83 s, open vowel /aa/"
60="2.00 s, closure of /p/" 112="3.73 s, inside the second pause (sp)")"""
import sys

sys.path.insert(0, ".")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from synthesis.media import read_video_frames  # noqa: E402

video = read_video_frames(f"{sys.argv[1]}/side_by_side.mp4")
shown = [(int(k), caption) for k, caption in (a.split("=", 1) for a in sys.argv[3:])]
h, w = video.shape[1:3]
fig, axes = plt.subplots(len(shown), 1, figsize=(w / 110, len(shown) * (h / 110 + 0.3)), dpi=110, squeeze=False)
for ax, (k, caption) in zip(axes[:, 0], shown):
    ax.imshow(video[k])
    ax.set_title(f"frame {k}: {caption}", fontsize=8)
    ax.axis("off")
fig.tight_layout()
fig.savefig(sys.argv[2])
