"""``ros2 run hb_plant sim_plant``: the simulated rig on the rig's topics.

Publishes /bearing/state, /bearing/recess_pressure, /bearing/load (and /clock in
lockstep), consumes /valve/voltage_command. All physics is in ``simulator``; all
timing bookkeeping in ``timing``; this module only wires them to ROS.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from hb_common import messages, qos, topics
from hb_common.clock import ros_now_ns
from hb_core.cpu_steal import StealMeter, steal_note
from hb_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, DropCounter, StatusReport
from hb_common.in_process import LINKS, heard, link_values
from hb_common.node_main import run_node
from hb_common.params import declare_parameters
from hb_common.readiness import ReadinessService, input_waits, links_ready, output_waits, waiting_for
from hb_common.timer_callback import timer_callback
from hb_core.realtime import NO_AFFINITY, apply_thread_settings, name_this_thread, requested
from hb_core.rig_parameters import film_summary
from hb_core.run_span import RunSpan
from hb_msgs.msg import BearingLoad, RecessPressure, ShaftState, ValveVoltage
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters, step_count
from hb_plant.simulator import Measurement
from hb_plant.timing import CycleTimer, LockstepGate


class SimPlant(Node):
    def __init__(self) -> None:
        super().__init__("sim_plant")
        self.p = declare_parameters(self, PLANT_PARAMETERS)
        self.sim = simulator_from_parameters(self.p)
        self.period_ns = round(self.p.control_period * 1e9)
        self.n_steps = step_count(self.p)
        self.lockstep = self.p.timing_mode == "lockstep"
        self.now_ns = ros_now_ns(self)
        self.complete = False
        self.dropped = DropCounter()
        self.ignored_voltages = 0
        self.run_span = RunSpan()
        """from the first sample out to the answer to the last one in (lockstep), or to the last cycle (real time)"""

        self.pub_state = LINKS.publisher(self, ShaftState, topics.STATE, qos.RIG_DATA)
        self.pub_pressure = LINKS.publisher(self, RecessPressure, topics.RECESS_PRESSURE, qos.RIG_DATA)
        self.pub_load = LINKS.publisher(self, BearingLoad, topics.LOAD, qos.RIG_DATA)
        self.sub_voltage = LINKS.subscription(self, ValveVoltage, topics.VOLTAGE_COMMAND, self.on_voltage,
                                              qos.control_input(self.lockstep))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.start_requested = not self.p.wait_for_start
        self._start_event = threading.Event()
        if self.p.wait_for_start:
            self.create_service(Trigger, "~/start", self.on_start)
        if self.lockstep:
            self.pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos.RIG_DATA)
            self.clock_messages = 0
            self._clock_owed_ns: int | None = None
            self.gate = LockstepGate(self.period_ns)
            self.started = False
            self.retransmissions = 0
            self.answers = 0
            self._last_send_ns = 0
            self._sending = False
            self._answered_in_send = False
            self.create_timer(0.01, timer_callback(self.lockstep_watch), clock=steady)
        else:
            self.cycle_timer = CycleTimer(self.period_ns)
            self.steal = StealMeter()       # the hypervisor's share of the CPU, reported beside the loop's
            self._latest_voltage = np.full(4, self.sim.bias_voltage)
            self._latest_answers_ns = -1
            self.stale_voltages = 0
            self._lock = threading.Lock()
            self._stop = threading.Event()
            self.own_thread = self.p.realtime_loop == "thread"
            if self.own_thread:
                self._loop = threading.Thread(target=self.realtime_loop, name="plant_loop", daemon=True)
            else:
                self._tick_timer = self.create_timer(self.p.control_period, timer_callback(self.realtime_tick),
                                                     clock=steady)
        self.diagnostics = DiagnosticsPublisher(self, self.report)
        self.readiness = ReadinessService(self, links_ready(self.links_waiting))
        if not self.lockstep and self.own_thread:
            self._loop.start()
        self.get_logger().info(f"sim_plant: {self.p.timing_mode} at {1.0 / self.p.control_period:g} Hz, "
                               f"load '{self.p.load_profile}', "
                               f"{self.n_steps or 'unbounded'} steps; {film_summary(self.p)}")

    # -- publishing ---------------------------------------------------------------
    def publish_measurement(self, m: Measurement, stamp_ns: int, clock: bool = True) -> None:
        """Publish one sample: the load before the state (the controller pairs them by stamp), the state as
        soon as it can go (it starts the loop's chain), the pressures, which no rig node reads, last.

        In lockstep /clock goes right after the state: a node in another process takes its messages in the
        order sent, and with /clock first its time source's callback came before the state in the controller
        and before the command in the driver, on the chain of every step. After the state, the controller
        takes it once it has answered, the driver while the controller works. Nothing on the chain reads the
        simulated time (a lockstep node's freshness check is off; the driver's 50 ms watchdog does not mind
        one period). With ``clock`` false /clock is owed instead (``publish_owed_clock``)."""
        self.pub_load.publish(messages.load_out(stamp_ns, m.load))
        self.pub_state.publish(messages.state_out(stamp_ns, m.state, with_velocity=self.p.publish_velocity))
        if self.lockstep:
            if clock:
                self.publish_clock(stamp_ns)
            else:
                self._clock_owed_ns = stamp_ns
        if heard(self.pub_pressure):     # composed, read by no node: built only for a reader outside
            self.pub_pressure.publish(messages.pressure_out(stamp_ns, m.pressure))

    # -- lockstep -----------------------------------------------------------------
    def links_waiting(self) -> list[str]:
        """The voltages heard; every output matched to every reader known, the state to the controller."""
        return waiting_for(input_waits(self.sub_voltage), output_waits(self, self.pub_state, loop_peer=True),
                           output_waits(self, self.pub_load), output_waits(self, self.pub_pressure),
                           output_waits(self, self.pub_clock) if self.lockstep else None)

    def links_matched(self) -> bool:
        return not self.links_waiting()

    def on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = True
        response.message = "already running" if self.start_requested else "started"
        LINKS.count_readers()       # composed: the run's first messages reach every reader matched by now
        self.start_requested = True
        self._start_event.set()
        return response

    def lockstep_send(self) -> None:
        """Send the current step's sample; the experiment is complete once the last one is out.

        Composed (in-process links), the answer comes back inside the publish: then the next step is sent
        from here, up to ``lockstep_steps_per_task`` steps, and the batch after that starts as an executor
        task. So the loop never recurses, and the executor's other work (diagnostics, services, other
        processes' messages, the nodes' /clock subscriptions) runs between batches. Each turn of the
        executor costs a good part of a step: the task, and one /clock callback in each node (their
        best-effort depth-1 readers then take only the newest of the batch).

        So composed, with no /clock reader outside this process's nodes (``clock_every_sample``), /clock goes
        out once a batch, after its last sample and with that sample's time: what the nodes here read at the
        executor's turn anyway, without a DDS publish per sample to their time sources (docs/realtime.md,
        "The hot path: which thread does what"). A recorder or any other reader outside gets /clock with
        every sample."""
        every_sample = self.clock_every_sample()
        try:
            for _ in range(self.p.lockstep_steps_per_task):
                step = self.gate.step
                final = bool(self.n_steps) and step >= self.n_steps
                self.complete = final       # before the send: composed, its answer comes back inside it
                self._measurement = self.sim.measure()
                answered = self._send(self._measurement, clock=every_sample)
                if final:
                    self.get_logger().info(f"experiment complete after {step} steps")
                if not answered:
                    return
            self.executor.create_task(self.lockstep_send)
        finally:
            self.publish_owed_clock()

    def clock_every_sample(self) -> bool:
        """Whether /clock goes out with every sample: always in a process of its own (the other nodes read
        it over DDS); composed, while /clock has a reader outside this process's rig nodes."""
        return not LINKS.enabled or LINKS.clock_readers_outside(self.pub_clock) > 0

    def publish_clock(self, stamp_ns: int) -> None:
        self.pub_clock.publish(ClockMsg(clock=messages.ns_to_stamp(stamp_ns)))
        self.clock_messages += 1
        self._clock_owed_ns = None

    def publish_owed_clock(self) -> None:
        """/clock at the time of the last sample sent without it, if any."""
        if self._clock_owed_ns is not None:
            self.publish_clock(self._clock_owed_ns)

    def _send(self, m: Measurement, clock: bool = True) -> bool:
        """Publish one step's sample (with /clock unless ``clock`` is false); True if it was answered inside
        the publish (composed): the caller then sends the next step."""
        self._sending = True
        try:
            with LINKS.chain():     # composed: the DDS publishes follow the whole chain
                self.publish_measurement(m, self.gate.stamp_ns, clock)
        finally:
            self._sending = False
        self._last_send_ns = time.monotonic_ns()
        answered, self._answered_in_send = self._answered_in_send, False
        return answered

    def lockstep_watch(self) -> None:
        """Start once the links are matched (and start was asked for); resend a stalled step."""
        if not self.started:
            if self.start_requested and self.links_matched():
                self.started = True
                self.run_span.start()
                self.lockstep_send()
            return
        stalled_ns = time.monotonic_ns() - self._last_send_ns
        if not self.run_span.ended and stalled_ns > self.p.lockstep_retry_period * 1e9:
            self.retransmissions += 1
            if self._send(self._measurement):
                self.executor.create_task(self.lockstep_send)

    # -- voltage input ------------------------------------------------------------
    def on_voltage(self, msg: ValveVoltage) -> None:
        v, why = messages.voltage_from_msg(msg)
        if v is None:
            self.dropped.drop(why)
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        if self.lockstep:
            if not self.started or self.run_span.ended or not self.gate.accepts(stamp_ns):
                self.ignored_voltages += 1
                return
            self.answers += 1
            if self.complete:       # the answer to the last sample: the run is over, say so at once
                self.run_span.end()
                self.diagnostics.publish()
                return
            self.sim.step(v)
            self.gate.advance()
            if self._sending:       # handed over in process during our own send: lockstep_send goes on
                self._answered_in_send = True
            else:
                self.lockstep_send()
        else:
            with self._lock:
                if stamp_ns < self._latest_answers_ns:      # overtaken by the answer to a newer state
                    self.stale_voltages += 1
                    return
                self._latest_voltage, self._latest_answers_ns = v, stamp_ns
            self.cycle_timer.answered(stamp_ns)

    # -- real time ----------------------------------------------------------------
    def realtime_cycle(self) -> bool:
        """One cycle: step with the latest voltages (not before the first sample), publish; False when done."""
        self.run_span.start()
        if self.cycle_timer.cycles > 1:
            with self._lock:
                v = self._latest_voltage
            self.sim.step(v)
        stamp_ns = self.now_ns()
        self.cycle_timer.published(stamp_ns)
        try:
            with LINKS.chain():         # composed: the DDS publishes follow the answered voltage
                self.publish_measurement(self.sim.measure(), stamp_ns)
        except RuntimeError:            # rclpy's RCLError
            if self.context.ok():
                raise
            return False        # Ctrl-C invalidated the context between two cycles
        if self.n_steps and self.sim.step_index >= self.n_steps:
            self.run_span.end()
            self.complete = True
            self.get_logger().info(f"experiment complete after {self.sim.step_index} steps")
            return False
        return True

    def realtime_loop(self) -> None:
        """realtime_loop 'thread': a steady 1/T loop with absolute deadlines in a thread of its own."""
        ct = self.cycle_timer
        name_this_thread("hb_loop")
        priority, cpus = requested(self.p)
        if priority or cpus != NO_AFFINITY:
            self.diagnostics.thread_settings.append(apply_thread_settings("loop", priority, cpus))
        while not (self.start_requested or self._start_event.wait(0.1)):
            if self._stop.is_set():
                return
        ct.start()
        while not self._stop.is_set():
            ct.wait_for_deadline()
            if not self.realtime_cycle():
                return

    def realtime_tick(self) -> None:
        """realtime_loop 'executor': the cycle as a steady-clock timer of the executor thread."""
        if not self.start_requested or self.complete:
            return
        self.cycle_timer.tick()
        if not self.realtime_cycle():
            self._tick_timer.cancel()

    def destroy_node(self) -> None:
        if not self.lockstep and self.own_thread:
            self._stop.set()
            self._loop.join(timeout=1.0)
        super().destroy_node()

    # -- health -------------------------------------------------------------------
    def report(self) -> StatusReport:
        values: dict[str, object] = {"timing_mode": self.p.timing_mode, "step": self.sim.step_index,
                                     "sim_time": f"{self.sim.time:.6f}", "complete": self.complete,
                                     "links_matched": self.links_matched(),
                                     "ignored_voltages": self.ignored_voltages, "command_delay": self.sim.command_delay,
                                     **self.dropped.values("voltage"), **link_values("voltage", self.sub_voltage)}
        values.update(self.run_span.values())
        level, message = OK, "running"
        if self.lockstep:
            values.update(retransmissions=self.retransmissions, answers=self.answers,
                          clock_messages=self.clock_messages)
            if not self.started:
                level, message = WARN, "waiting for start" if not self.start_requested else "waiting for links"
            elif not self.complete and time.monotonic_ns() - self._last_send_ns > 1e9:
                level, message = ERROR, f"stalled: no voltage command for step {self.gate.step}"
        else:
            values.update(self.cycle_timer.summary(), stale_voltages=self.stale_voltages)
            steal = self.steal.report(values)
            late = None if self.complete or not self.start_requested else self.cycle_timer.late_loop()
            if late is not None:
                level, message = WARN, late + steal_note(steal)
            elif self.cycle_timer.missed_deadlines:
                level, message = WARN, f"{self.cycle_timer.missed_deadlines} missed deadlines"
        if self.complete:
            message = "experiment complete"
        if self.dropped.total:
            level = max(level, WARN)
        return level, message, values


def main(args: list[str] | None = None) -> int:
    return run_node(SimPlant, args)


if __name__ == "__main__":
    raise SystemExit(main())
