"""Per AAM mode: share of its variance that lies between sentences (per-sentence means), and its correlation
with the inner-lip opening within sentences. Usage: python tests/grid/between.py CORPUS"""
import sys
sys.path.insert(0, ".")
import numpy as np
from synthesis.corpus import Corpus
c = Corpus(sys.argv[1])
names = c.meta["landmark_names"]
up = [names.index(f"inner_lip_upper_{i}") for i in range(3)]
lo = [names.index(f"inner_lip_lower_{i}") for i in range(3)]
V, M, O = [], [], []
for u in c.ids("train"):
    v, lm = c.visual(u), c.landmarks(u)
    n = min(len(v), len(lm))
    V.append(v[:n]); M.append(np.repeat(v[:n].mean(0, keepdims=True), n, 0))
    O.append(np.abs(lm[:n, lo[::-1], 1] - lm[:n, up, 1]).mean(1))
V, M, O = np.concatenate(V), np.concatenate(M), np.concatenate(O)
tot = V.var(0); between = M.var(0)
within = V - M
r = [np.corrcoef(within[:, k], O - O.mean())[0, 1] for k in range(V.shape[1])]
print("mode  variance_share  between-sentence share  r(within, lip opening)")
for k in range(10):
    print(f"{k + 1:4d}  {tot[k] / tot.sum():14.3f}  {between[k] / tot[k]:22.2f}  {r[k]:+.2f}")
print(f"all   between-sentence share of the total variance: {between.sum() / tot.sum():.2f}")
