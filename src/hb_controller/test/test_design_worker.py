"""The redesign's worker process: the same design as in the node's own process, its refusals with their
reason, at normal priority whatever the caller's, and a worker that hangs or dies refused and not left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from typing import Any, Mapping

import numpy as np
import pytest
from hb_controller.config import CONTROLLER_PARAMETERS, design_from_parameters
from hb_controller.design_worker import DesignWorker

DEFAULTS = {s.name: s.default for s in CONTROLLER_PARAMETERS}


def _scheduling(_: Mapping[str, Any]) -> tuple[tuple[int, int, int], None]:
    """in the worker: its pid, scheduling policy and niceness"""
    return (os.getpid(), os.sched_getscheduler(0), os.nice(0)), None


def _hang(_: Mapping[str, Any]) -> tuple[None, None]:
    time.sleep(3600.0)
    return None, None


def _die(_: Mapping[str, Any]) -> tuple[None, None]:
    os._exit(3)


def _raise(_: Mapping[str, Any]) -> tuple[None, None]:
    raise RuntimeError("a bug in a design function")


def _print(_: Mapping[str, Any]) -> tuple[str, None]:
    print("a library that prints")          # to the worker's stderr, not into its answers
    return "answered", None


def test_the_worker_designs_what_the_node_would_and_is_kept_for_the_next():
    worker = DesignWorker()
    try:
        designed, refusal = worker.design(DEFAULTS)
        assert refusal is None
        here = design_from_parameters(DEFAULTS)
        assert np.allclose(designed.gains.K_x, here.gains.K_x) and np.allclose(designed.gains.K_z, here.gains.K_z)
        other = {**DEFAULTS, "lqr_displacement_weight": 4.0 * DEFAULTS["lqr_displacement_weight"]}
        again, _ = worker.design(other)
        assert not np.allclose(again.gains.K_x, designed.gains.K_x)
        assert worker.started == 1 and len(worker.pids) == 1 and worker.pids[0] != os.getpid()
    finally:
        worker.close()
    assert worker.pids == []


def test_a_design_the_parameters_cannot_make_comes_back_as_its_reason():
    worker = DesignWorker()
    try:
        designed, refusal = worker.design({**DEFAULTS, "poles": [-84.0, -84.0, -84.0, 1.0]})
    finally:
        worker.close()
    assert designed is None and "poles" in refusal


@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="needs Linux scheduling policies")
def test_the_worker_runs_at_normal_priority_below_a_real_time_caller():
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except PermissionError:
        pytest.skip("SCHED_FIFO not permitted here")
    worker = DesignWorker(_scheduling)
    try:
        (pid, policy, niceness), _ = worker.design(DEFAULTS)
        caller = os.sched_getscheduler(0)
    finally:
        worker.close()
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    assert pid != os.getpid() and policy == os.SCHED_OTHER and niceness >= 10
    assert caller == os.SCHED_FIFO       # the caller's own priority restored after starting the worker


def test_a_worker_that_hangs_is_refused_after_the_timeout_and_killed():
    worker = DesignWorker(_hang, timeout=1.0)
    worker.start()
    (pid,) = worker.pids
    designed, refusal = worker.design(DEFAULTS)
    assert designed is None and "longer than 1 s" in refusal
    assert worker.pids == [] and worker.started == 1
    with pytest.raises(ProcessLookupError):         # killed and reaped: nothing left behind
        os.kill(pid, 0)


def test_a_script_without_a_main_guard_can_start_the_worker(tmp_path):
    """(multiprocessing's spawn would run such a script again in the worker, and fail)"""
    script = tmp_path / "my_controller.py"
    script.write_text("from hb_controller.config import CONTROLLER_PARAMETERS\n"
                      "from hb_controller.design_worker import DesignWorker\n"
                      "w = DesignWorker()\n"
                      "designed, refusal = w.design({s.name: s.default for s in CONTROLLER_PARAMETERS})\n"
                      "w.close()\n"
                      "print('designed' if designed is not None and refusal is None else refusal)\n")
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120.0)
    assert done.returncode == 0 and done.stdout.strip() == "designed", done.stderr


def test_what_a_design_prints_does_not_corrupt_its_answer():
    worker = DesignWorker(_print)
    try:
        assert worker.design(DEFAULTS) == ("answered", None) and worker.design(DEFAULTS) == ("answered", None)
    finally:
        worker.close()


@pytest.mark.parametrize("design, reason, workers", [
    (_raise, "a bug in a design function", 1),      # answered by the worker, which serves the next one too
    (_die, "failed before it answered", 2)])         # the worker gone: the next request starts another
def test_a_design_that_raises_or_a_worker_that_dies_is_a_refusal_with_its_reason(design, reason, workers):
    worker = DesignWorker(design)
    try:
        for _ in range(2):
            designed, refusal = worker.design(DEFAULTS)
            assert designed is None and reason in refusal
        assert worker.started == workers
    finally:
        worker.close()


def test_a_ctrl_c_does_not_end_the_worker_its_node_ends_it():
    """A Ctrl-C in a terminal reaches the node's process group, not the worker's own; and the worker ignores
    SIGINT: it lives on until its node closes it."""
    worker = DesignWorker()
    try:
        assert worker.design(DEFAULTS)[1] is None
        (pid,) = worker.pids
        assert os.getpgid(pid) == pid != os.getpgid(0)
        os.kill(pid, signal.SIGINT)
        designed, refusal = worker.design(DEFAULTS)
        assert refusal is None and designed is not None and worker.pids == [pid]
    finally:
        worker.close()
