"""The rig emulator: the simulated rig behind the I/O target's UDP interface (no ROS import).

``RigEmulator`` plays the real-time I/O target on loopback: a steady-clock 1/T loop
steps the same ``BearingSimulator`` as ``sim_plant``, sends each sample as a
measurement datagram (raw units: the calibration inverted) and applies the latest
valve voltages the host sent. One thread does it all, as on a target: at each deadline
it takes the command datagrams that arrived while it slept, each with the kernel's
arrival stamp, samples, takes those that came meanwhile, packs and sends, then latches
every command whose arrival stamp is before the send (holding back any that came after
it, for the next sample) and steps the rig. The latch is the send, by the stamps: a
command that reached the target before its measurement left must act from that sample,
because the host, which sees only the measurement's arrival, credits it so
(``hb_plant.sent_commands``); a real target does both within microseconds, and this
thread, sharing two cores with the host, may be held up for milliseconds between any two
of its lines. The arrival
stamps give the loop's figures as the target sees them (latency from a measurement
leaving to the command that answers it arriving, and the cycles whose command was not
back in time) without a second Python thread waiting for the interpreter lock.
``FaultInjector`` spoils the measurement stream on demand (drop, delay, duplicate,
corrupt, stop, sensor stuck).

Like a real target it has its own watchdog: without an accepted, armed command for
``command_timeout`` it applies its safe voltages. It receives commands with the host's
rules (``DatagramFilter``, ``PeerBinding``: no handshake rebinds while bound, the
sequence window), and its measurements' flag bit 1 says whether it applies the
host's voltages (the latch: armed, not stale, watchdog not fired).
"""

from __future__ import annotations

import heapq
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from hb_core.run_span import RunSpan
from hb_model.load_profiles import LoadProfile
from numpy.typing import NDArray

from hb_plant.calibration import SensorCalibration, calibration_from_parameters
from hb_plant.config import simulator_from_parameters, step_count
from hb_plant.io_layout import (N_DISPLACEMENT, N_PRESSURE, LinkKey, RawMeasurement, decode_command,
                                encode_measurement, sequence_gap)
from hb_plant.io_link import Address, DatagramFilter, PeerBinding, UdpEndpoint
from hb_plant.link_key import link_key_from_parameters
from hb_plant.simulator import BearingSimulator
from hb_plant.timing import CycleTimer


class StartedLoad:
    """``profile`` on a clock that starts at ``start()`` (no load before): the rig runs before the experiment."""

    def __init__(self, profile: LoadProfile) -> None:
        self.profile = profile
        self.start_time: float | None = None

    def at(self, t: float) -> tuple[float, float]:
        if self.start_time is None:
            return 0.0, 0.0
        return self.profile.at(t - self.start_time)


@dataclass
class FaultSettings:
    kind: str = "none"
    probability: float = 1.0
    delay: float = 0.005
    """s"""
    channel: int = 0


class FaultInjector:
    """Turns one encoded measurement datagram into the datagrams actually sent, with their send times.

    drop: lose it; delay: send it ``delay`` later; duplicate: send it twice; corrupt:
    flip one byte (the CRC then fails); stop: send nothing at all; stuck: the channel
    ``channel`` keeps the value it had when the fault began (applied to the raw sample,
    see ``freeze``). drop, duplicate and corrupt hit a share ``probability`` of datagrams.
    """

    def __init__(self, seed: int = 0) -> None:
        self.settings = FaultSettings()
        self._rng = np.random.default_rng(seed)
        self._stuck_value: float | None = None
        self.injected = 0

    def set(self, settings: FaultSettings) -> None:
        self.settings = settings
        self._stuck_value = None

    def _hit(self) -> bool:
        return self._rng.random() < self.settings.probability

    def freeze(self, channels: NDArray[np.float64]) -> NDArray[np.float64]:
        """Raw channels [displacement (2), pressure (4), load (2)] with the stuck channel held."""
        if self.settings.kind != "stuck":
            return channels
        out = channels.copy()
        if self._stuck_value is None:
            self._stuck_value = float(channels[self.settings.channel])
        out[self.settings.channel] = self._stuck_value
        self.injected += 1
        return out

    def transform(self, data: bytes, now_ns: int) -> list[tuple[int, bytes]]:
        kind = self.settings.kind
        if kind == "stop" or (kind == "drop" and self._hit()):
            self.injected += 1
            return []
        if kind == "delay":
            self.injected += 1
            return [(now_ns + round(self.settings.delay * 1e9), data)]
        if kind == "duplicate" and self._hit():
            self.injected += 1
            return [(now_ns, data), (now_ns, data)]
        if kind == "corrupt" and self._hit():
            self.injected += 1
            i = int(self._rng.integers(len(data)))
            return [(now_ns, data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])]
        return [(now_ns, data)]


