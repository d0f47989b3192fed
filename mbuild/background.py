"""A second process for the build's longest engine check (the muscle paths in OpenSim and MuJoCo,
which needs only the model and the exported files), so that the machine's second core runs it while
the rest of the validation goes on. The worker runs the same function on a pickled snapshot of the
model, so its answer is the one the build process would have computed; an error it raises reaches the
build as the same exception. MBUILD_JOBS=1 runs everything in the build process instead."""

from __future__ import annotations

import multiprocessing
import os
import pickle
from concurrent.futures import Future, ProcessPoolExecutor

from .errors import MbuildError


def jobs() -> int:
    raw = os.environ.get("MBUILD_JOBS", "2")
    try:
        n = int(raw)
    except ValueError:
        raise MbuildError(f"MBUILD_JOBS must be a whole number of processes, got {raw!r}") from None
    if n < 1:
        raise MbuildError(f"MBUILD_JOBS must be at least 1, got {n}")
    return n


def _warm_up() -> None:
    """Import the engines while the build process is still exporting (their import takes a second)."""
    from .validate import crosssim, muscles  # noqa: F401

    crosssim.quiet_opensim()
    import mujoco  # noqa: F401


def _call(fn, snapshot: bytes, args: tuple):
    return fn(pickle.loads(snapshot), *args)


class Background:
    """`submit(fn, model, *args)` runs fn(model, *args) in the worker (or at once, in-process)."""

    def __init__(self) -> None:
        self._pool = None
        if jobs() > 1:
            # spawn, not fork: the build process has engine libraries and their threads loaded
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
            self._pool.submit(_warm_up)

    def submit(self, fn, model, *args) -> Future:
        # the model is pickled here and now, so later changes to it cannot reach the worker
        snapshot = pickle.dumps(model)
        if self._pool is not None:
            return self._pool.submit(_call, fn, snapshot, args)
        done: Future = Future()
        try:
            done.set_result(_call(fn, snapshot, args))
        except Exception as e:  # noqa: BLE001 - raised by result(), as the worker's would be
            done.set_exception(e)
        return done

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> Background:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
