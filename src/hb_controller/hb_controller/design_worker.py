"""A redesign computed in a worker process, off the loop's interpreter (no ROS import).

In a composed rig process the loop runs in the hardware plant's I/O thread. A new design computed beside it
(Riccati and Kalman solves in LAPACK, which keep the interpreter lock) made that thread wait: stage 6 of the
commissioning skipped up to 11 samples around the switch, with the interpreter handed over every 0.1 ms
(docs/commissioning.md, "Stage 6"). The worker is a separate interpreter at normal priority and nice 10
(``python -m hb_controller.design_worker``); the caller waits for its answer on a pipe, holding no lock the
loop needs. Requests and answers are pickles on the worker's stdin and stdout: a function (by reference) and
its argument in, its result out. The worker is a plain subprocess, not ``multiprocessing``: that would import
the node's main script again in the worker, which a script without a ``__main__`` guard does not survive.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import subprocess
import sys
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, BinaryIO, Callable, Iterator, Mapping

from hb_model.errors import ParameterError

if TYPE_CHECKING:
    from hb_controller.config import ControllerDesign

__all__ = ["DESIGN_TIMEOUT", "STARTUP_TIMEOUT", "WORKER_NICENESS", "DesignWorker", "designed_or_refusal",
           "normal_priority"]

STARTUP_TIMEOUT = 120.0
"""s a worker may take to start and import the design tools (1 to 3 s here, longer on a loaded host)"""
DESIGN_TIMEOUT = 20.0
"""s a started worker may take for one design (10 to 50 ms here); longer, and the request is refused: the
node's executor waits meanwhile"""
READY = b"R"
"""what the worker writes once its imports are done"""
WORKER_NICENESS = 10
"""the worker's niceness: below the node's other work (the design may take the time it needs)"""


def designed_or_refusal(parameters: Mapping[str, Any]) -> tuple[ControllerDesign | None, str | None]:
    """The design ``parameters`` ask for, or (None, the reason it was refused): what the worker returns
    (a ParameterError names its parameter in its message; the message crosses the pipe, the object need not)."""
    from hb_controller.config import design_from_parameters    # in the worker: imported before any request
    try:
        return design_from_parameters(parameters), None
    except ParameterError as err:
        return None, str(err)


@contextmanager
def normal_priority() -> Iterator[None]:
    """Within: the calling thread at SCHED_OTHER (a process it starts inherits its scheduling: under
    ``chrt -f 50`` the worker would otherwise compete with the loop at the loop's own priority)."""
    if not hasattr(os, "sched_getscheduler"):
        yield
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    if policy == os.SCHED_OTHER:
        yield
        return
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


class DesignWorker:
    """Designs in one worker process, kept for every request: started by ``start`` (the node does so when it
    starts, long before a redesign: starting an interpreter and importing the design tools at a switch cost
    the loop 7 to 10 samples in a row, and once tripped it) or else at the first request.

    ``design``: the design function (``designed_or_refusal``; a test may give another module-level one).
    """

    def __init__(self, design: Callable[[Mapping[str, Any]], tuple[Any, str | None]] = designed_or_refusal,
                 timeout: float = DESIGN_TIMEOUT, startup_timeout: float = STARTUP_TIMEOUT) -> None:
        self._design = design
        self._timeout = timeout
        self._startup_timeout = startup_timeout
        self._process: subprocess.Popen[bytes] | None = None
        self._ready = False
        self.started = 0
        """worker processes started so far (one unless a worker died or hung)"""

    @property
    def pids(self) -> list[int]:
        """the running worker's process id (none before the first request and after ``close``)"""
        return [self._process.pid] if self._process is not None and self._process.poll() is None else []

    def start(self) -> None:
        """Start the worker, which imports the design tools, without waiting for it (nothing if running)."""
        if self._process is not None and self._process.poll() is None:
            return
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}   # this process's imports
        with normal_priority():
            # a process group of its own: a Ctrl-C in the node's terminal is the node's to handle, and the
            # worker ends when the node closes its pipe
            self._process = subprocess.Popen([sys.executable, "-m", "hb_controller.design_worker"],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, process_group=0)
        self._ready = False
        self.started += 1

    def design(self, parameters: Mapping[str, Any]) -> tuple[Any, str | None]:
        """(design, None) or (None, the reason it was refused); a worker that died, failed or took longer than
        its timeout (STARTUP_TIMEOUT to be ready, then DESIGN_TIMEOUT) is a refusal too, and the next request
        starts a new one. Never raises."""
        try:
            self.start()
            process = self._process
            assert process is not None and process.stdin is not None and process.stdout is not None
            if not self._ready:
                if not self._answered(process, self._startup_timeout):
                    return self._refused(f"the design's worker process was not ready within "
                                         f"{self._startup_timeout:g} s")
                self._ready = process.stdout.read(len(READY)) == READY
                if not self._ready:
                    return self._refused(f"the design's worker process ended as it started "
                                         f"(status {process.poll()})")
            pickle.dump((self._design, dict(parameters)), process.stdin)
            process.stdin.flush()
            if not self._answered(process, self._timeout):
                return self._refused(f"the design took longer than {self._timeout:g} s in its worker process")
            return pickle.load(process.stdout)
        except Exception as err:        # a dead worker (EOF, broken pipe), an answer that does not unpickle
            return self._refused(f"the design's worker process failed before it answered ({err!r})")

    @staticmethod
    def _answered(process: subprocess.Popen[bytes], timeout: float) -> bool:
        # one answer per request: the buffered reader holds nothing unread when a request goes out
        ready, _, _ = select.select([process.stdout], [], [], timeout)
        return bool(ready)

    def _refused(self, reason: str) -> tuple[None, str]:
        """the worker stopped (the next request starts another) and (None, ``reason``)"""
        code = self._process.poll() if self._process is not None else None
        self.close(grace=0.0)
        return None, reason + ("" if code is None else f" (its status {code})")

    def close(self, grace: float = 2.0) -> None:
        """Stop the worker: its stdin closed (it ends), ``grace`` s, then killed (a design under way is
        abandoned, and no process is left behind)."""
        process, self._process = self._process, None
        if process is None:
            return
        for pipe in (process.stdin, process.stdout):
            if pipe is not None:
                pipe.close()
        try:
            process.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5.0)


def _serve(requests: BinaryIO, answers: BinaryIO) -> None:
    """The worker's loop: READY, then each request (function, argument) answered with the function's result
    (or, should it raise, (None, the error)), until the node closes the pipe (or ends)."""
    answers.write(READY)
    answers.flush()
    while True:
        try:
            design, parameters = pickle.load(requests)
        except EOFError:
            return
        try:
            answer = design(parameters)
        except Exception as err:        # answered, not died: a restart at a switch would cost the loop
            answer = (None, f"the design failed in its worker process: {err!r}")
        pickle.dump(answer, answers)
        answers.flush()


def _worker_main() -> None:
    """``python -m hb_controller.design_worker``: below the node's work, deaf to SIGINT (it ends when the node
    closes its pipe, or ends), quiet when the node has gone."""
    os.nice(WORKER_NICENESS)        # before the design tools' imports, which are most of its start-up
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the answers on a copy of stdout; stdout itself to stderr, so that a library's print cannot corrupt them
    answer_pipe = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    try:
        import hb_controller.config  # noqa: F401  the design tools, imported once, before the first request
        _serve(sys.stdin.buffer, answer_pipe)
    except (BrokenPipeError, EOFError):     # the node ended (a bad parameter of another node, a kill) first
        pass
    os._exit(0)     # no flush of a pipe the node has closed at the interpreter's exit


if __name__ == "__main__":
    _worker_main()
