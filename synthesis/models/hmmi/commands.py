"""The ``train hmmi`` command (``bench hmmi`` is :mod:`synthesis.bench.hmmi`)."""
from __future__ import annotations

import time
from pathlib import Path

from synthesis.corpus import Corpus
from synthesis.models.hmmi.config import HMMIConfig
from synthesis.models.hmmi.model import HMMIModel


def cmd_train(args) -> int:
    """``python -m synthesis train hmmi CORPUS --out MODEL``."""
    corpus = Corpus(args.corpus)
    config = HMMIConfig(n_mfcc=args.mfcc, deltas=args.deltas, n_states=args.states, n_mix=args.mixtures,
                        iterations=args.iterations, seed=args.seed)
    t0 = time.time()
    model = HMMIModel(config).fit(corpus)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    print(f"{args.out}: HMMI, {len(model.units_)} joint phone models ({config.n_states} states x <= "
          f"{config.n_mix} full-covariance mixtures over {len(model.mean_)} dims), trained on "
          f"{len(corpus.ids('train'))} sentences in {time.time() - t0:.0f} s")
    return 0
