"""The operator's actions the console serves, and what each asks of the rig's own services (no ROS).

Every action is a call of a rig node's own service: the plant's ``~/start``
(std_srvs/Trigger), the hardware plant's lifecycle transitions (lifecycle_msgs/ChangeState).
The console never drives the valves itself: the lifecycle decides whether a transition is
allowed, exactly as for ``ros2 lifecycle set``. The commissioning buttons start and stop the
commissioning command (``hb_console.commission_run``), which runs the rig's graphs itself.
"""

from __future__ import annotations

from dataclasses import dataclass

CONSOLE_NODE = "hb_console"

CONSOLE_SERVICES = {
    "start_run": f"/{CONSOLE_NODE}/start_run",
    "configure": f"/{CONSOLE_NODE}/hardware_plant/configure",
    "activate": f"/{CONSOLE_NODE}/hardware_plant/activate",
    "deactivate": f"/{CONSOLE_NODE}/hardware_plant/deactivate",
    "stop": f"/{CONSOLE_NODE}/stop",
    "commission": f"/{CONSOLE_NODE}/commission/start",
    "commission_stop": f"/{CONSOLE_NODE}/commission/stop",
}
"""Foxglove service name of every operator action (the layout's buttons call these)."""

# lifecycle_msgs/msg/Transition and State ids (fixed by the message definition)
TRANSITION_CONFIGURE, TRANSITION_ACTIVATE, TRANSITION_DEACTIVATE = 1, 3, 4
STATE_INACTIVE, STATE_ACTIVE = 2, 3


@dataclass(frozen=True)
class Action:
    """What an operator action asks: ``trigger`` the start service, or a lifecycle ``transition``."""

    description: str
    trigger: bool = False
    transition: int | None = None
    only_if_active: bool = False
    """stop: deactivate when active; otherwise nothing is armed and there is nothing to do."""
    commissioning: str | None = None
    """"start" or "stop" the commissioning command"""


ACTIONS = {
    "start_run": Action("call the plant's ~/start (std_srvs/Trigger): step 0 of the run goes out", trigger=True),
    "configure": Action("hardware plant: lifecycle configure (link open, sensors published, outputs safe)",
                        transition=TRANSITION_CONFIGURE),
    "activate": Action("hardware plant: lifecycle activate (the valves follow the commands)",
                       transition=TRANSITION_ACTIVATE),
    "deactivate": Action("hardware plant: lifecycle deactivate (outputs safe)", transition=TRANSITION_DEACTIVATE),
    "stop": Action("outputs safe: deactivate the hardware plant if it is active", transition=TRANSITION_DEACTIVATE,
                   only_if_active=True),
    "commission": Action("start the commissioning command (docs/commissioning.md) with commission_params_file; "
                         "refused while a rig graph runs (the command starts its own)", commissioning="start"),
    "commission_stop": Action("stop the commissioning command: safe voltages, the stage recorded interrupted, "
                              "the report written", commissioning="stop"),
}


def response_json(success: bool, message: str) -> bytes:
    """The console's service response (JSON, the shape of std_srvs/Trigger's response)."""
    import json
    return json.dumps({"success": success, "message": message}).encode()
