"""``ros2 run hb_valve_driver valve_driver``: pressure commands to valve voltages.

Consumes /controller/pressure_command, publishes /valve/voltage_command with the
stamp of the command it answers, plus the identification signal of the ``excitation_*``
parameters while it is on (``command_excitation``). Invalid commands (wrong length, non-finite) are
dropped and counted and never reach the valves; with no valid command for
``watchdog_timeout`` the driver sends the safe voltage, and reports an error once
commands had been flowing (before the first one it is waiting, not a fault). The
watchdog is the shared ``OutputGate`` (the hardware plant's last gate too): armed for
the driver's whole life, its "stale command" is the watchdog trip.
"""

from __future__ import annotations

import threading
from typing import Any

from hb_common import messages, qos, topics
from hb_common.applied_output_subscription import subscribe_applied_output
from hb_common.clock import WallTimeHint, ros_now_ns
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_core.freshness import InputFreshness
from hb_common.in_process import LINKS, link_values
from hb_common.node_main import run_node
from hb_core.output_gate import OutputGate
from hb_core.param_spec import ParamSnapshot
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_common.timer_callback import timer_callback
from hb_core.replies import ReplyCache, Verdict
from hb_core.rig_parameters import safe_voltage
from hb_msgs.msg import RecessPressure, ValveVoltage
from rclpy.node import Node

from hb_valve_driver.command_excitation import excitation_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters
from hb_valve_driver.inverse_valve import N_VALVES


