"""Faults in real time: a rig node killed or frozen mid-run, over DDS, real processes.

The hardware path (free-running emulated target, hardware_plant, controller, valve driver, one
process each; the runner's recorder and monitor in this process) runs; ``hb_experiments.fault_run``
signals one node and measures on the target when the valves got safe voltages. Each case
asserts: safe within its bound (the configured timeouts plus the margin that module gives
and justifies), the other nodes said so on /diagnostics within a second, the host took the
valves back where the node came back (without a bump after a freeze), no stale command
reached the valves, nothing recorded before the fault lost, nothing non-finite published.
``bench/fault_bounds.py`` repeats them and prints min / median / max and the shaft's figures.

Normal priority here, and no shaft figure asserted: four Python node processes closing
1 kHz on a shared 2-core machine miss periods (docs/realtime.md; the recommended deployment
is composed under SCHED_FIFO, where one node cannot die alone), and under ``chrt -f 50`` four
busy real-time processes would starve everything else on two cores. What is asserted is the
safety path, which must hold whatever the timing.
"""

from __future__ import annotations

import pytest
from hb_experiments.fault_run import FAULT_CASES, SILENCE_REPORT_BOUND_S, run_fault

pytestmark = pytest.mark.graph     # starts node processes over DDS

HANDOVER_MARGIN_V = 0.05
"""V. Frozen controller, no bump: the largest voltage step between two cycles over the first 50 after the host
takes the valves back is at most the largest the running loop made before the fault, plus this. The
controller resumes from the state it froze in (it ran no cycle: nothing wound up) and the driver's filters
restart from the first new command, so the hand-over is the state feedback on a shaft that moved a
fraction of a micrometre: millivolts on a held shaft. A wound-up integrator steps by volts."""


HELD_BEFORE_M = 10e-6
"""m. The shaft held before the fault: peak eccentricity over the second before it at most the step
specification's peak (hb_analysis.robustness.StepSpec), at no load. Four Python processes at normal priority
on a loaded 2-core machine can lose the loop before any fault: the loop is then late throughout (the hardware
plant reports "loop late", docs/faults.md) and the shaft moves by tens of micrometres or more. The bump after
the hand-over would then measure that loop, not the hand-over, so past this bound the test reports an expected
failure (xfail) once the safety path above it has passed."""


@pytest.mark.parametrize("case", FAULT_CASES, ids=[c.name.replace(" ", "_") for c in FAULT_CASES])
def test_fault_in_real_time_gives_safe_valves_in_time_and_loses_nothing(tmp_path, case):
    r = run_fault(tmp_path, case)
    print(f"{case.name}: to safe {r.to_safe_s * 1e3:.1f} ms (bound {case.bound_s * 1e3:.0f} ms), reported "
          f"{r.reported}, resumed {r.resumed_s} (deaf restarts {r.deaf_restarts}), "
          f"hand-over step {r.handover_step_v} V (running {r.running_step_v} V), "
          f"eccentricity before / after "
          f"/ final {r.peak_before_m * 1e6:.3f} / {r.peak_after_m * 1e6:.3f} / {r.final_eccentricity_m * 1e6:.3f} um, "
          f"bag {r.in_bag}")
    assert 0.0 <= r.to_safe_s <= case.bound_s, (r.to_safe_s, case.why_bound)
    for node, _ in case.observers:
        assert node in r.reported and r.reported[node][0] <= SILENCE_REPORT_BOUND_S, r.reported
    assert r.non_finite == 0
    assert all(r.in_bag[t] >= r.recorded_before.get(t, 0) for t in r.in_bag), (r.recorded_before, r.in_bag)
    if case.restart or case.freeze_s:
        assert r.resumed_s is not None      # the host has the valves again
    if case.freeze_s:
        # no burst of stale commands on resume: not one armed command answering a sample older than the
        # target's timeout even reached it (the target would apply such a one as safe, and count it). Not
        # asserted for the restarts: a node starting takes a core for seconds, so a command the hardware
        # plant passed (its timeout is 50 ms) can reach the target older than the target's 20 ms.
        assert r.stale_answers_after == 0
        assert r.handover_step_v is not None and r.running_step_v is not None
        if r.peak_before_m > HELD_BEFORE_M:
            # everything above (the safety path) held; the bump needs a loop that held the shaft to compare with
            pytest.xfail(f"the four-process loop did not hold the shaft before the fault (peak "
                         f"{r.peak_before_m * 1e6:.1f} um in the second before it): no hand-over to judge")
        assert r.handover_step_v <= r.running_step_v + HANDOVER_MARGIN_V, (r.handover_step_v, r.running_step_v)
