"""Error per group of AAM modes over the test speech frames, from evaluate's prediction cache: all modes;
the modes whose variance lies mostly between sentences (session light, head turn) and the others; and the
error left when each sentence's mean error is removed (what the within-sentence motion gets wrong).
Usage: python tests/grid/modes.py CORPUS EVAL_DIR"""
import sys
from pathlib import Path
sys.path.insert(0, ".")
import numpy as np
from synthesis.corpus import Corpus
from synthesis.objective.evaluate import speech_frames, training_mean

c, ev = Corpus(sys.argv[1]), Path(sys.argv[2])
train = [c.visual(u) for u in c.ids("train")]
allv = np.concatenate(train)
between = np.concatenate([np.repeat(v.mean(0, keepdims=True), len(v), 0) for v in train]).var(0) / allv.var(0)
sess = between > 0.5  # modes mostly between sentences
names = c.meta["landmark_names"]
up = [names.index(f"inner_lip_upper_{i}") for i in range(3)]
lo = [names.index(f"inner_lip_lower_{i}") for i in range(3)][::-1]
opening = np.concatenate([np.abs(lm[:len(v), lo, 1] - lm[:len(v), up, 1]).mean(1) - 0
                          for v, lm in ((v, c.landmarks(u)) for v, u in zip(train, c.ids("train")))])
within = allv - np.concatenate([np.repeat(v.mean(0, keepdims=True), len(v), 0) for v in train])
r_open = np.array([np.corrcoef(within[: len(opening), k], opening)[0, 1] for k in range(allv.shape[1])])
LIP = int(np.argmax(np.abs(r_open)))
print(f"the lip-opening mode: {LIP + 1} (within-sentence r with the inner-lip opening {r_open[LIP]:+.2f}, "
      f"{100 * allv.var(0)[LIP] / allv.var(0).sum():.1f}% of the variance)")
print("modes mostly between sentences (> 50% of their variance):", (np.flatnonzero(sess) + 1).tolist())
print(f"share of the variance in them: {allv.var(0)[sess].sum() / allv.var(0).sum():.2f}")
mean = training_mean(c)
conds = {d.name: d for d in (ev / "predictions").iterdir() if d.is_dir()}
rows = {k: {"e": [], "ew": [], "r3": []} for k in list(conds) + ["training mean"]}
for utt in c.ids("test"):
    gt = c.visual(utt)
    idx = speech_frames(c.phones(utt), len(gt), c.fps)
    g = gt[idx]
    for k in rows:
        p = (np.load(conds[k] / f"{utt}.npy")[: len(gt)][idx] if k in conds else np.repeat(mean[None], len(idx), 0))
        e = p - g
        rows[k]["e"].append(e ** 2)
        rows[k]["ew"].append((e - e.mean(0)) ** 2)
        rows[k]["r3"].append(np.corrcoef(p[:, LIP], g[:, LIP])[0, 1] if p[:, LIP].std() > 0 else np.nan)
print(f"{'condition':16s} {'MSE all':>10s} {'between-sentence modes':>23s} {'other modes':>12s} "
      f"{'MSE, offsets removed':>21s} {'lip mode MSE':>12s} {'lip mode r':>10s}")
for k, d in rows.items():
    e, ew = np.concatenate(d["e"]).mean(0), np.concatenate(d["ew"]).mean(0)
    print(f"{k:16s} {e.mean():10.1f} {e[sess].mean():23.1f} {e[~sess].mean():12.1f} {ew.mean():21.1f} "
          f"{e[LIP]:12.1f} {np.nanmean(d['r3']):10.2f}")
