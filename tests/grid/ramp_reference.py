"""Would a sentence reference that runs in time, from the leading rest's mean to the trailing rest's, take out
motion no model can predict? Per mode, over the speech frames of the validation and test sentences: the mean
square of y (the still face's error against the fixed reference) and of y minus that ramp.
Usage: python tests/grid/ramp_reference.py CORPUS"""
import sys

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import Corpus, rest_frames  # noqa: E402
from synthesis.objective.evaluate import speech_frames  # noqa: E402

c = Corpus(sys.argv[1])
still, ramped, within, frames = 0.0, 0.0, 0.0, 0
for u in c.ids("test") + c.ids("val"):
    y, phones = c.visual(u), c.phones(u)
    t = np.arange(len(y)) / c.fps
    sp = speech_frames(phones, len(y), c.fps)
    rest = rest_frames(phones, len(y), c.fps)
    lead, trail = rest & (t < t[sp[0]]), rest & (t > t[sp[-1]])
    if not lead.any() or not trail.any() or len(sp) < 5:
        continue
    ta, tb = t[lead].mean(), t[trail].mean()
    w = np.clip((t[sp] - ta) / (tb - ta), 0, 1)[:, None]
    ramp = y[lead].mean(0) + (y[trail].mean(0) - y[lead].mean(0)) * w
    ys = y[sp]
    still = still + (ys ** 2).sum(0)
    ramped = ramped + ((ys - ramp) ** 2).sum(0)
    within = within + ((ys - ys.mean(0)) ** 2).sum(0)
    frames += len(sp)
print("mode  still-face error  ramp error  ratio  within-speech variance")
for k in list(range(8)) + [10, 20, 30, 40, len(still) - 1]:
    print(f"{k + 1:4d}  {still[k] / frames:16.1f}  {ramped[k] / frames:10.1f}  {ramped[k] / still[k]:5.2f}  "
          f"{within[k] / frames:22.1f}")
print(f" all  {still.sum() / frames:16.1f}  {ramped.sum() / frames:10.1f}  {ramped.sum() / still.sum():5.2f}")
print(f"modes 6-{len(still)}: ramp error / still-face error {ramped[5:].sum() / still[5:].sum():.2f}")