@dataclass
class TargetFigures:
    """What the emulated target measured (steady clock, ns)."""

    cycles: int = 0
    missed_deadlines: int = 0
    """loop cycles that started a whole period late (the emulator's own real-time misses)"""
    late_cycles: int = 0
    """cycles whose applied command did not answer the previous sample (host not back in time)"""
    latched_while_sending: int = 0
    """commands that reached the target between the latch before its measurement was built and the measurement's
    send, latched for that sample all the same (a real target does both in the same microseconds; an emulator that
    loses the CPU in between must not act on them a sample later than the host credits)"""
    commands: int = 0
    armed_commands: int = 0
    first_armed_cycle: int | None = None
    """the cycle the first armed command arrived in: the host's loop runs from then on"""
    watchdog_trips: int = 0
    stale_answers: int = 0
    """armed commands answering a sample more than the watchdog timeout old, applied as disarmed"""
    max_voltage: float = -np.inf
    min_voltage: float = np.inf
    peak_eccentricity: float = 0.0
    """the largest shaft eccentricity of the emulated rig so far (m): the truth, not a sensor's reading"""
    fault_began_ns: int | None = None
    """when the last intact sample before the current fault's first spoiled one went out"""
    first_safe_after_fault_ns: int | None = None
    """arrival of the first unarmed command after the fault began"""
    last_answered_sent_ns: int | None = None
    """when the sample the last armed command answered went out"""
    answered_sent_at_fault_ns: int | None = None
    """``last_answered_sent_ns`` at the first unarmed command after the fault: the host's command timeout
    runs from (just after) then, as its link timeout runs from ``fault_began_ns``"""


class OutputWatch:
    """When the valves last went to safe voltages and when back to the host's (steady clock, ns).

    The target's view of a fault: whatever failed upstream (a dead controller, driver or
    host, a lost link), what counts is what the target applies each cycle: the host's armed
    command, or its own safe voltages (no armed command, a stale one, its watchdog). Not the
    voltage's value: a loop resting at zero load commands the safe voltages to the microvolt.
    A driver's watchdog voltages forwarded armed count as the host's (the figure is then the
    later of the two).
    """

    HISTORY = 2000
    """changes kept in ``transitions`` (2 s of a loop flapping every cycle between safe and not)"""
    HANDOVER_CYCLES = 50
    """cycles after the host takes the valves back over which ``handover_step`` is taken"""

    def __init__(self) -> None:
        self.safe: bool | None = None
        self.safe_since_ns: int | None = None
        """first cycle of the current (or last) run of safe cycles"""
        self.host_since_ns: int | None = None
        """first cycle of the current (or last) run of host-chosen voltages"""
        self.safe_episodes = 0
        self._since_handover = self.HANDOVER_CYCLES
        self.transitions: deque[tuple[int, bool]] = deque(maxlen=self.HISTORY)
        """(steady-clock ns, safe) of each change, the newest ``HISTORY``"""
        self.host_runs: deque[list[float]] = deque(maxlen=self.HISTORY)
        """[host_since_ns, handover step, largest step] of each run of host-chosen voltages, the newest
        ``HISTORY``: a fault run takes the hand-over after the resume and the run the fault ended, not
        the last ones (a loop that later flaps would replace them)"""
        self._last: NDArray[np.float64] | None = None

    @property
    def handover_step(self) -> float:
        """Largest change of a valve's voltage between two cycles in the first ``HANDOVER_CYCLES`` after
        the host last took over from safe voltages (V): the bump a resumed controller gives."""
        return self.host_runs[-1][1] if self.host_runs else 0.0

    @property
    def host_step(self) -> float:
        """Largest step between two cycles while the host drove the valves, in the host's run before the
        last safe episode (V): the loop's own activity, against which a hand-over step is a bump or not."""
        k = 1 if self.safe else 2       # the run that episode ended: the last, or the one before the host's current
        return self.host_runs[-k][2] if len(self.host_runs) >= k else 0.0

    def applied(self, voltage: NDArray[np.float64], host_armed: bool, now_ns: int) -> None:
        """The cycle at ``now_ns`` applied ``voltage``: the host's armed command or (not ``host_armed``) safe."""
        safe = not host_armed
        if safe != self.safe:
            self.transitions.append((now_ns, safe))
            if safe:
                self.safe_since_ns = now_ns
                self.safe_episodes += 1
            else:
                self.host_since_ns = now_ns
                self._since_handover = 0
                self.host_runs.append([now_ns, 0.0, 0.0])
            self.safe = safe
        if self._last is not None and self.host_runs:
            step = float(np.max(np.abs(voltage - self._last)))
            run = self.host_runs[-1]
            if not safe:
                run[2] = max(run[2], step)
            if self._since_handover < self.HANDOVER_CYCLES:
                run[1] = max(run[1], step)
                self._since_handover += 1
        self._last = voltage.copy()

    def values(self) -> dict[str, object]:
        return {"output_safe": bool(self.safe), "safe_since_ns": self.safe_since_ns or 0,
                "host_since_ns": self.host_since_ns or 0, "safe_episodes": self.safe_episodes,
                "handover_voltage_step": self.handover_step, "host_voltage_step": self.host_step}


