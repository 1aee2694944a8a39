"""``ros2 run hb_plant hardware_plant``: the rig's real-time I/O target on the rig's topics.

Publishes /bearing/state, /bearing/recess_pressure and /bearing/load for every sample
the target sends, at the target's rate, and forwards the latest /valve/voltage_command
in the command datagram that answers each sample (``target_session``, ``io_layout``).

A lifecycle node (the ros2_control pattern):

- unconfigured: no socket.
- inactive (after ``configure``): link open, sensors published, safe voltages sent.
- active (after ``activate``, refused while the link is down): valve commands forwarded.

Outputs are never driven before an explicit ``activate``. Deactivate, shutdown, link
loss (no accepted datagram for ``link_timeout``), a stale (``command_timeout``) or
non-finite command each give safe voltages (the ones holding ``bias_pressure``) in the
next datagram and ERROR on /diagnostics. After a link loss the node deactivates itself:
it forwards commands again only after the link is back and it is activated again.

Stamps are the host's ROS time when the datagram was received: the graph's own time
base, which the controller, the recorder and every watchdog compare against; the
target's clock is not synchronised with the host. The target's timestamps are used for
what needs its exact sample spacing (the velocity estimate).
"""

from __future__ import annotations

import threading
import time

from hb_common import messages, qos, topics
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_common.node_main import run_node
from hb_common.params import declare_parameters
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS
from hb_plant.io_link import UdpEndpoint
from hb_plant.target_session import Sample, TargetSession
from hb_plant.timing import CycleTimer

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class HardwarePlant(LifecycleNode):
    def __init__(self) -> None:
        super().__init__("hardware_plant")
        self.p = declare_parameters(self, HARDWARE_PLANT_PARAMETERS)
        self.session = TargetSession(self.p)        # refuses inconsistent parameters at start-up
        self.period_ns = round(self.p["control_period"] * 1e9)
        self.dropped = DropCounter()
        self.timing = CycleTimer(self.period_ns)
        self.fault = ""
        self.endpoint: UdpEndpoint | None = None
        self._io: threading.Thread | None = None
        self._stop = threading.Event()
        self._deactivate_requested = False
        self.pub_state = self.create_publisher(ShaftState, topics.STATE, qos.RIG_DATA)
        self.pub_pressure = self.create_publisher(RecessPressure, topics.RECESS_PRESSURE, qos.RIG_DATA)
        self.pub_load = self.create_publisher(BearingLoad, topics.LOAD, qos.RIG_DATA)
        self.sub_voltage = self.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, self.on_voltage,
                                                    qos.RIG_DATA)
        self.create_timer(0.005, self.act_on_link_loss, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.get_logger().info(f"hardware_plant: target {self.p['target_address']}:{self.p['target_port']}, "
                               f"listening on {self.p['local_address']}:{self.p['local_port']}; "
                               f"unconfigured, outputs not driven")

    @property
    def lifecycle_state(self) -> str:
        return self._state_machine.current_state[1]

    # -- lifecycle ----------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.endpoint = UdpEndpoint((self.p["local_address"], self.p["local_port"]),
                                        (self.p["target_address"], self.p["target_port"]))
        except OSError as err:
            self.get_logger().error(f"cannot open UDP {self.p['local_address']}:{self.p['local_port']}: {err}")
            return FAILURE
        self.session = TargetSession(self.p)
        self._stop.clear()
        self._io = threading.Thread(target=self.io_loop, name="target_io", daemon=True)
        self._io.start()
        self.get_logger().info("configured: link open, sensors published, outputs safe")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if not self.session.link.up(time.monotonic_ns()):
            self.get_logger().error("activate refused: no datagram from the target within link_timeout")
            return FAILURE
        self.session.gate.arm()
        self.fault = ""
        self._deactivate_requested = False
        self.get_logger().info("active: forwarding valve commands")
        return SUCCESS

    def _go_safe(self) -> None:
        self.session.gate.disarm()
        if self.endpoint is not None:
            self.endpoint.send(self.session.command_datagram(time.monotonic_ns()))

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._go_safe()
        self.get_logger().info("inactive: outputs safe")
        return SUCCESS

    def _close(self) -> None:
        self._go_safe()
        self._stop.set()
        if self._io is not None:
            self._io.join(timeout=1.0)
            self._io = None
        if self.endpoint is not None:
            self.endpoint.close()
            self.endpoint = None

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return SUCCESS

    def destroy_node(self) -> None:
        self._close()
        super().destroy_node()

    # -- valve commands -------------------------------------------------------------
    def on_voltage(self, msg: ValveVoltage) -> None:
        v, why = messages.voltage_from_msg(msg)
        now = time.monotonic_ns()
        if v is None:
            self.dropped.drop(why)
        else:
            self.timing.answered(messages.stamp_to_ns(msg.header.stamp))
        self.session.gate.command(v, now)

    # -- the I/O thread -----------------------------------------------------------------
    def publish_sample(self, s: Sample) -> None:
        stamp_ns = self.get_clock().now().nanoseconds
        self.timing.published(stamp_ns)
        if self.p["load_cell"]:
            self.pub_load.publish(messages.load_msg(stamp_ns, s.load))
        self.pub_pressure.publish(messages.pressure_msg(stamp_ns, s.pressure))
        self.pub_state.publish(messages.state_msg(stamp_ns, s.state))

    def io_loop(self) -> None:
        """Receive, publish, answer; on silence send safe datagrams once per period."""
        endpoint, session = self.endpoint, self.session
        assert endpoint is not None
        last_send = 0
        timeout = self.period_ns / 1e9
        while not self._stop.is_set():
            got = endpoint.receive(timeout)
            now = time.monotonic_ns()
            if got is not None and session.on_datagram(*got, now) is not None:
                try:
                    self.publish_sample(session.last_sample)
                except RCLError:
                    if self.context.ok():
                        raise
                    return          # Ctrl-C invalidated the context
                endpoint.send(session.command_datagram(time.monotonic_ns()))
                last_send = now
            lost = session.check_link(now)
            if lost and session.gate.armed:
                session.gate.disarm()
                self.fault = f"link lost: no datagram for {self.p['link_timeout']:g} s"
                self._deactivate_requested = True
            if not session.link.up(now) and (lost or now - last_send >= self.period_ns):
                endpoint.send(session.command_datagram(now))
                last_send = now
            if lost:
                self.diagnostics.publish()

    def act_on_link_loss(self) -> None:
        """Executor side of a link loss: log, report, and drop to inactive."""
        if self._deactivate_requested and self.lifecycle_state == "active":
            self._deactivate_requested = False
            self.get_logger().error(f"{self.fault}: safe voltages sent, deactivating")
            self.trigger_deactivate()

    # -- health -------------------------------------------------------------------
    def links_matched(self) -> bool:
        return self.sub_voltage.get_publisher_count() > 0 and self.pub_state.get_subscription_count() > 0

    def report(self) -> StatusReport:
        s = self.session
        now = time.monotonic_ns()
        f = s.filter
        state = self.lifecycle_state
        values: dict[str, object] = {
            "lifecycle_state": state, "link_up": s.link.up(now), "links_matched": self.links_matched(),
            "samples": f.accepted, "samples_lost": f.lost, "datagrams_rejected": f.rejected_total,
            **{f"rejected_{k.replace(' ', '_')}": n for k, n in f.rejected.items()},
            "last_reject_reason": f.last_reason or "-", "link_losses": s.link_losses,
            "armed": s.gate.armed, "safe_reason": s.safe_reason or "-", "clamped_commands": s.gate.clamped,
            "fault": self.fault or "-", **self.dropped.values("voltage"), **self.timing.summary()}
        if self.fault:
            return ERROR, self.fault + "; safe voltages; activate again once the link is back", values
        if state == "unconfigured":
            return WARN, "unconfigured: link closed, outputs not driven", values
        if not s.link.up(now):
            level = ERROR if f.accepted else WARN
            return level, "link down: no datagram from the target, safe voltages", values
        if state == "active" and s.safe_reason in ("stale command", "invalid command"):
            return ERROR, f"{s.safe_reason}: safe voltages", values
        level = WARN if (f.rejected_total or self.dropped.total) else OK
        if state == "active":
            return level, "active: forwarding valve commands", values
        return level, f"{state}: sensors published, outputs safe", values


def main(args: list[str] | None = None) -> int:
    return run_node(HardwarePlant, args)


if __name__ == "__main__":
    raise SystemExit(main())
