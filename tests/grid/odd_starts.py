"""Where GRID's own alignment is the odd one out at a sentence's start: the sound's level over the first
second, GRID's first word start (.align), the import's (words.lab: PocketSphinx, its start bounded by Silero VAD), and the mouth at each.
Usage: python tests/grid/odd_starts.py CORPUS ALIGN_DIR OUT.png UTT [UTT ...]"""
import sys
from pathlib import Path
sys.path.insert(0, ".")
import numpy as np
from synthesis.corpus import Corpus, read_lab
from synthesis.corpus.importer.transcripts import read_transcript
from synthesis.media import mono, read_video_frames

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

c, align, out, utts = Corpus(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], sys.argv[4:]
fig, axes = plt.subplots(len(utts), 4, figsize=(12, 2.3 * len(utts)), gridspec_kw={"width_ratios": [3, 1, 1, 1]},
                         squeeze=False)
for row, utt in zip(axes, utts):
    x, rate = c.audio(utt)
    x = mono(x)
    hop = rate // 100
    level = 10 * np.log10(np.array([np.mean(x[i:i + 2 * hop] ** 2) for i in range(0, len(x) - 2 * hop, hop)]) + 1e-12)
    grid_start = read_transcript(align / f"{utt}.align").times[0][0]
    ours = next(w.start for w in read_lab(c.path(utt, "words.lab")) if w.label not in ("sil", "sp"))
    t = np.arange(len(level)) / 100
    ax = row[0]
    ax.plot(t, level - np.percentile(level, 10), color="0.3", lw=1)
    ax.axvline(grid_start, color="tab:cyan", lw=2, label=f"GRID {grid_start:.2f} s")
    ax.axvline(ours, color="tab:green", lw=2, label=f"import {ours:.2f} s")
    ax.set_xlim(0, 1.2)
    ax.set_ylabel("dB over the floor")
    ax.set_title(f"{utt}: \"{c.text(utt)}\"", fontsize=9, loc="left")
    ax.legend(fontsize=8, loc="upper left")
    video, lm = read_video_frames(c.path(utt, "video.mp4")), c.landmarks(utt)
    (x0, y0), (x1, y1) = lm[:, :20].reshape(-1, 2).min(0), lm[:, :20].reshape(-1, 2).max(0)
    box = int(x0 - 12), int(y0 - 10), int(x1 + 12), int(y1 + 10)
    for ax, (label, s) in zip(row[1:], (("GRID's start", grid_start), ("the import's", ours),
                                        ("0.1 s later", ours + 0.1))):
        k = min(int(round(s * c.fps)), len(video) - 1)
        ax.imshow(video[k][box[1]:box[3], box[0]:box[2]])
        ax.set_title(f"{label}: frame {k}", fontsize=8)
        ax.set_xticks([]), ax.set_yticks([])
axes[-1][0].set_xlabel("time (s)")
fig.suptitle("GRID s1 (Cooke et al. 2006, CC BY 4.0): sentence starts where GRID's alignment and the sound disagree",
             fontsize=10)
fig.tight_layout()
fig.savefig(out, dpi=100)
print(out)
