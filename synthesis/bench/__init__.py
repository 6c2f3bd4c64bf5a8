"""The benchmarks: one room above what they measure (``synthesis bench features|swdnn|hmmi|live``).

Each bench imports what it measures, never the other way round. Every figure is printed beside the rate
of a large matrix product timed just before it, so that figures from a shared, busy machine compare.
"""
from __future__ import annotations

import time


def timed(fn, *, repeat: int, sync=lambda: None) -> float:
    """Best-of-``repeat`` seconds of ``fn()`` after one warm-up call."""
    fn()
    sync()
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        sync()
        best = min(best, time.perf_counter() - t)
    return best


def matmul_flops(device: str = "cpu", *, n: int | None = None) -> float:
    """FLOP/s of a large float32 matrix product (``n`` x ``n``, 2048 on a CPU), best of 3: the machine's rate
    at this moment, which a benchmark prints beside its own figures so that they compare across loads."""
    import torch

    cuda = device.startswith("cuda")
    n = n or (8192 if cuda else 2048)
    a, b = torch.randn(n, n, device=device), torch.randn(n, n, device=device)
    return 2 * n ** 3 / timed(lambda: a @ b, repeat=3, sync=torch.cuda.synchronize if cuda else (lambda: None))
