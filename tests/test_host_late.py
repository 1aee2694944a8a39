"""host_late: a real-time test is skipped only when its run says the gate refused or tripped on a late loop and
the host's steal was above the threshold; every other failure is left to the test's assertions."""

from __future__ import annotations

import pytest
from hb_plant.loop_health import LATE
from host_late import HOST_LATE_STEAL, skip_if_host_late


class StealOf:
    """A stand-in for HostWatch with a given steal share (the real one reads /proc/stat)."""

    def __init__(self, share: float) -> None:
        self.share = share

    def steal(self) -> float:
        return self.share


TRIPPED = ("commission: stage valves: the plant tripped or refused to arm (loop late: 26 of the last 50 samples "
           "...); safe voltages; the stage once more\n")
STOPPED_LATE = f"commission: FAILED at stage film: the plant tripped or refused to arm: arming refused: {LATE} ...\n"
STOPPED_OTHER = "commission: FAILED at stage valves: valve_2 gain factor 0.02, outside [0.7, 1.3]\n"


def test_a_run_stopped_by_the_gate_on_a_stolen_host_is_skipped_with_the_figures():
    with pytest.raises(pytest.skip.Exception, match=r"took 3\.0% of its CPU.*FAILED at stage film"):
        skip_if_host_late(TRIPPED + STOPPED_LATE, StealOf(0.03))


@pytest.mark.parametrize("output, steal", [
    (TRIPPED + STOPPED_LATE, HOST_LATE_STEAL / 2),      # the gate, on a host with little steal: a failure
    (TRIPPED + STOPPED_OTHER, 0.05),                     # a trip retried, then another failure: a failure
    (STOPPED_OTHER, 0.05),
])
def test_any_other_failure_is_left_to_the_test(output, steal):
    assert skip_if_host_late(output, StealOf(steal)) is None
