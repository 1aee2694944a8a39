"""The fault runs' timing rule (hb_experiments.fault_run.time_to_safe), and the target's OutputWatch it reads."""

from __future__ import annotations

import numpy as np
from hb_experiments.fault_run import time_to_safe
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
