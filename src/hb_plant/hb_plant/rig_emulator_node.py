"""``ros2 run hb_plant rig_emulator``: the rig's I/O target emulated on loopback UDP.

Runs ``rig_emulator.RigEmulator`` (the simulated rig of ``sim_plant`` behind the
target's datagram interface, steady 1/T loop) and gives it ROS parameters, a
``~/start`` service (starts the load profile's clock), ``~/output_history`` (when the
applied voltages went safe and back, for fault runs) and /diagnostics with the loop
figures the target measures. It publishes no rig topics: the hardware plant does.
Faults are chosen at run time: ``ros2 param set /rig_emulator fault stop`` (none,
drop, delay, duplicate, corrupt, stop, stuck; ``fault_probability``, ``fault_delay``,
``fault_channel`` refine them).
"""

from __future__ import annotations

import json
import threading
from typing import Any

from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, StatusReport
from hb_common.node_main import run_node
from hb_core.param_spec import ParamSnapshot
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, links_ready, waiting_for
from hb_core.realtime import NO_AFFINITY, apply_thread_settings, name_this_thread, requested
from rclpy.node import Node
from std_srvs.srv import Trigger

from hb_plant.hardware_config import RIG_EMULATOR_PARAMETERS
from hb_plant.rig_emulator import FaultSettings, emulator_from_parameters


class RigEmulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("rig_emulator")
        self.p = declare_parameters(self, RIG_EMULATOR_PARAMETERS, apply=self.apply_parameters)
        self.emulator = emulator_from_parameters(self.p)
        self.emulator.set_fault(self._fault_settings(self.p))
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/output_history", self.on_output_history)
        if not self.p.wait_for_start:
            self.emulator.start_experiment()
        self._loop = threading.Thread(target=self.run_target, name="target_loop", daemon=True)
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        self._loop.start()
        self.get_logger().info(f"rig_emulator: target on {self.p.local_address}:{self.p.local_port}, "
                               f"host {self.p.host_address}:{self.p.host_port}, "
                               f"{1.0 / self.p.control_period:g} Hz, fault '{self.p.fault}'")

    def run_target(self) -> None:
        """The target's loop thread: sends, receives and steps (the real-time settings apply to it)."""
        name_this_thread("hb_target")
        priority, cpus = requested(self.p)
        if priority or cpus != NO_AFFINITY:
            self.diagnostics.thread_settings.append(apply_thread_settings("target", priority, cpus))
        self.emulator.run()

    def _fault_settings(self, p: dict[str, Any]) -> FaultSettings:
        return FaultSettings(kind=p["fault"], probability=p["fault_probability"], delay=p["fault_delay"],
                             channel=p["fault_channel"])

    def apply_parameters(self, new: ParamSnapshot, changed: dict[str, Any]) -> None:
        """Post-set: the fault settings follow the accepted values."""
        self.p = new
        self.emulator.set_fault(self._fault_settings(new))
        self.get_logger().info(f"fault now '{new.fault}'")

    def on_output_history(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """When the applied voltages went safe and back, as JSON {"transitions": [[steady-clock ns, safe], ...],
        "host_runs": [[host since ns, hand-over step V, largest step V], ...]} (the newest 2,000 of each):
        what a fault run times its bounds and measures the hand-over against."""
        response.success = True
        response.message = json.dumps(self.emulator.output_history())
        return response

    def on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = True
        response.message = "already started" if self.emulator.start_step is not None else "started"
        self.emulator.start_experiment()
        return response

    def links_waiting(self) -> list[str]:
        return waiting_for(None if self.emulator.summary()["host_heard"] else "a datagram from the host")

    def report(self) -> StatusReport:
        values = self.emulator.summary()
        values["links_matched"] = values["host_heard"]
        if not self._loop.is_alive() and not self.emulator.complete:
            return ERROR, "target loop ended", values
        if values["complete"]:
            return OK, "experiment complete", values
        if values["fault"] != "none":
            return WARN, f"injecting fault '{values['fault']}'", values
        return OK, "running", values

    def destroy_node(self) -> None:
        self.emulator.stop()
        self._loop.join(timeout=1.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(RigEmulatorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
