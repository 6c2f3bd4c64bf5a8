"""The longest speech phones of a corpus: how many last longer than a bound, which they are and where in the
sentence (the first speech phone, the last, or inside), with the 99th percentile and the longest.
Figure 5's long phones were the alignment's sentence-initial /p/s; this counts them.
Usage: python tests/grid/long_phones.py CORPUS [SPLIT] [--over SECONDS]"""
import argparse
import sys
from collections import Counter

sys.path.insert(0, ".")
import numpy as np  # noqa: E402

from synthesis.corpus import SILENCES, Corpus  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("corpus")
ap.add_argument("split", nargs="?", default=None, help="train, val or test (default: every utterance)")
ap.add_argument("--over", type=float, default=0.33, help="the bound in seconds (default 0.33, Figure 5's)")
args = ap.parse_args()
c = Corpus(args.corpus)
durations, long = [], []
for u in c.ids(args.split):
    speech = [p for p in c.phones(u) if p.label not in SILENCES]
    for i, p in enumerate(speech):
        durations.append(p.duration)
        if p.duration > args.over:
            where = "first" if i == 0 else "last" if i == len(speech) - 1 else "inside"
            long.append((u, p.label, where, p.duration))
d = np.array(durations)
print(f"{len(d)} speech phones in {args.split or 'all'} of {args.corpus}: p99 {np.percentile(d, 99) * 1000:.0f} ms, "
      f"longest {d.max() * 1000:.0f} ms")
print(f"{len(long)} longer than {args.over * 1000:.0f} ms")
print("  by phone:", ", ".join(f"/{k}/ {n}" for k, n in Counter(x[1] for x in long).most_common()))
print("  by place:", ", ".join(f"{k} {n}" for k, n in Counter(x[2] for x in long).most_common()))
for u, label, where, dur in sorted(long, key=lambda x: -x[3])[:10]:
    print(f"  {u} /{label}/ {where} {dur * 1000:.0f} ms")
