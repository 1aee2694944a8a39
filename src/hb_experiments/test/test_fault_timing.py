"""The fault runs' timing rule (hb_experiments.fault_run.time_to_safe), and the target's OutputWatch it reads."""

from __future__ import annotations

import numpy as np
import pytest
from hb_experiments.fault_run import host_runs_around, time_to_safe
from hb_experiments.graph_run import RunFailed
from hb_plant.rig_emulator import OutputWatch

MS = 1_000_000


def test_safe_for_good_is_the_episode_in_progress_at_the_resume():
    # host until 10 ms after the fault (at 0), safe 10..12, host again 12..30 (commands still in flight), safe from 30
    changes = [(-5 * MS, False), (10 * MS, True), (12 * MS, False), (30 * MS, True), (300 * MS, False)]
    assert time_to_safe(changes, 0, 200 * MS) == (0.030, 2)


def test_already_safe_at_the_fault_counts_zero_and_not_safe_at_the_resume_is_none():
    assert time_to_safe([(-5 * MS, True)], 0, 100 * MS) == (0.0, 0)
    assert time_to_safe([(-5 * MS, True), (50 * MS, False)], 0, 100 * MS) == (None, 0)
    assert time_to_safe([], 0, 100 * MS) == (None, 0)


def test_output_watch_records_changes_and_the_hand_over_step():
    safe = np.full(4, 3.0)
    watch = OutputWatch()
    # the host's commands (armed) against the target's own safe voltages; a host command equal to the
    # safe voltage (a loop at rest) is still the host's
    cycles = [(safe, False), (safe + 0.1, True), (safe + 0.3, True), (safe, False), (safe, False),
              (safe + 0.05, True), (safe, True)]
    for k, (v, armed) in enumerate(cycles):
        watch.applied(v, armed, k * MS)
    assert list(watch.transitions) == [(0, True), (MS, False), (3 * MS, True), (5 * MS, False)]
    assert watch.safe_episodes == 2 and watch.safe_since_ns == 3 * MS and watch.host_since_ns == 5 * MS
    # the host's run before the last safe episode stepped by 0.2 V at most (the step into safe voltages is
    # not the host's); the last hand-over by 0.05 V
    assert np.isclose(watch.host_step, 0.2) and np.isclose(watch.handover_step, 0.05)
    # each host run keeps its own figures: a later flapping loop does not overwrite the first hand-over
    assert [r[0] for r in watch.host_runs] == [MS, 5 * MS]
    assert np.allclose([r[1:] for r in watch.host_runs], [[0.3, 0.2], [0.05, 0.05]])
    for k, v in enumerate([safe, safe + 2.0], start=len(cycles)):      # a big step, then safe, then back
        watch.applied(v, k == len(cycles) + 1, k * MS)
    resumed, running = host_runs_around(list(watch.host_runs), fault_ns=2 * MS, resume_ns=4 * MS)
    assert resumed[0] == 5 * MS and np.isclose(resumed[1], 0.05)        # the first after the resume
    assert running is not None and np.isclose(running[2], 0.2)           # the run the fault ended
    assert np.isclose(list(watch.host_runs)[-1][1], 2.0)
    with pytest.raises(RunFailed):
        host_runs_around(list(watch.host_runs), fault_ns=2 * MS, resume_ns=100 * MS)
