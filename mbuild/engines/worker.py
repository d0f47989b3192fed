"""A second process for the build's longest engine check (the muscle paths in OpenSim and MuJoCo,
which needs only the model and the exported files), so that the machine's second core runs it while
the rest of the validation goes on. The worker runs the same function on a pickled snapshot of the
model, so its answer is the one the build process would have computed; an error it raises reaches the
build as the same exception. MBUILD_JOBS=1 runs everything in the build process instead.

The worker is `python -m mbuild.engines.worker`, fed jobs through a pipe (not multiprocessing, whose
spawned children re-import the caller's __main__: a script calling build() unguarded would build
again in there)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
import traceback
from pathlib import Path

from mbuild.core.errors import MbuildError
from mbuild.engines.opensim import quiet_opensim


def jobs() -> int:
    raw = os.environ.get("MBUILD_JOBS", "2")
    try:
        n = int(raw)
    except ValueError:
        raise MbuildError(f"MBUILD_JOBS must be a whole number of processes, got {raw!r}") from None
    if n < 1:
        raise MbuildError(f"MBUILD_JOBS must be at least 1, got {n}")
    return n


def _call(fn, snapshot: bytes, args: tuple):
    return fn(pickle.loads(snapshot), *args)


class Pending:
    """A job's answer: result() returns it or raises the job's exception."""

    def __init__(self, owner: Background | None, index: int, outcome: tuple | None = None):
        self._owner, self._index, self._outcome = owner, index, outcome

    def result(self):
        if self._outcome is None:
            self._outcome = self._owner._outcome(self._index)
        ok, value = self._outcome
        if not ok:
            raise value
        return value


class Background:
    """`submit(fn, model, *args)` runs fn(model, *args) in the worker (or at once, in-process)."""

    def __init__(self) -> None:
        self._proc = None
        self._sent = self._got = 0
        self._received: dict[int, tuple] = {}
        self._senders: list[threading.Thread] = []
        if jobs() > 1:
            jobs_r, jobs_w = os.pipe()
            answers_r, answers_w = os.pipe()
            env = {**os.environ, "PYTHONPATH": os.pathsep.join(
                [str(Path(__file__).resolve().parents[2])] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
            self._proc = subprocess.Popen([sys.executable, "-m", "mbuild.engines.worker", str(jobs_r), str(answers_w)],
                                          pass_fds=(jobs_r, answers_w), env=env, stdin=subprocess.DEVNULL,
                                          stdout=subprocess.DEVNULL)
            os.close(jobs_r)
            os.close(answers_w)
            self._jobs = os.fdopen(jobs_w, "wb")
            self._answers = os.fdopen(answers_r, "rb")

    def submit(self, fn, model, *args) -> Pending:
        # the model is pickled here and now, so later changes to it cannot reach the worker
        snapshot = pickle.dumps(model)
        if self._proc is None:
            try:
                return Pending(None, 0, (True, _call(fn, snapshot, args)))
            except Exception as e:  # noqa: BLE001 - raised by result(), as the worker's would be
                return Pending(None, 0, (False, e))
        if self._jobs.closed:
            raise RuntimeError("Background.submit after finish()")
        payload = pickle.dumps((fn, snapshot, args))
        index = self._sent
        self._sent += 1
        # written from a thread: the pipe holds 64 kB and the worker may still be importing
        t = threading.Thread(target=self._send, args=(payload, list(self._senders)), daemon=True)
        self._senders.append(t)
        t.start()
        return Pending(self, index)

    def _send(self, payload: bytes, before: list[threading.Thread]) -> None:
        for t in before:  # jobs reach the worker in the order submitted
            t.join()
        try:
            self._jobs.write(payload)
            self._jobs.flush()
        except (BrokenPipeError, ValueError):
            pass  # the worker died: _outcome reports it

    def _outcome(self, index: int) -> tuple:
        while index not in self._received:
            try:
                self._received[self._got] = pickle.load(self._answers)
                self._got += 1
            except (EOFError, pickle.UnpicklingError):
                code = self._proc.wait()
                raise RuntimeError(f"the build's worker process ended unexpectedly (exit code {code})") from None
        return self._received.pop(index)

    def finish(self) -> None:
        """No more jobs: the worker ends at the end of its input, meanwhile (answers stay readable)."""
        if self._proc is not None and not self._jobs.closed:
            for t in self._senders:
                t.join()
            self._jobs.close()

    def close(self) -> None:
        if self._proc is not None:
            self.finish()
            self._proc.wait()
            self._answers.close()
            self._proc = None

    def __enter__(self) -> Background:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve(jobs_fd: int, answers_fd: int) -> None:
    with os.fdopen(jobs_fd, "rb") as jobs_in, os.fdopen(answers_fd, "wb") as answers:
        # import the engines while the build process is still exporting (this takes a second or two);
        # the job's own module (a check above this floor) is imported by unpickling its function
        quiet_opensim()
        import mujoco  # noqa: F401

        while True:
            try:
                fn, snapshot, args = pickle.load(jobs_in)
            except EOFError:
                return
            try:
                outcome = (True, _call(fn, snapshot, args))
            except Exception as e:  # noqa: BLE001 - every error goes back to the build process
                if not isinstance(e, MbuildError):
                    e.add_note("in the build's worker process:\n" + traceback.format_exc())
                outcome = (False, e)
            try:
                data = pickle.dumps(outcome)
            except Exception as e:  # noqa: BLE001 - an exception that cannot be pickled
                data = pickle.dumps((False, RuntimeError(f"in the build's worker process: {e!r}")))
            answers.write(data)
            answers.flush()


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]))
