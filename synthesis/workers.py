"""One function over many jobs in worker processes: the long builds' (corpus build and import, features,
bundle) one way of running in parallel.

Workers are spawned, never forked: the parent may have run torch's, OpenCV's or BLAS's thread pools, and
a forked child inherits them locked. Each worker is one thread of BLAS and OpenMP: they read their
thread counts from the environment when numpy or torch is first imported, which in a spawned worker is
before any initializer runs, so the pool is started with them in its environment (a worker a core, each
with a thread pool as wide as the machine, spin against each other: the any-voice inputs took 1.6 times
as long with two workers as with one). One worker (or one job) runs in this process, with no pool to
start.
A job that raises raises here; a worker that dies (killed for memory, a crash in a library, an
initializer that fails) raises ``BrokenProcessPool`` here instead of leaving the build waiting forever.
On any exception in the caller's loop, Ctrl-C included, the workers are terminated at once, so that a
rerun can resume; :func:`stop_on_sigterm` makes ``kill`` a Ctrl-C.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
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
    pool = ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=initializer, initargs=initargs)

    def finished() -> Iterator:
        with _one_thread_each():  # the workers start on the first submits
            pending = {pool.submit(fn, job) for job in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()  # a job's exception, or BrokenProcessPool for a dead worker

    try:
        yield finished()
    except BaseException:
        _terminate(pool)
        raise
    pool.shutdown()


THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _one_thread_each() -> Iterator[None]:
    """This process's environment, which spawned workers inherit, with one BLAS and OpenMP thread; as it
    was again afterwards."""
    saved = {k: os.environ.get(k) for k in THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop the workers now: queued jobs dropped, running ones killed. (The executor has no terminate()
    before Python 3.14, and its shutdown forgets its processes and its manager thread, so both are taken
    first; the thread is joined last, as it finishes off a pool that a dead worker broke.)"""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(10)
    if manager is not None:
        manager.join(30)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def stop_on_sigterm() -> None:
    """Make SIGTERM (``kill``, a batch system's time limit) stop the command as Ctrl-C does: the workers
    are terminated, nothing half-written is kept, and a rerun resumes."""
    signal.signal(signal.SIGTERM, _interrupt)
