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

Stamps are the host's ROS time when the sample is published, once its datagram is read: the
graph's own time base, which the controller, the recorder and every watchdog compare against; the
target's clock is not synchronised with the host. The target's timestamps are used for
what needs its exact sample spacing (the velocity estimate).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable

from hb_common import hop_trace, messages, qos, topics
from hb_common.clock import ros_now_ns
from hb_core.cpu_steal import StealMeter, steal_note
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_common.in_process import LINKS, heard, link_values
from hb_core.hop_budget import ARRIVED, DESERIALISED, LINK, READ, SENT
from hb_core.latency import LatencyStats
from hb_common.node_main import run_node
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_common.timer_callback import timer_callback
from hb_core.realtime import NO_AFFINITY, apply_thread_settings, name_this_thread, requested
from hb_model.errors import ParameterError
from hb_msgs.msg import BearingLoad, HeldVoltage, RecessPressure, ShaftState, ValveVoltage
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool, UInt32

from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS
from hb_plant.io_link import UdpEndpoint
from hb_plant.loop_health import NOT_YET, LoopHealth
from hb_plant.sent_commands import NOT_HELD
from hb_plant.target_session import REJECT_WARN_HOLD_NS, Sample, TargetSession
from hb_plant.timing import CycleTimer

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


MAX_OWED_CYCLES = 2
"""cycles of DDS publishes the I/O thread may hold back behind waiting datagrams (then it publishes anyway)"""
PUBLISHES_PER_CYCLE = 5
"""a composed cycle's DDS publishes: load, pressures, state, pressure command, voltages"""


