"""``ros2 run hb_sysid valve_excitation``: open-loop valve voltages for identification.

Stands where the controller and valve driver stand: it answers every plant sample
(/bearing/state, stamped t_k) with /valve/voltage_command stamped t_k, the excitation
``signal`` at t_k on the ``valves`` it excites and ``offset`` on the others. So the
lockstep plant steps as it does in closed loop, and on hardware the same node drives
the real valves. Exciting all four valves alike (the default) leaves the net force on
the shaft zero, which matters because the bearing alone is open-loop unstable
(pole +0.3 rad/s). The signals live in ``excitation``.
"""

from __future__ import annotations

import numpy as np
from hb_common import messages, qos, topics
from hb_common.diagnostics import OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_common.node_main import run_node
from hb_core.param_spec import ParamSpec
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_core.replies import ReplyCache, Verdict
from hb_model.errors import ParameterError
from hb_msgs.msg import ShaftState, ValveVoltage
from rclpy.node import Node

from hb_sysid.excitation import EXCITATIONS, ChirpExcitation, PrbsExcitation, SineExcitation, make_excitation

_SINE, _CHIRP, _PRBS = SineExcitation(), ChirpExcitation(), PrbsExcitation()

EXCITATION_PARAMETERS = (
    ParamSpec("signal", "sine", "excitation signal", choices=tuple(EXCITATIONS)),
    ParamSpec("offset", _SINE.offset, "voltage the signal varies around (and the others' voltage)", "V",
              low=-100.0, high=100.0),
    ParamSpec("amplitude", _SINE.amplitude, "amplitude of the signal", "V", low=0.0, high=100.0),
    ParamSpec("frequency", _SINE.frequency, "sine frequency (paper: 0.25 Hz)", "Hz", low=1.0e-4, high=1.0e4),
    ParamSpec("f0", _CHIRP.f0, "chirp start frequency", "Hz", low=1.0e-4, high=1.0e4),
    ParamSpec("f1", _CHIRP.f1, "chirp end frequency (below the Nyquist frequency 1/(2T))", "Hz",
              low=1.0e-4, high=1.0e4),
    ParamSpec("sweep_duration", _CHIRP.duration, "chirp sweep time from f0 to f1", "s", low=1.0e-3, high=1.0e6),
    ParamSpec("bit_period", _PRBS.bit_period, "PRBS bit length (a multiple of the control period)", "s",
              low=1.0e-5, high=100.0),
    ParamSpec("prbs_order", _PRBS.order, "PRBS register length n: the sequence repeats after 2^n - 1 bits",
              low=2, high=24),
    ParamSpec("start", 0.0, "time before which the offset is held", "s", low=0.0, high=1.0e6),
    ParamSpec("valves", (1, 2, 3, 4), "valves (1..4) that get the signal", low=1, high=4),
)


class ValveExcitation(Node):
    def __init__(self) -> None:
        super().__init__("valve_excitation")
        p = declare_parameters(self, EXCITATION_PARAMETERS)
        self.excitation = make_excitation(p["signal"], offset=p["offset"], amplitude=p["amplitude"],
                                          frequency=p["frequency"], f0=p["f0"], f1=p["f1"],
                                          duration=p["sweep_duration"], bit_period=p["bit_period"],
                                          order=p["prbs_order"], start=p["start"])
        valves = list(p["valves"])
        if not valves or len(set(valves)) != len(valves):
            raise ParameterError("valves", valves, "distinct valve numbers from 1 to 4")
        self.mask = np.zeros(4, dtype=bool)
        self.mask[[v - 1 for v in valves]] = True
        self.offset = p["offset"]
        self.dropped = DropCounter()
        self.replies: ReplyCache[ValveVoltage] = ReplyCache()
        self.samples = 0
        self.pub_voltage = self.create_publisher(ValveVoltage, topics.VOLTAGE_COMMAND, qos.RIG_DATA)
        self.sub_state = self.create_subscription(ShaftState, topics.STATE, self.on_state, qos.RIG_DATA)
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        self.get_logger().info(f"valve_excitation: {self.excitation} on valves {valves}")

    def on_state(self, msg: ShaftState) -> None:
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        verdict = self.replies.classify(stamp_ns)
        if verdict is Verdict.REPEAT:
            self.pub_voltage.publish(self.replies.reply)
            return
        if verdict is Verdict.STALE:
            self.dropped.drop(f"state stamp {stamp_ns} ns is older than the last one answered")
            return
        v = np.where(self.mask, self.excitation.at(stamp_ns / messages.NS_PER_S), self.offset)  # type: ignore[attr-defined]
        reply = messages.voltage_msg(stamp_ns, v)
        self.replies.store(stamp_ns, reply)
        self.samples += 1
        self.pub_voltage.publish(reply)

    def links_waiting(self) -> list[str]:
        return waiting_for(input_waits(self.sub_state), output_waits(self, self.pub_voltage, loop_peer=True))

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def report(self) -> StatusReport:
        values = {"samples": self.samples, "repeats": self.replies.repeats, "links_matched": self.links_matched(),
                  **self.dropped.values("state")}
        return (WARN, f"{self.dropped.total} stale states dropped", values) if self.dropped.total else (
            OK, "exciting", values)


def main(args: list[str] | None = None) -> int:
    return run_node(ValveExcitation, args)


if __name__ == "__main__":
    raise SystemExit(main())
