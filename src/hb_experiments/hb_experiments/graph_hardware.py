"""The hardware plant as the runner drives it: lifecycle transitions, arming through the loop-health gate, trips.

The functions spin the runner's executor through ``spin_until`` (``graph_monitor.Spin``) and read the nodes'
reports and use the clients of the runner's ``GraphMonitor``.
"""

from __future__ import annotations

import time
from typing import Any, Mapping, Sequence

from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

from hb_experiments.graph_monitor import GraphMonitor, Spin
from hb_experiments.graph_nodes import APPLIED_LISTENERS
from hb_experiments.run_result import ArmingRefused, RunFailed
from hb_plant.loop_health import LATE, NO_TOLERANCE, NOT_YET

__all__ = ["ARM_PATIENCE", "TRANSITION_GOALS", "arm_hardware_plant", "hardware_fault", "lifecycle_transition",
           "plant_fault", "transition_hardware_plant"]

ARM_PATIENCE = 30.0
"""s the runner waits for the hardware plant's loop-health gate to allow arming before it asks anyway. A virtual
machine's host takes its CPU away in bursts (``cpu_steal_share``) that can make the loop late for tens of
seconds; a 2 s history in time once within this wait arms (docs/realtime.md, "Known limits")."""

REFUSAL_REPORT_WAIT = 5.0
"""s the runner waits, after a refused activation, for the hardware plant's report giving the reason"""

TRANSITION_GOALS = {Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_INACTIVE,
                    Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
                    Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_INACTIVE,
                    Transition.TRANSITION_CLEANUP: State.PRIMARY_STATE_UNCONFIGURED}
"""The primary state each transition the runner asks for ends in."""


def transition_hardware_plant(spin_until: Spin, monitor: GraphMonitor, transition: int, what: str) -> None:
    """Ask /hardware_plant for a lifecycle transition (lifecycle_msgs/Transition id); RunFailed if refused
    (``lifecycle_transition``)."""
    if not lifecycle_transition(spin_until, monitor.lifecycle_client, monitor.lifecycle_state_client, transition,
                                what):
        raise RunFailed(f"{what}: transition refused; node status: {monitor.status.get('/hardware_plant')}")


def lifecycle_transition(spin_until: Spin, client: Any, state_client: Any, transition: int, what: str) -> bool:
    """Ask a lifecycle node (its ChangeState ``client``, GetState ``state_client``) for a transition; whether it
    was made.

    The answer is the ChangeState response or, should that response not arrive (on a loaded
    machine the node can change state and its reply never come: "failed to send response
    (timeout)" in its log), the node's own lifecycle state from GetState, asked once a second:
    the transition's goal state (``TRANSITION_GOALS``) counts as made.
    """
    spin_until(client.service_is_ready, f"{what}: waiting for the lifecycle service")
    future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
    goal = TRANSITION_GOALS.get(transition)
    asked: list[Any] = []
    last_ask = [time.monotonic()]

    def reached() -> bool:
        if future.done():
            return True
        if asked and asked[-1].done():
            if goal is not None and asked[-1].result().current_state.id == goal:
                return True
            asked.clear()
        if not asked and time.monotonic() - last_ask[0] > 1.0 and state_client.service_is_ready():
            last_ask[0] = time.monotonic()
            asked.append(state_client.call_async(GetState.Request()))
        return False
    spin_until(reached, what)
    return not future.done() or bool(future.result().success)


def arm_hardware_plant(spin_until: Spin, monitor: GraphMonitor, nodes: Sequence[tuple[str, str]]) -> None:
    """Activate the configured /hardware_plant once its link is up and its loop-health gate allows arming, then
    wait until it forwards commands and every node of ``nodes`` ((package, executable)) that holds safe commands
    until told (``APPLIED_LISTENERS``) reports its outputs applied: the loop is then closed.

    Raises:
        ArmingRefused: the loop-health gate refused the transition: the loop late (its figures in ``refusal``).
        RunFailed: the transition refused otherwise, the plant tripped, or the run's time up (``spin_until``).
    """
    spin_until(lambda: monitor.value("/hardware_plant", "link_up") == "True",
               "waiting for the hardware plant's link")
    # the loop-health gate judges the loop over its history: wait until it can, and then, as an operator
    # would, up to ARM_PATIENCE s for it to allow arming (a start-up stall leaves the history); a loop
    # still late then is refused, and the run fails with the gate's figures
    spin_until(lambda: not str(monitor.value("/hardware_plant", "arming_refusal")).startswith(
        (NOT_YET, NO_TOLERANCE, "None")), "waiting for the hardware plant's loop history")
    patience = time.monotonic() + ARM_PATIENCE
    spin_until(lambda: monitor.value("/hardware_plant", "arming_refusal") == "-"
               or time.monotonic() > patience, "waiting for the loop-health gate")
    try:
        transition_hardware_plant(spin_until, monitor, Transition.TRANSITION_ACTIVATE, "activating /hardware_plant")
    except RunFailed as err:
        # why: the node's next report says (the gate judges at the transition, which the last report may not show)
        deadline = time.monotonic() + REFUSAL_REPORT_WAIT
        spin_until(lambda: monitor.value("/hardware_plant", "activation_refused") not in (None, "-")
                   or time.monotonic() > deadline, "waiting for the hardware plant's reason to refuse")
        refusal = str(monitor.value("/hardware_plant", "activation_refused"))
        if refusal.startswith(LATE):
            raise ArmingRefused(f"{err}; activation refused: {refusal}", refusal) from err
        raise
    # until its first command after arming, the plant answers the target with safe
    # voltages itself: a load started then would meet an open loop
    plant = monitor.readiness(["/hardware_plant"])
    spin_until(lambda: plant.all_ready() or hardware_fault(monitor),
               "waiting for the hardware plant to forward commands (~/ready)")
    # and a controller or driver that has not yet heard so holds safe commands (a load started then
    # would meet bias voltages): the loop is closed once each says its outputs are applied
    listeners = [f"/{exe}" for _, exe in nodes if exe in APPLIED_LISTENERS]
    spin_until(lambda: all(monitor.value(n, "outputs_applied") == "True" for n in listeners)
               or hardware_fault(monitor),
               f"waiting for {', '.join(listeners)} to report outputs_applied (/rig/outputs_applied)")


def plant_fault(status: Mapping[str, str]) -> str | None:
    """The hardware plant's fault in its /diagnostics ``status`` (None: none reported)."""
    fault = status.get("fault")
    return None if fault in (None, "-") else fault


def hardware_fault(monitor: GraphMonitor) -> bool:
    """False, or RunFailed if the hardware plant reports a fault (it tripped: safe voltages, deactivated)."""
    fault = plant_fault(monitor.status.get("/hardware_plant", {}))
    if fault is not None:
        raise RunFailed(f"/hardware_plant tripped after activation: {fault}; node status: "
                        f"{monitor.status.get('/hardware_plant')}")
    return False
