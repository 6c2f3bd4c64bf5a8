"""One function over many jobs in worker processes: the long builds' (corpus build and import, features,
bundle) one way of running in parallel.

Workers are spawned, never forked: the parent may have run torch's, OpenCV's or BLAS's thread pools, and
a forked child inherits them locked. One worker (or one job) runs in this process, with no pool to start.
On any exception in the caller's loop, Ctrl-C included, the workers are terminated at once, so that a
rerun can resume; :func:`stop_on_sigterm` makes ``kill`` a Ctrl-C.
"""
from __future__ import annotations

import multiprocessing
import signal
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator


@contextmanager
def worker_results(fn: Callable, jobs: Iterable, *, workers: int, initializer: Callable | None = None,
                   initargs: tuple = ()) -> Iterator[Iterator]:
    """``with worker_results(fn, jobs, workers=W) as results:`` iterates ``fn(job)`` for every job, in the
    order they finish; ``initializer(*initargs)`` runs once in each worker first (``fn`` and the
    initializer must be importable module-level functions)."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        if initializer is not None:
            initializer(*initargs)
        yield map(fn, jobs)
        return
    pool = multiprocessing.get_context("spawn").Pool(min(workers, len(jobs)), initializer, initargs)
    try:
        yield pool.imap_unordered(fn, jobs)
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def stop_on_sigterm() -> None:
    """Make SIGTERM (``kill``, a batch system's time limit) stop the command as Ctrl-C does: the workers
    are terminated, nothing half-written is kept, and a rerun resumes."""
    signal.signal(signal.SIGTERM, _interrupt)
