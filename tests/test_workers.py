"""synthesis.workers: every job's result once, the initializer in each worker, one worker in this process;
an interrupted loop, a job that raises and a worker that dies leave no worker running and no build
waiting forever."""
from __future__ import annotations

import multiprocessing
import os
import time

import pytest

from synthesis.workers import worker_results

_STATE: dict = {}


def _init(tag: str) -> None:
    _STATE["tag"] = tag


def _square(x: int) -> tuple[int, str, int]:
    return x * x, _STATE["tag"], os.getpid()


def _blas_threads(x: int) -> list[int]:
    import numpy as np  # noqa: F401  (its BLAS, loaded here as in a build's worker)
    from threadpoolctl import threadpool_info

    return [pool["num_threads"] for pool in threadpool_info()]


def _slow(x: int) -> int:
    time.sleep(0.2)
    return x


def _fails_on_3(x: int) -> int:
    if x == 3:
        raise ValueError(f"job {x}: bad input")
    time.sleep(0.05)
    return x


def _dies_on_3(x: int) -> int:
    if x == 3:
        os._exit(9)  # as a worker killed for memory
    return x


def _broken_init() -> None:
    raise RuntimeError("no model here")


def test_two_workers_return_every_result_once_each_initialised():
    with worker_results(_square, range(12), workers=2, initializer=_init, initargs=("ready",)) as results:
        got = list(results)
    assert sorted(r[0] for r in got) == [x * x for x in range(12)]
    assert {r[1] for r in got} == {"ready"}
    assert os.getpid() not in {r[2] for r in got}  # in spawned workers, not here
    assert not multiprocessing.active_children()


def test_each_worker_runs_one_blas_thread_and_this_process_keeps_its_settings(monkeypatch):
    # Two workers on two cores, each with a BLAS as wide as the machine, spin against each other.
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    with worker_results(_blas_threads, range(4), workers=2) as results:
        got = list(results)
    assert got and all(threads and set(threads) == {1} for threads in got)
    assert os.environ["OMP_NUM_THREADS"] == "2" and "OPENBLAS_NUM_THREADS" not in os.environ


def test_one_worker_runs_here_without_a_pool():
    with worker_results(_square, [3, 4], workers=1, initializer=_init, initargs=("here",)) as results:
        assert list(results) == [(9, "here", os.getpid()), (16, "here", os.getpid())]


def test_an_interrupted_loop_terminates_the_workers_at_once():
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with worker_results(_slow, range(200), workers=2) as results:
            for i, _ in enumerate(results):
                if i == 2:
                    raise KeyboardInterrupt
    assert time.monotonic() - t0 < 15  # 200 jobs of 0.2 s on two workers would take 20 s
    assert not multiprocessing.active_children()


def test_a_job_that_raises_raises_here_and_stops_the_workers():
    with pytest.raises(ValueError, match="job 3: bad input"):
        with worker_results(_fails_on_3, range(40), workers=2) as results:
            list(results)
    assert not multiprocessing.active_children()


@pytest.mark.parametrize("fn, initializer", [(_dies_on_3, None), (_square, _broken_init)])
def test_a_dead_worker_or_a_failing_initializer_raises_instead_of_hanging(fn, initializer):
    from concurrent.futures.process import BrokenProcessPool

    t0 = time.monotonic()
    with pytest.raises(BrokenProcessPool):
        with worker_results(fn, range(20), workers=2, initializer=initializer) as results:
            list(results)
    assert time.monotonic() - t0 < 30
    assert not multiprocessing.active_children()
