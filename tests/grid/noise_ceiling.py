"""How high could r over the AAM's modes go if tracker jitter were all a perfect model missed? Per mode, over
the test sentences' speech frames: the white noise's variance from the second differences in time
(var(y_t - (y_{t-1} + y_{t+1}) / 2) = 1.5 sigma^2 for white noise, about 0 for smooth motion), its share of
the mode's within-sentence variance, and the correlation a perfect predictor of the rest would reach against
the noisy truth, sqrt(1 - share). Usage: python tests/grid/noise_ceiling.py CORPUS"""
import sys

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import Corpus  # noqa: E402
from synthesis.objective.evaluate import speech_frames  # noqa: E402

c = Corpus(sys.argv[1])
second, centred = [], []
for u in c.ids("test"):
    y = c.visual(u).astype(np.float64)
    sp = speech_frames(c.phones(u), len(y), c.fps)
    second.append(y[sp[1:-1]] - (y[sp[:-2]] + y[sp[2:]]) / 2)
    centred.append(y[sp] - y[sp].mean(0))
noise = (np.concatenate(second) ** 2).mean(0) / 1.5
var = (np.concatenate(centred) ** 2).mean(0)
ceiling = np.sqrt(np.clip(1 - noise / var, 0, 1))
print("mode  white-noise share  ceiling r")
for k in range(len(var)):
    print(f"{k + 1:4d}  {noise[k] / var[k]:17.2f}  {ceiling[k]:9.2f}")
print(f"mean ceiling r over the {len(var)} modes: {ceiling.mean():.2f} (range {ceiling.min():.2f}-{ceiling.max():.2f})")