class HardwarePlant(LifecycleNode):
    def __init__(self) -> None:
        super().__init__("hardware_plant")
        self.p = declare_parameters(self, HARDWARE_PLANT_PARAMETERS)
        self.session = TargetSession(self.p)        # refuses inconsistent parameters at start-up
        self.period_ns = round(self.p.control_period * 1e9)
        self.now_ns = ros_now_ns(self)
        self.dropped = DropCounter()
        self.timing = CycleTimer(self.period_ns)
        self.steal = StealMeter()       # the hypervisor's share of the CPU, reported beside the loop's
        self.receive_delay = LatencyStats(self.period_ns)
        self._trace = hop_trace.process_log(self)
        """this process's hop trace (``HB_HOP_TRACE``; None: not traced): the I/O link's datagrams stamped"""
        self.health = LoopHealth(self.period_ns, round(self.p.loop_health_window * 1e9),
                                 self.p.loop_health_excess_share, round(self.p.loop_health_history * 1e9))
        """the loop's delay as the target applies it, against the design's tolerated delay (docs/hardware.md)"""
        self.activation_refused = ""
        """a sample's datagram arriving (the kernel's stamp) -> the I/O thread reading it"""
        self.fault = ""
        self.superseded = 0
        self._owed: list[tuple[Any, Any]] | None = [] if os.environ.get("HB_IO_DEFER_DDS", "on") != "off" else None
        """the I/O thread's chains' DDS publishes not made yet (``io_loop``); None (``HB_IO_DEFER_DDS=off``, for
        comparison): made at the end of each chain"""
        self.commands_heard = 0
        """valve command messages received (valid or not): proof that the command topic delivers"""
        self.endpoint: UdpEndpoint | None = None
        self._io: threading.Thread | None = None
        self._stop = threading.Event()
        self._send_lock = threading.Lock()
        self._deactivate_requested = False
        self._lifecycle_state = "unconfigured"
        self.pub_state = LINKS.publisher(self, ShaftState, topics.STATE, qos.RIG_DATA)
        self.pub_pressure = LINKS.publisher(self, RecessPressure, topics.RECESS_PRESSURE, qos.RIG_DATA)
        self.pub_load = LINKS.publisher(self, BearingLoad, topics.LOAD, qos.RIG_DATA)
        # always real time: the newest; composed, the chain runs in the I/O thread that published the sample
        self.sub_voltage = LINKS.subscription(self, ValveVoltage, topics.VOLTAGE_COMMAND, self.on_voltage,
                                              qos.CONTROL_INPUT)
        self.pub_applied = self.create_publisher(Bool, topics.OUTPUTS_APPLIED, qos.LATCHED)
        self.pub_held = (LINKS.publisher(self, HeldVoltage, topics.HELD_VOLTAGE, qos.RIG_DATA)
                         if self.p.publish_held_voltage else None)
        self.create_subscription(UInt32, topics.TOLERATED_DELAY, self.on_tolerated_delay, qos.LATCHED)
        self.pub_applied.publish(Bool(data=False))
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, self.ready)
        if self.p.configure_on_start:
            self._configure_timer = self.create_timer(0.0, timer_callback(self._configure_once))
        self.get_logger().info(f"hardware_plant: target {self.p.target_address}:{self.p.target_port}, "
                               f"listening on {self.p.local_address}:{self.p.local_port}; "
                               f"unconfigured, outputs not driven")

    def _configure_once(self) -> None:
        """``configure_on_start``: the first executor turn configures the node (a transition needs the executor)."""
        self.destroy_timer(self._configure_timer)
        if self.lifecycle_state == "unconfigured":
            self.trigger_configure()

    @property
    def lifecycle_state(self) -> str:
        """The primary lifecycle state, as the node's own transitions left it (public API only)."""
        return self._lifecycle_state

    def _entered(self, state: str) -> TransitionCallbackReturn:
        self._lifecycle_state = state
        return SUCCESS

    # -- lifecycle ----------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            session = TargetSession(self.p)     # reads the key file again: it may have changed since start-up
        except ParameterError as err:
            self.get_logger().error(f"configure refused: {err}")
            return FAILURE
        try:
            self.endpoint = UdpEndpoint((self.p.local_address, self.p.local_port),
                                        (self.p.target_address, self.p.target_port))
        except OSError as err:
            self.get_logger().error(f"cannot open UDP {self.p.local_address}:{self.p.local_port}: {err}")
            return FAILURE
        self.session = session
        self.health.reset()
        self._stop.clear()
        self._io = threading.Thread(target=self.io_loop, name="target_io", daemon=True)
        self._io.start()
        self.get_logger().info("configured: link open, sensors published, outputs safe")
        return self._entered("inactive")

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.p.target_source_port == 0 and not self.p.allow_unpinned_target:
            self.get_logger().error("activate refused: target_source_port is 0, so any process on the target's "
                                    "address could drive the valves; pin it (or, unsafe, allow_unpinned_target)")
            return FAILURE
        if not self.session.link.up(time.monotonic_ns()):
            self.get_logger().error("activate refused: no datagram from the target within link_timeout")
            return FAILURE
        late = self.health.arming_refusal(time.monotonic_ns()) if self.p.loop_health_gate else None
        if late is not None:
            self.activation_refused = late
            self.get_logger().error(f"activate refused: {late}")
            return FAILURE
        self.activation_refused = ""
        self.session.arm()
        self.pub_applied.publish(Bool(data=True))      # controller and driver start from the present state
        self.fault = ""
        self._deactivate_requested = False
        self.get_logger().info("active: forwarding valve commands")
        return self._entered("active")

    def send_command(self, now_ns: int, stamp_ns: int | None = None, only_if_safe: bool = False) -> int | None:
        """Build and send the next command datagram (one at a time: sequence numbers leave in order).

        Returns:
            When it had left (steady clock, ns, taken after ``sendto`` returned); None if none was sent.
        """
        endpoint = self.endpoint
        if endpoint is None:
            return None
        with self._send_lock:
            data = (self.session.safe_datagram(now_ns) if only_if_safe
                    else self.session.command_datagram(now_ns, stamp_ns))
            if data is None:
                return None
            endpoint.send(data)
            left_ns = time.monotonic_ns()
            self.session.went_out(left_ns)
            return left_ns

    def _go_safe(self) -> None:
        self.session.gate.disarm()
        self.send_command(time.monotonic_ns())
        if self.context.ok():
            self.pub_applied.publish(Bool(data=False))

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._go_safe()
        self.get_logger().info("inactive: outputs safe")
        return self._entered("inactive")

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
        return self._entered("unconfigured")

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return self._entered("finalized")

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close()
        return self._entered("unconfigured")

    def destroy_node(self) -> None:
        self._close()
        super().destroy_node()

    # -- valve commands -------------------------------------------------------------
    def on_voltage(self, msg: ValveVoltage) -> None:
        """Validate, hand to the gate, and send at once (safe voltages at once for a non-finite one)."""
        v, why = messages.voltage_from_msg(msg)
        now = time.monotonic_ns()
        self.commands_heard += 1
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        if v is None:
            self.dropped.drop(why)
        else:
            self.timing.answered(stamp_ns)
        taken = self.session.command(v, stamp_ns, now)
        left_ns = self.send_command(now, stamp_ns) if taken and self.session.gate.armed else None
        if self._trace is not None and left_ns is not None:
            hop_trace.add(self._trace, stamp_ns, self._trace.topic_index(LINK), (SENT, left_ns))
        answers = None if v is None else self.session.sequence_answered(stamp_ns)
        if answers is not None:     # the delay counts from when it left: a sample that came meanwhile waited
            self.health.command(answers, now if left_ns is None else left_ns)

    # -- the I/O thread -----------------------------------------------------------------
    def publish_sample(self, s: Sample, received_ns: int, arrivals: list[tuple[int, int, bool]] | None = None,
                       link_times: tuple[int, int, int] | None = None) -> None:
        """Publish sample ``s`` (read at ``received_ns``); with publish_held_voltage also what the valves held at
        every sample taken with it (``arrivals``: (sequence, arrival stamp, the target's applying flag) of it and
        of those it superseded): an identification needs the input at every sample, published or not. A sample
        whose flag says the target held its own safe voltages gets NaN: the host's newest command is not what
        the valves held there (a stale command, the target's watchdog), whatever the host sent. ``link_times``:
        (in the kernel, read, decoded) of its datagram, for the hop trace (``HB_HOP_TRACE``)."""
        stamp_ns = self.now_ns()
        if self._trace is not None and link_times is not None:
            hop_trace.add(self._trace, stamp_ns, self._trace.topic_index(LINK), *zip((ARRIVED, READ, DESERIALISED),
                                                                                      link_times, strict=True))
        self.timing.published(stamp_ns)
        self.session.note_published(stamp_ns, s.sequence, received_ns)
        with LINKS.chain(self._owed):   # composed: the DDS publishes wait until no datagram is waiting
            if self.p.load_cell:
                self.pub_load.publish(messages.load_out(stamp_ns, s.load))
            if heard(self.pub_pressure):     # composed, read by no node: built only for a reader outside
                self.pub_pressure.publish(messages.pressure_out(stamp_ns, s.pressure))
            self.pub_state.publish(messages.state_out(stamp_ns, s.state, with_velocity=self.p.publish_velocity))
            sent = self.session.sent
            if self.pub_held is not None and sent is not None and arrivals:
                for sequence, arrived_ns, applying in arrivals:
                    voltage, margin_ns = sent.held_at(arrived_ns)
                    self.pub_held.publish(messages.held_voltage_msg(
                        stamp_ns, sequence, voltage if applying else NOT_HELD, margin_ns))

    def io_loop(self) -> None:
        """Receive, publish the newest sample, keep safe outputs fed; on silence send safe datagrams once per period.

        Datagrams that queued up while this thread was held up are all checked and
        counted, but only the newest is published: the loop acts on the present, never
        on a backlog. Composed, a cycle's DDS publishes (its sample, command and voltages, for
        the recorder and other processes) are made once no datagram is waiting, oldest first
        and at most ``MAX_OWED_CYCLES`` cycles late: the next sample's command comes first.
        """
        endpoint, session = self.endpoint, self.session
        assert endpoint is not None
        name_this_thread("hb_io")
        priority, cpus = requested(self.p)
        if priority or cpus != NO_AFFINITY:
            self.diagnostics.thread_settings.append(apply_thread_settings("io", priority, cpus))
        last_send = 0
        timeout = self.period_ns / 1e9
        endpoint.stamp_arrivals()
        owed = self._owed
        while not self._stop.is_set():
            got = endpoint.receive_stamped(0.0 if owed else timeout)
            if owed and (got is None or len(owed) > MAX_OWED_CYCLES * PUBLISHES_PER_CYCLE):
                if not self._published(LINKS.publish_owed, owed):
                    return
                if got is None:
                    continue        # then wait for the next datagram
            now = time.monotonic_ns()
            newest = None
            arrivals: list[tuple[int, int, bool]] = []
            link_times = None
            while got is not None:
                data, source, arrived = got
                now = time.monotonic_ns()
                # the datagram's own arrival, not the batch's start: one drained after a stall of this
                # thread would otherwise date the target's "applying" flag before it was even sent
                sample = session.on_datagram(data, source, arrived)
                if sample is not None:
                    self.superseded += newest is not None
                    newest = sample
                    if self._trace is not None:
                        link_times = (arrived, now, time.monotonic_ns())
                    if self.pub_held is not None:
                        arrivals.append((sample.sequence, arrived, sample.target_applying))
                    self.receive_delay.add(now - arrived, now)
                    self.health.sample(sample.sequence, arrived)
                got = endpoint.receive_stamped(0.0)
            if newest is not None:
                if not self._published(self.publish_sample, newest, now, arrivals, link_times):
                    return
                self.send_command(time.monotonic_ns(), only_if_safe=True)
                last_send = now
            lost = session.check_link(now)
            if lost:
                self.health.reset()     # the link resynchronises: sequence numbers may start afresh
            fault = self._fault_while_armed(now, lost)
            if fault is not None:
                self.trip(fault)
            if not session.link.up(now) and (lost or now - last_send >= self.period_ns):
                self.send_command(now)
                last_send = now
            if lost or fault is not None:
                self.diagnostics.publish()
        if owed and self.context.ok():
            LINKS.publish_owed(owed)    # stopping: what the last cycles still owe goes out

    def _fault_while_armed(self, now: int, lost: bool) -> str | None:
        """Why the armed plant must trip now (link lost, target not applying, loop late), or None."""
        session = self.session
        if not session.gate.armed:
            return None
        if lost:
            return f"link lost: no datagram for {self.p.link_timeout:g} s"
        ignored = session.target_fault(now)
        if ignored is not None:
            return ignored
        return self.health.excess(now) if self.p.loop_health_gate else None

    def trip(self, reason: str) -> None:
        """A fault while armed (I/O thread): safe voltages at once, ``reason`` on /diagnostics (ERROR) and in
        the log, and the node deactivates itself (``act_on_link_loss``)."""
        self.session.gate.disarm()
        self.send_command(time.monotonic_ns())
        self.pub_applied.publish(Bool(data=False))
        self.fault = reason
        self._deactivate_requested = True
        # the executor's side, handed to it once: a timer polling for this woke the executor every 5 ms, and
        # each wake-up held the interpreter for 40 to 250 us (rclpy's EventsExecutor inspects the callback's
        # signature on every call), a sample's command late behind it when the two met (docs/realtime.md)
        executor = self.executor
        if executor is not None:
            executor.create_task(self.act_on_link_loss)

    def _published(self, publish: Callable[..., None], *args: Any) -> bool:
        """Run a publishing step of the I/O thread; False if Ctrl-C invalidated the context meanwhile (stop)."""
        try:
            publish(*args)
        except RuntimeError:            # rclpy's RCLError
            if self.context.ok():
                raise
            return False
        return True

    def on_tolerated_delay(self, msg: UInt32) -> None:
        """The controller's design tolerates this command delay (samples): the gate's bound from now on."""
        if msg.data != self.health.tolerated:
            self.get_logger().info(f"loop-health gate: the design tolerates {msg.data} samples of delay")
        self.health.tolerated = int(msg.data)

    def act_on_link_loss(self) -> None:
        """Executor side of a fault while armed (``trip``): log, report, and drop to inactive."""
        if self._deactivate_requested and self.lifecycle_state == "active":
            self._deactivate_requested = False
            self.get_logger().error(f"{self.fault}: safe voltages sent, deactivating")
            self.trigger_deactivate()

    # -- health -------------------------------------------------------------------
    def links_waiting(self) -> list[str]:
        """Every output matched, the state to the controller, and a valve command arrived. A publisher in
        the graph is not enough: the run would start with the outputs safe ('no command yet') while the
        subscription is not yet matched on the wire, and the paced target would step on with
        the safe datagrams, open loop under the load."""
        return waiting_for(input_waits(self.sub_voltage), output_waits(self, self.pub_state, loop_peer=True),
                           output_waits(self, self.pub_load), output_waits(self, self.pub_pressure),
                           None if self.commands_heard else "a valve command")

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def ready(self) -> tuple[bool, str]:
        """~/ready: links matched and, when active, valve commands forwarded (not safe voltages)."""
        linked, waiting = links_ready(self.links_waiting)()
        if not linked:
            return False, waiting
        if self.lifecycle_state == "active" and self.session.safe_reason:
            return False, f"active but holding safe voltages: {self.session.safe_reason}"
        return True, f"{self.lifecycle_state}, links matched"

    def report(self) -> StatusReport:
        s = self.session
        now = time.monotonic_ns()
        f = s.filter
        state = self.lifecycle_state
        values: dict[str, object] = {
            "lifecycle_state": state, "link_up": s.link.up(now), "links_matched": self.links_matched(),
            "samples": f.accepted, "samples_lost": f.lost, "link_layout_version": self.p.link_layout_version,
            "handshakes": f.handshakes,
            "samples_superseded": self.superseded, "datagrams_rejected": f.rejected_total,
            **f.rejected_values("rejected_"),
            "target_applying": "-" if s.target_applying is None else s.target_applying,
            "target_not_applying_ms": round(s.not_applying_ns(now) / 1e6, 1),
            "last_reject_reason": f.last_reason or "-", "link_losses": s.link_losses,
            "armed": s.gate.armed, "safe_reason": s.safe_reason or "-", "clamped_commands": s.gate.clamped,
            **{f"commands_refused_{k}": n for k, n in s.refused.items()},
            "fault": self.fault or "-", "commands_heard": self.commands_heard, **self.dropped.values("voltage"),
            **self.loop_health_values(now),
            **link_values("voltage", self.sub_voltage),
            # only the latency part: the host runs no cycle of its own, the target sets the pace
            **{k: v for k, v in self.timing.summary().items()
               if k.startswith("latency") or k in ("answered", "late_answers")},
            **{k.replace("latency", "receive_delay"): v for k, v in self.receive_delay.summary(f.accepted, now).items()
               if k.startswith("latency")}}
        steal = self.steal.report(values)
        if self.fault:
            return ERROR, self.fault + "; safe voltages; activate again once the fault is cleared", values
        if state == "unconfigured":
            return WARN, "unconfigured: link closed, outputs not driven", values
        if not s.link.up(now):
            level = ERROR if f.accepted else WARN
            return level, "link down: no datagram from the target, safe voltages", values
        if state == "active" and s.safe_reason in ("stale command", "invalid command"):
            return ERROR, f"{s.safe_reason}: safe voltages", values
        recent_reject = s.last_reject_ns is not None and now - s.last_reject_ns < REJECT_WARN_HOLD_NS
        level = WARN if (recent_reject or self.dropped.total) else OK
        if state == "active":
            # the samples of the last second: each accepted datagram, superseded ones (never answered) included
            late = self.timing.late_loop(self.receive_delay.recent(now)[0]) if s.gate.armed else None
            if late is not None:
                return WARN, f"active: {late}{steal_note(steal)}", values
            return level, "active: forwarding valve commands", values
        refusal = values["arming_refusal"]
        if refusal != "-" and not str(refusal).startswith(NOT_YET):
            return WARN, f"{state}: sensors published, outputs safe; activation would be refused: {refusal}", values
        return level, f"{state}: sensors published, outputs safe", values

    def loop_health_values(self, now: int) -> dict[str, object]:
        """The gate's figures for /diagnostics: the loop's delay over the last loop_health_history."""
        f = self.health.figures(now)
        values: dict[str, object] = {"loop_health_gate": self.p.loop_health_gate,
                                     "tolerated_delay_samples": self.health.tolerated if self.health.tolerated
                                     is not None else "-", "loop_health_trips": self.health.trips,
                                     "activation_refused": self.activation_refused or "-",
                                     "arming_refusal": (self.health.arming_refusal(now, f) if self.p.loop_health_gate
                                                        else None) or "-"}
        if f is not None:
            values.update({"loop_delay_p50_samples": f.p50, "loop_delay_p99_samples": f.p99,
                           "loop_delay_max_samples": f.max, "loop_delay_excess_share": round(f.excess_share, 4),
                           "loop_delay_worst_window_share": round(f.worst_window_share, 4)})
        return values


def main(args: list[str] | None = None) -> int:
    return run_node(HardwarePlant, args)


if __name__ == "__main__":
    raise SystemExit(main())