class ValveDriver(Node):
    def __init__(self) -> None:
        super().__init__("valve_driver")
        self.p = declare_parameters(self, VALVE_DRIVER_PARAMETERS, apply=self.apply_parameters)
        self.bank = valve_bank_from_parameters(self.p)
        self.excitation = excitation_from_parameters(self.p)
        self.excited = 0
        """commands that carried the identification signal"""
        self.gate = OutputGate(self.bank.voltage_limits, safe_voltage(self.p), self.timeout_ns(self.p), N_VALVES)
        self.gate.arm()
        self.safe_voltage = self.gate.safe
        self.dropped = DropCounter()
        self.commands = 0
        self.clamped = 0
        self.watchdog_trips = 0
        self.tripped = False
        self._started = False
        self.replies: ReplyCache[ValveVoltage] = ReplyCache()
        lockstep = bool(self.get_parameter("use_sim_time").value)
        self.now_ns = ros_now_ns(self)
        self.wall_time_hint = WallTimeHint(self)
        period_ns = round(self.p.control_period * 1e9)
        self.freshness = InputFreshness(period_ns, round(self.p.max_sample_age_periods * period_ns),
                                        enabled=not lockstep)

        self._lock = threading.RLock()
        """In a composed process commands may come in the hardware plant's I/O thread (in_process)"""
        self.pub_voltage = LINKS.publisher(self, ValveVoltage, topics.VOLTAGE_COMMAND, qos.RIG_DATA)
        self.sub_command = LINKS.subscription(self, RecessPressure, topics.PRESSURE_COMMAND, self.on_command,
                                              qos.control_input(lockstep))
        self.outputs = subscribe_applied_output(self)
        self._watchdog = self.create_timer(self.p.watchdog_timeout / 2.0, timer_callback(self.check_watchdog))
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        v_min, v_max = self.bank.voltage_limits
        self.get_logger().info(f"valve_driver: roll-off {self.p.rolloff_corner:g} rad/s, "
                               f"voltages [{v_min:g}, {v_max:g}] V, safe {self.safe_voltage[0]:.4f} V; valve "
                               f"models: gain x{list(self.p.valve_gain_scale)}, poles x{list(self.p.valve_pole_scale)}")

    @staticmethod
    def timeout_ns(p: ParamSnapshot) -> int:
        return round(p["watchdog_timeout"] * 1e9)

    def apply_parameters(self, new: ParamSnapshot, changed: dict[str, Any]) -> None:
        """Post-set: a new watchdog_timeout takes effect at once, in the gate and in the check period."""
        with self._lock:
            self.p = new
            if any(name.startswith("excitation_") for name in changed):
                self.excitation = excitation_from_parameters(new)
                self.get_logger().info(f"identification signal: {self.excitation.summary()}")
        if "watchdog_timeout" in changed:
            self.gate.command_timeout_ns = self.timeout_ns(new)
            self._watchdog.timer_period_ns = self.timeout_ns(new) // 2
            self._watchdog.reset()      # rcl applies a new period only from the next trigger: start it now
            self.get_logger().info(f"watchdog_timeout now {new.watchdog_timeout:g} s")

    def on_command(self, msg: RecessPressure) -> None:
        with self._lock:
            self._on_command(msg)

    def _on_command(self, msg: RecessPressure) -> None:
        pressure, why = messages.pressure_from_msg(msg)
        if pressure is None:
            self.dropped.drop(why)
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        verdict = self.replies.classify(stamp_ns)
        if verdict is Verdict.REPEAT:       # a resent command: answer again, filter once
            self.pub_voltage.publish(self.replies.reply)
            return
        if verdict is Verdict.STALE:
            if not self.freshness.out_of_order():
                self.dropped.drop(f"command stamp {stamp_ns} ns is older than the last one answered")
            return
        if not self.freshness.fresh(stamp_ns, self.now_ns):
            self.wall_time_hint.dropped_stale()
            return      # real time: answers a state the plant has sent a newer one after
        if self.tripped:
            self.bank.reset(pressure)   # resume from the new command, not from stale filter state
            self.tripped = False
            self.get_logger().info("valid pressure commands again: watchdog cleared")
        applied = self.outputs.applied()
        # the identification signal only on commands the rig applies (else it holds its safe voltages)
        added = self.excitation.at(stamp_ns * 1e-9) if applied and self.excitation.active else None
        self.excited += added is not None
        voltage, clamped = self.bank.update(pressure, applied=applied, added=added)
        self.clamped += clamped
        self.commands += 1
        self.gate.command(voltage, self.now_ns())
        reply = messages.voltage_out(stamp_ns, voltage)
        self.replies.store(stamp_ns, reply)
        self.pub_voltage.publish(reply)

    def check_watchdog(self) -> None:
        with self._lock:
            self._check_watchdog()

    def _check_watchdog(self) -> None:
        now_ns = self.now_ns()
        if not self._started:                   # the timeout counts from start-up (the first check)
            self._started = True
            self.gate.command(self.safe_voltage, now_ns)
        voltage, fresh, _ = self.gate.output(now_ns)
        if fresh:
            return
        if not self.tripped and self.commands:      # before the first command it is waiting, not a fault
            self.tripped = True
            self.watchdog_trips += 1
            self.get_logger().error(f"no valid pressure command for {self.p.watchdog_timeout:g} s: "
                                    f"sending the safe voltage {self.safe_voltage[0]:.4f} V")
            self.diagnostics.publish()
        self.pub_voltage.publish(messages.voltage_out(now_ns, voltage))

    def links_waiting(self) -> list[str]:
        return waiting_for(input_waits(self.sub_command), output_waits(self, self.pub_voltage, loop_peer=True))

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def report(self) -> StatusReport:
        values = {"commands": self.commands, "clamped_commands": self.clamped, "repeats": self.replies.repeats,
                  "watchdog_trips": self.watchdog_trips, "links_matched": self.links_matched(),
                  "outputs_applied": self.outputs.applied(),
                  "excitation": self.excitation.summary(), "excited_commands": self.excited,
                  **self.dropped.values("command"),
                  **self.freshness.values("command", self.get_clock().now().nanoseconds),
                  **link_values("command", self.sub_command)}
        if self.tripped:
            return ERROR, "watchdog: no valid pressure command, sending the safe voltage", values
        if not self.commands:
            return OK, "waiting for the first pressure command, sending the safe voltage", values
        if self.dropped.total:
            return WARN, f"{self.dropped.total} invalid pressure commands dropped", values
        return OK, "running", values


def main(args: list[str] | None = None) -> int:
    return run_node(ValveDriver, args)


if __name__ == "__main__":
    raise SystemExit(main())
