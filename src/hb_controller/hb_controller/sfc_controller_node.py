"""``ros2 run hb_controller sfc_controller``: state feedback on the rig's topics.

Consumes /bearing/state (and /bearing/load with feedforward), publishes
/controller/pressure_command with the stamp of the state it answers. Gains and
control law live in ``design`` and ``control_law``.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from hb_common import messages, qos, topics
from hb_common.applied_output_subscription import subscribe_applied_output
from hb_common.clock import WallTimeHint, ros_now_ns
from hb_common.diagnostics import OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_core.freshness import InputFreshness
from hb_common.in_process import LINKS, link_values
from hb_common.node_main import run_node
from hb_core.param_spec import ParamSnapshot
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_core.replies import ReplyCache, Verdict
from hb_core.realtime import interpreter_handed_over_often
from hb_core.rig_parameters import film_summary, format_poles
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState
from numpy.typing import NDArray
from rclpy.node import Node
from std_msgs.msg import UInt32

from hb_controller.config import CONTROLLER_PARAMETERS, ControllerDesign, controller_from_parameters
from hb_controller.design_worker import DesignWorker, designed_or_refusal
from hb_controller.pairing import StampPairer


class SfcController(Node):
    def __init__(self) -> None:
        super().__init__("sfc_controller")
        self._candidate: tuple[ParamSnapshot, ControllerDesign] | None = None
        self.design_worker = DesignWorker()
        self.p = declare_parameters(self, CONTROLLER_PARAMETERS, check=self.check_design, apply=self.apply_design)
        self.law = controller_from_parameters(self.p)
        self.needs_velocity = self.p.state_source == "measured"
        self.redesigns = 0
        self.switch_bump_pa = 0.0
        """the last redesign's bump: the change of a differential pressure it made at once (Pa; 0: bumpless)"""
        self.switch_stamp_ns = 0
        """stamp of the first sample answered with the last redesign's gains (0: none yet), so that the
        change of the command at the switch can be found in a record"""
        self._switched = False
        self.pairer: StampPairer[NDArray[np.float64], tuple[float, float]] = StampPairer()
        self.dropped = DropCounter()
        self.commands = 0
        self.saturations = 0
        self.replies: ReplyCache[RecessPressure] = ReplyCache()
        lockstep = bool(self.get_parameter("use_sim_time").value)
        self.design_in_worker = self.p.redesign_in_worker and not lockstep
        """in lockstep nothing waits for the controller's answer but the plant: a redesign there runs here"""
        if self.design_in_worker:
            self.design_worker.start()
        self.now_ns = ros_now_ns(self)
        self.wall_time_hint = WallTimeHint(self)
        period_ns = round(self.p.control_period * 1e9)
        self.freshness = InputFreshness(period_ns, round(self.p.max_sample_age_periods * period_ns),
                                        enabled=not lockstep)
        control_input = qos.control_input(lockstep)
        self._lock = threading.RLock()
        """In a composed process the state may come in the hardware plant's I/O thread (in_process)"""

        self.pub_command = LINKS.publisher(self, RecessPressure, topics.PRESSURE_COMMAND, qos.RIG_DATA)
        self.sub_state = LINKS.subscription(self, ShaftState, topics.STATE, self.on_state, control_input)
        self.sub_load = (LINKS.subscription(self, BearingLoad, topics.LOAD, self.on_load, control_input)
                         if self.p.load_feedforward else None)
        self.outputs = subscribe_applied_output(self)
        self.pub_tolerated = self.create_publisher(UInt32, topics.TOLERATED_DELAY, qos.LATCHED)
        self.pub_tolerated.publish(UInt32(data=self.p.tolerated_delay))
        self.held = 0
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        self.log_design()

    def log_design(self) -> None:
        poles = self.law.gains.closed_loop_poles_continuous
        self.get_logger().info(f"sfc_controller: {self.p.design_method} on '{self.p.design_model}', state "
                               f"{self.p.state_source}; closed-loop poles (rad/s) {format_poles(poles)}; "
                               f"design model's {film_summary(self.p)}")

    def check_design(self, candidate: ParamSnapshot, changed: dict[str, Any]) -> str | None:
        """On-set: can the design the changed parameters ask for be made? (A refusal keeps the running gain.)"""
        designed, refusal = self.redesign(candidate)
        if designed is None:
            return refusal
        self._candidate = (candidate, designed)
        return None

    def redesign(self, p: ParamSnapshot) -> tuple[ControllerDesign | None, str | None]:
        """The design ``p`` asks for, or (None, why not): in the worker process (``redesign_in_worker``, in real
        time), or here with the interpreter handed to the loop's thread (the plant's I/O thread, composed)
        every 0.1 ms"""
        if self.design_in_worker:
            return self.design_worker.design(p)
        with interpreter_handed_over_often():
            return designed_or_refusal(p)

    def destroy_node(self) -> None:
        self.design_worker.close()
        super().destroy_node()

    def apply_design(self, new: ParamSnapshot, changed: dict[str, Any]) -> None:
        """Post-set: run the gains designed for the accepted parameters."""
        if self._candidate is not None and self._candidate[0] == new:
            d = self._candidate[1]
        else:       # the check designs every accepted set; should another come, design it the same way
            designed, refusal = self.redesign(new)
            if designed is None:
                self.get_logger().error(f"sfc_controller: the running gains kept: {refusal}")
                return
            d = designed
        self._candidate = None
        with self._lock:        # between two samples: no update runs while the gains change
            switch = self.law.retune(d.gains, d.estimator_gain)
            self.switch_bump_pa = switch.bump
            self._switched = True
            self.p = new
        self.pub_tolerated.publish(UInt32(data=new.tolerated_delay))
        self.redesigns += 1
        self.log_design()
        self.get_logger().info(f"sfc_controller: switched to the new design at a sample boundary: the integrals "
                               f"took up {switch.gap:.3g} Pa, bump {switch.bump:.3g} Pa")

    def on_state(self, msg: ShaftState) -> None:
        with self._lock:
            self._on_state(msg)

    def _on_state(self, msg: ShaftState) -> None:
        x, why = messages.state_from_msg(msg, require_velocity=self.needs_velocity)
        if x is None:
            self.dropped.drop(why)
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        verdict = self.replies.classify(stamp_ns)
        if verdict is Verdict.REPEAT:       # the plant resent a sample: answer again, integrate once
            self.pub_command.publish(self.replies.reply)
            return
        if verdict is Verdict.STALE:
            if not self.freshness.out_of_order():
                self.dropped.drop(f"state stamp {stamp_ns} ns is older than the last one answered")
            return
        if not self.freshness.fresh(stamp_ns, self.now_ns):
            self.wall_time_hint.dropped_stale()
            return      # real time: a newer state is out already; answering this one would be late
        if self.sub_load is None:
            self.compute(stamp_ns, x, None)
        elif (pair := self.pairer.add_state(stamp_ns, x)) is not None:
            self.compute(stamp_ns, *pair)

    def on_load(self, msg: BearingLoad) -> None:
        load, why = messages.load_from_msg(msg)
        if load is None:
            self.dropped.drop(why)
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        with self._lock:
            if stamp_ns > self.replies.last_stamp_ns and (pair := self.pairer.add_load(stamp_ns, load)) is not None:
                self.compute(stamp_ns, *pair)

    def compute(self, stamp_ns: int, x: NDArray[np.float64], load: tuple[float, float] | None) -> None:
        applied = self.outputs.applied()
        self.held += not applied
        command = self.law.update(x, load, applied=applied)
        if self._switched:
            self.switch_stamp_ns, self._switched = stamp_ns, False
        self.saturations += command.saturated
        self.commands += 1
        reply = messages.pressure_out(stamp_ns, command.pressure)
        self.replies.store(stamp_ns, reply)
        self.pub_command.publish(reply)

    def links_waiting(self) -> list[str]:
        return waiting_for(input_waits(self.sub_state), output_waits(self, self.pub_command, loop_peer=True))

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def report(self) -> StatusReport:
        values = {"commands": self.commands, "saturated_commands": self.saturations, "repeats": self.replies.repeats,
                  "design": f"{self.p.design_method} on {self.p.design_model}, state {self.p.state_source}",
                  "redesigns": self.redesigns, "switch_bump_pa": self.switch_bump_pa,
                  "switch_stamp_ns": self.switch_stamp_ns,
                  "outputs_applied": self.outputs.applied(),
                  "tolerated_delay_samples": self.p.tolerated_delay,
                  "samples_held_safe": self.held,
                  "links_matched": self.links_matched(), **self.dropped.values("input"),
                  **self.freshness.values("state", self.get_clock().now().nanoseconds),
                  **link_values("state", self.sub_state), **link_values("load", self.sub_load)}
        silence = self.freshness.silence_ns(self.get_clock().now().nanoseconds)
        if silence is not None:
            return WARN, f"no state for {silence / 1e9:.2f} s: is the plant running?", values
        if self.dropped.total:
            return WARN, f"{self.dropped.total} invalid input messages dropped", values
        return OK, "running", values


def main(args: list[str] | None = None) -> int:
    return run_node(SfcController, args)


if __name__ == "__main__":
    raise SystemExit(main())