class RigEmulator:
    """The emulated I/O target. ``run`` in a thread; ``stop`` ends it.

    Args:
        sim: the simulated rig (its load profile must be ``load``).
        load: the started-load wrapper of ``sim``'s profile.
        calibration: the sensors' calibration (inverted to produce raw values).
        local: (host, port) the target receives commands on.
        host: (host, port) measurements go to; commands are accepted only from its address.
        command_timeout_ns: target watchdog.
        load_cell: emulate a load cell.
        steps: stop stepping after this many steps since ``start_experiment`` (0: never).
        seed: seed of the fault generator.
        pacing: "realtime": steady 1/T loop with absolute deadlines (a real target);
            "answer": each step waits (at most ``command_timeout``, at least T since the last
            one) for the command answering the last sample, so the emulated rig runs slower
            than the wall clock when the host cannot keep up (docs/hardware.md).
        key: the rig's link key for layout version 2 (HMAC, nonces); None for version 1.
    """

    def __init__(self, sim: BearingSimulator, load: StartedLoad, calibration: SensorCalibration, *,
                 local: Address, host: Address, command_timeout_ns: int, load_cell: bool = True,
                 steps: int = 0, seed: int = 0, pacing: str = "realtime", key: LinkKey | None = None) -> None:
        self.sim, self.load, self.calibration = sim, load, calibration
        self.period_ns = round(sim.period * 1e9)
        self.endpoint = UdpEndpoint(local, host)
        self.key = key
        self.binding = PeerBinding() if key is not None else None
        self.commands = DatagramFilter((host[0], 0), lambda data: decode_command(data, key), lambda c: c.sequence,
                                       binding=self.binding, nonces_of=lambda c: (c.sender_nonce, c.peer_nonce),
                                       period_ns=self.period_ns)
        self.command_timeout_ns = command_timeout_ns
        self.load_cell = load_cell
        self.steps = steps
        self.faults = FaultInjector(seed)
        self.timer = CycleTimer(self.period_ns)
        self.figures = TargetFigures()
        self.safe_voltage = np.full(4, sim.bias_voltage)
        self.output = OutputWatch()
        self.start_step: int | None = None
        self.complete = False
        self.run_span = RunSpan()
        """from ~/start to the experiment's last step"""
        self._held = self.safe_voltage.copy()
        self._held_armed = False
        self._held_answers = -1
        self._last_command_ns: int | None = None
        self._sent_ns: dict[int, int] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._sequence = 0
        self._pending: list[tuple[int, int, bytes]] = []
        self._held_back: deque[tuple[bytes, Address, int]] = deque()
        """commands read while latching that arrived after the sample left: latched from the next sample"""
        self._last_intact_ns = 0
        self.pacing_answer = pacing == "answer"
        self.command_delay = sim.command_delay + (not self.pacing_answer)
        """samples from the sample a command answers to the first it acts on: with pacing realtime the loop
        order adds one (sample and send at the deadline, then step with the voltages latched then)"""
        self._answered = True
        self._awaited = -1
        self._last_cycle_ns = 0
        self.unanswered_cycles = 0

    # -- control from outside -------------------------------------------------------
    def output_history(self) -> dict[str, list[Any]]:
        """``OutputWatch.transitions`` (when the valves went safe and back, steady clock, ns) and
        ``OutputWatch.host_runs``, oldest first."""
        with self._lock:
            return {"transitions": list(self.output.transitions),
                    "host_runs": [list(r) for r in self.output.host_runs]}

    def start_experiment(self) -> None:
        """Start the load profile's clock now (the ~/start service)."""
        with self._lock:
            if self.start_step is None:
                self.start_step = self.sim.step_index
                self.run_span.start()
                self.load.start_time = self.sim.time

    def set_fault(self, settings: FaultSettings) -> None:
        with self._lock:
            self.faults.set(settings)
            self.figures.fault_began_ns = None
            self.figures.first_safe_after_fault_ns = None
            self.figures.answered_sent_at_fault_ns = None

    def stop(self) -> None:
        self._stop.set()

    # -- commands ---------------------------------------------------------------------
    def _take_commands(self, timeout: float, arrived_before: int | None = None) -> int:
        """Every command datagram waiting in the socket (the first awaited up to ``timeout`` s); with
        ``arrived_before`` (monotonic ns) only those that arrived before then, the rest held back for the next
        take. Returns how many were taken."""
        taken = 0
        while self._held_back and (arrived_before is None or self._held_back[0][2] < arrived_before):
            self._on_command(*self._held_back.popleft())
            taken += 1
        got = None if self._held_back else self.endpoint.receive_stamped(timeout)
        while got is not None:
            if arrived_before is not None and got[2] >= arrived_before:
                self._held_back.append(got)
            else:
                self._on_command(*got)
                taken += 1
            got = self.endpoint.receive_stamped(0.0)
        return taken

    def _on_command(self, data: bytes, source: Address, now: int) -> None:
        """One command datagram, ``now`` its arrival (monotonic ns)."""
        with self._lock:
            silent = self._last_command_ns is None or now - self._last_command_ns > self.command_timeout_ns
        if silent:
            self.commands.restart()     # resynchronise: after the watchdog timeout any sequence is taken
        command = self.commands.accept(data, source, now)
        if command is None:
            return
        with self._lock:
            f = self.figures
            f.commands += 1
            v = command.voltage
            f.max_voltage, f.min_voltage = max(f.max_voltage, float(v.max())), min(f.min_voltage, float(v.min()))
            sent = self._sent_ns.pop(command.answers, None)
            if sent is not None and command.armed:
                self.timer.latency.add(now - sent, now)
                f.last_answered_sent_ns = sent
            if command.armed:
                f.armed_commands += 1
                if f.first_armed_cycle is None:
                    f.first_armed_cycle = self.timer.cycles
            elif f.fault_began_ns is not None and f.first_safe_after_fault_ns is None:
                f.first_safe_after_fault_ns = now
                f.answered_sent_at_fault_ns = f.last_answered_sent_ns
            behind = sequence_gap((self._sequence - 1) % 2**32, command.answers)
            stale = command.armed and behind * self.period_ns > self.command_timeout_ns
            f.stale_answers += stale
            if command.armed and not stale and np.all(np.isfinite(v)):
                self._held, self._held_armed = v, True
            else:
                self._held, self._held_armed = self.safe_voltage.copy(), False
            self._held_answers = command.answers
            self._last_command_ns = now
            if command.answers == self._awaited:
                self._answered = True

    # -- the 1/T loop ---------------------------------------------------------------
    def _voltage_for_step(self, now_ns: int, sequence: int) -> NDArray[np.float64]:
        """The voltages latched for the step from sample ``sequence`` on."""
        with self._lock:
            if self._held_armed and (self._last_command_ns is None
                                     or now_ns - self._last_command_ns > self.command_timeout_ns):
                self._held, self._held_armed = self.safe_voltage.copy(), False
                self.figures.watchdog_trips += 1
            if self._held_armed and self._held_answers != (sequence - 1) % 2**32:
                self.figures.late_cycles += 1
            return self._held

    def _channels(self) -> NDArray[np.float64]:
        """Sample the ADCs: every channel in raw units (the slow part of a cycle, done before the latch)."""
        m = self.sim.measure()
        x = self.sim.state
        self.figures.peak_eccentricity = max(self.figures.peak_eccentricity, float(np.hypot(x[0], x[2])))
        c = self.calibration
        w, theta = m.load
        force = np.array([w * np.cos(theta), w * np.sin(theta)]) if self.load_cell else np.zeros(2)
        raw = np.concatenate([c.displacement.to_raw(m.state[[0, 2]]), c.pressure.to_raw(m.pressure),
                              c.load.to_raw(force) if self.load_cell else np.zeros(2)])
        with self._lock:
            return self.faults.freeze(raw)

    def _raw_sample(self, raw: NDArray[np.float64]) -> RawMeasurement:
        """The measurement of the channels ``raw``, with the latch's flag as it is now."""
        # target time = the sample instant on the target's sample clock, k T (the emulated rig's time)
        return RawMeasurement(sequence=self._sequence, target_time_ns=self.sim.step_index * self.period_ns,
                              displacement=raw[:N_DISPLACEMENT],
                              pressure=raw[N_DISPLACEMENT:N_DISPLACEMENT + N_PRESSURE],
                              load=raw[N_DISPLACEMENT + N_PRESSURE:], load_cell=self.load_cell,
                              target_armed=self._held_armed,
                              sender_nonce=self.binding.own if self.binding else 0,
                              peer_nonce=self.binding.echo if self.binding else 0)

    def _send_due(self, now_ns: int) -> None:
        while self._pending and self._pending[0][0] <= now_ns:
            _, _, data = heapq.heappop(self._pending)
            self.endpoint.send(data)

    def _wait_for_cycle(self) -> None:
        """Until the next cycle is due; then every command that arrived meanwhile is taken."""
        if not self.pacing_answer:
            self.timer.wait_for_deadline()
            self._take_commands(0.0)
            return
        give_up = time.monotonic_ns() + self.command_timeout_ns
        while not self._answered and (left := give_up - time.monotonic_ns()) > 0:
            self._take_commands(left / 1e9)
        if not self._answered:
            self.unanswered_cycles += 1
        rest = self._last_cycle_ns + self.period_ns - time.monotonic_ns()
        if rest > 0:
            time.sleep(rest / 1e9)
        self._take_commands(0.0)
        self._last_cycle_ns = time.monotonic_ns()
        self.timer.cycles += 1

    def run(self) -> None:
        self.endpoint.stamp_arrivals()
        self.timer.start()
        first = True
        try:
            while not self._stop.is_set():
                self._wait_for_cycle()
                now = time.monotonic_ns()
                if self.pacing_answer:      # the answer to the last sample is in: step with it, then sample
                    if not first and not self.complete:
                        self._apply(self._voltage_for_step(now, self._sequence), now)
                    self._sample_and_send(now)
                else:   # a real target: sample, latch and send at the deadline, then the latched voltages act
                    channels = self._channels()
                    self._take_commands(0.0)    # those that came while it sampled: the flag of the measurement
                    sequence = self._sequence
                    left_ns = self._sample_and_send(now, channels)
                    # the latch is the send, as on a real target: every command that reached the target before
                    # its measurement left acts from this sample, however long building the datagram took
                    late = self._take_commands(0.0, arrived_before=left_ns)
                    self.figures.latched_while_sending += late
                    voltage = self._voltage_for_step(now, sequence)
                    if not self.complete:
                        self._apply(voltage, now)
                first = False
                self.figures.cycles = self.timer.cycles
                self.figures.missed_deadlines = self.timer.missed_deadlines
                if (self.steps and self.start_step is not None
                        and self.sim.step_index - self.start_step >= self.steps):
                    self.run_span.end()
                    self.complete = True
        finally:
            self._stop.set()
            self.endpoint.close()

    def _apply(self, voltage: NDArray[np.float64], now: int) -> None:
        """The voltages act over the next period: step the rig (with pacing realtime, from this sample on)."""
        self.sim.step(voltage)
        with self._lock:
            self.output.applied(voltage, self._held_armed, now)

    def _sample_and_send(self, now: int, channels: NDArray[np.float64] | None = None) -> int:
        """Send the measurement of ``channels`` (default: sampled now); returns when it was handed to the socket
        (monotonic ns, just before)."""
        data = encode_measurement(self._raw_sample(self._channels() if channels is None else channels), self.key)
        with self._lock:
            out = self.faults.transform(data, now)
            spoiled = not (len(out) == 1 and out[0] == (now, data))
            if not spoiled:
                self._last_intact_ns = now
            elif self.figures.fault_began_ns is None and self._held_armed:
                self.figures.fault_began_ns = self._last_intact_ns   # timed only from armed outputs
            self._sent_ns[self._sequence] = time.monotonic_ns()     # latency counts from the datagram out
            if len(self._sent_ns) > 1000:
                self._sent_ns.pop(next(iter(self._sent_ns)))
            self._awaited = self._sequence
            self._answered = False
        for when, d in out:
            heapq.heappush(self._pending, (when, self._sequence, d))
        left_ns = time.monotonic_ns()
        self._send_due(now)
        self._sequence = (self._sequence + 1) % 2**32
        return left_ns

    def summary(self) -> dict[str, object]:
        """The target's figures for /diagnostics (latencies in us)."""
        with self._lock:
            f = self.figures
            values: dict[str, object] = {
                "cycles": f.cycles, "missed_deadlines": f.missed_deadlines, "late_cycles": f.late_cycles,
                "latched_while_sending": f.latched_while_sending,
                "pacing": "answer" if self.pacing_answer else "realtime",
                "unanswered_cycles": self.unanswered_cycles, "emulated_time": f"{self.sim.time:.6f}",
                "commands": f.commands, "armed_commands": f.armed_commands, "watchdog_trips": f.watchdog_trips,
                "stale_answers": f.stale_answers,
                "commands_rejected": self.commands.rejected_total,
                **self.commands.rejected_values("commands_rejected_"), "host_handshakes": self.commands.handshakes,
                "command_voltage_min": f.min_voltage, "command_voltage_max": f.max_voltage,
                "peak_eccentricity_m": f.peak_eccentricity,
                "fault": self.faults.settings.kind, "faults_injected": self.faults.injected,
                "host_heard": f.commands > 0, "applying_host_voltages": self._held_armed,
                "started": self.start_step is not None, "complete": self.complete,
                "command_delay": self.command_delay,
                "step": self.sim.step_index, **self.output.values()}
            values.update(self.run_span.values())
            # measurement out -> the command computed from it back (bounded: LatencyStats); the share on time
            # counts the cycles since the host first drove the valves (before, nothing is there to answer)
            armed_cycles = f.cycles - f.first_armed_cycle if f.first_armed_cycle is not None else f.cycles
            values.update(self.timer.latency.summary(armed_cycles, time.monotonic_ns()))
            if f.fault_began_ns is not None and f.first_safe_after_fault_ns is not None:
                values["fault_to_safe_ms"] = (f.first_safe_after_fault_ns - f.fault_began_ns) / 1e6
                if f.answered_sent_at_fault_ns is not None:
                    values["last_answered_to_safe_ms"] = (f.first_safe_after_fault_ns
                                                          - f.answered_sent_at_fault_ns) / 1e6
        return values


def emulator_from_parameters(p: Mapping[str, Any], *, local: Address | None = None,
                             host: Address | None = None) -> RigEmulator:
    """The emulator the rig emulator's parameters ``p`` describe (``local``, ``host`` override the addresses).

    Raises:
        ParameterError: a value the model or the calibration refuses.
    """
    started: list[StartedLoad] = []

    def start_later(profile: LoadProfile) -> StartedLoad:
        started.append(StartedLoad(profile))
        return started[0]
    # pacing realtime: the loop order is the one sample of delay (RigEmulator.command_delay), the simulator adds none
    sim = simulator_from_parameters(p, wrap_load=start_later, command_delay=0 if p["pacing"] == "realtime" else None)
    return RigEmulator(sim, started[0], calibration_from_parameters(p),
                       local=local or (p["local_address"], p["local_port"]),
                       host=host or (p["host_address"], p["host_port"]),
                       command_timeout_ns=round(p["command_timeout"] * 1e9), load_cell=p["load_cell"],
                       steps=step_count(p), seed=p["fault_seed"], pacing=p["pacing"],
                       key=link_key_from_parameters(p))
