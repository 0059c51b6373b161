"""Diagnosis simulations on worker processes (issue 19).

The diagnosis simulates one car set-up at a time through :func:`.residuals.evaluate`, which
caches every lap by its car overrides. Where the next simulations are known before any of
them runs - the screening probes of every car cause, the columns of a forward-difference
Jacobian, the +-sigma points of a profile - :func:`prefetch` runs the ones not yet cached on
a :class:`SimPool` at once and fills the cache; the serial code then finds them there. A lap
is deterministic and a worker re-uses its lap diagram bit for bit
(``tests/lap/test_warm_diagram.py``), so the diagnosis is the same with any number of
workers; only the wall time changes.

Workers are ``spawn``-ed processes (no fork of a process that holds Drake's threads), each
with one BLAS thread; each keeps its own track, road and lap-diagram caches for the
diagnosis.
"""
from __future__ import annotations

import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Mapping

from lmp2drake.core.errors import InputError

_TRACK = None
_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _init(track) -> None:
    global _TRACK
    _TRACK = track


def _lap(car: str, overrides: dict, duration_s: float):
    from lmp2drake.analysis.correlate import model_lap

    res = model_lap(car=car, track=_TRACK, overrides=overrides, duration_s=duration_s)
    return res.log, res.status, res.wall_s


WORKERS_ENV = "LMP2DRAKE_DIAGNOSE_WORKERS"


def default_workers() -> int:
    """``$LMP2DRAKE_DIAGNOSE_WORKERS`` when set (the test suite sets 1 under pytest-xdist,
    whose own workers already use the cores), else one worker per core the process may use,
    at most 4 (a screening batch is ~30 laps)."""
    env = os.environ.get(WORKERS_ENV, "").strip()
    if env:
        if not env.isdigit() or int(env) < 1:
            raise InputError(f"${WORKERS_ENV}: expected a whole number >= 1, found {env!r}")
        return int(env)
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:
        n = os.cpu_count() or 1
    return max(1, min(n, 4))


class SimPool:
    """``workers`` processes that simulate diagnosis laps of ``car`` on ``track``."""

    def __init__(self, workers: int, track):
        if workers < 1 or workers != int(workers):
            raise ValueError(f"SimPool: workers: expected an integer >= 1, found {workers!r}")
        self.workers = int(workers)
        self._track = track
        self._ex = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._ex is None:
            saved = {k: os.environ.get(k) for k in _ONE_THREAD}
            os.environ.update(_ONE_THREAD)     # inherited by the spawned workers only
            try:
                self._ex = ProcessPoolExecutor(self.workers,
                                               mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_init, initargs=(self._track,))
                # start them all now, while the environment holds one BLAS thread
                for f in [self._ex.submit(math.sqrt, 1.0) for _ in range(self.workers)]:
                    f.result()
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v
        return self._ex

    def laps(self, car: str, overrides: list[Mapping[str, float]], duration_s: float) -> list:
        """``(log, status, wall_s)`` of each set of overrides, in order; an exception in a
        worker comes back as that exception object in its place."""
        ex = self._executor()
        futs = [ex.submit(_lap, car, dict(ov), duration_s) for ov in overrides]
        out = []
        for f in futs:
            try:
                out.append(f.result())
            except Exception as exc:       # the serial path re-runs it and raises it there
                out.append(exc)
        return out

    def close(self) -> None:
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)
            self._ex = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
