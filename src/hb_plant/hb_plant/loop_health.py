"""The control loop's delay as the I/O target applies it, and the gate on it (no ROS import).

The target latches each command as it arrives and applies it from its next sample on
(docs/io_target_protocol.md). So at sample n the valves hold the newest command that
reached the target before n was taken; if that command answers sample m, the loop acts
on n with **delay n - m samples**: 1 when every command is back within the period, more
when the chain is late, growing by one a sample while it is stalled.

``LoopHealth`` measures that delay for every accepted sample from the host's side: a
sample's time is the kernel's arrival stamp of its datagram, a command's the moment the
hardware plant hands it to the socket (or, while the outputs are safe, would). Both ends'
transit times are left out, so the figure is low by at most the link's one-way times
(tens of microseconds on a direct link): a command sent just before a sample arrives may
reach the target just after it was taken.

The gate compares it with the delay the active design tolerates (the largest command
delay, over the uncertainty set of docs/robustness.md, at which the loop stays stable;
the controller publishes it):

- **arming** is allowed only once the loop has been watched for half of ``history_ns``,
  and if, over the last ``history_ns``, at least ``ARM_SHARE`` of the samples had a delay
  within the tolerated one and no window of ``window_ns`` was in excess (below);
- **while armed**, a window of ``window_ns`` in which more than ``excess_share`` of the
  samples had a delay beyond the tolerated one, while commands kept coming, is a sustained
  excess: the plant trips. (A chain that stops answering is the stale-command case: the
  plant holds safe voltages until fresh commands come, and resumes.)
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from hb_plant.io_layout import SEQUENCE_MODULUS

ARM_SHARE = 0.95
"""Share of the samples of the history that must have a tolerated delay for arming: a late sample now and then
is a disturbance the loop rides out; what destabilises it is a run of them (the window criterion)."""

ALIVE_SHARE = 0.25
"""Commands per sample, over a window, below which the chain counts as stopped rather than late (``excess``)."""

NOT_YET = "not enough loop history"
"""How ``arming_refusal`` begins while the history is still filling (wait, rather than a late loop)."""

NO_TOLERANCE = "the controller has not published its tolerated delay"
"""How ``arming_refusal`` begins before the controller's design said what it tolerates."""

LATE = "the loop is late for this design"
"""How ``arming_refusal`` begins when the loop's delay refuses arming (the host is late, not the rig wrong)."""



@dataclass(frozen=True)
class HealthFigures:
    """The loop's delay over a span, in samples (p50, p99, max), the share beyond the tolerated delay."""

    samples: int
    p50: float
    p99: float
    max: float
    excess_share: float
    worst_window_share: float
    """the largest share in excess over any window of the span (the trip criterion's figure)"""

    def describe(self) -> str:
        return (f"delay p50 {self.p50:g}, p99 {self.p99:g}, max {self.max:g} samples over {self.samples} samples; "
                f"{100 * self.excess_share:.1f} % beyond the tolerated delay, up to "
                f"{100 * self.worst_window_share:.0f} % in one window")


class LoopHealth:
    """Per-sample loop delay and the arming / tripping gate.

    Args:
        period_ns: the control period T (ns).
        window_ns: the span of a sustained excess (ns).
        excess_share: share of a window's samples beyond the tolerated delay that is an excess.
        history_ns: the span arming looks back over (ns).
    """

    def __init__(self, period_ns: int, window_ns: int, excess_share: float, history_ns: int) -> None:
        self.period_ns = period_ns
        self.window = max(1, round(window_ns / period_ns))
        self.excess_share = excess_share
        self.history = max(self.window, round(history_ns / period_ns))
        self._commands: deque[tuple[int, int]] = deque(maxlen=2 * self.window)
        """(time sent, sequence answered) of the latest commands, oldest first"""
        self._delays: deque[int] = deque(maxlen=self.history)
        self._times: deque[int] = deque(maxlen=self.history)
        self._recent: deque[bool] = deque(maxlen=self.window)
        """whether each of the last ``window`` samples was beyond the tolerated delay"""
        self._beyond = 0
        """how many of ``_recent`` are (a running count: the check runs every sample)"""
        self._tolerated: int | None = None
        self._first: int | None = None
        """the first sample watched since the last reset"""
        self.trips = 0
        self._lock = threading.Lock()
        """commands come in the executor's thread, samples in the I/O thread, figures in the executor's"""

    @property
    def tolerated(self) -> int | None:
        """The active design's tolerated delay (samples); None until the controller said."""
        return self._tolerated

    @tolerated.setter
    def tolerated(self, samples: int | None) -> None:
        with self._lock:
            self._tolerated = samples
            recent = list(self._delays)[-self.window:]
            self._recent = deque((samples is not None and d > samples for d in recent), maxlen=self.window)
            self._beyond = sum(self._recent)

    def command(self, answers: int, sent_ns: int) -> None:
        """A command answering sample ``answers`` left (or, with safe outputs, would have left) at ``sent_ns``."""
        with self._lock:
            self._commands.append((sent_ns, answers))

    def sample(self, sequence: int, arrived_ns: int) -> int:
        """Sample ``sequence`` arrived at ``arrived_ns``; returns its delay (samples) and keeps it."""
        with self._lock:
            return self._sample(sequence, arrived_ns)

    def _sample(self, sequence: int, arrived_ns: int) -> int:
        answered = None
        for sent, answers in reversed(self._commands):
            if sent < arrived_ns:
                answered = answers
                break
        if self._first is None:
            self._first = sequence
        # before any answer: the samples waited since the watch began, as if the one before it had been answered
        delay = (sequence - (self._first - 1 if answered is None else answered)) % SEQUENCE_MODULUS
        self._delays.append(delay)
        self._times.append(arrived_ns)
        beyond = self._tolerated is not None and delay > self._tolerated
        if len(self._recent) == self.window:
            self._beyond -= self._recent[0]
        self._recent.append(beyond)
        self._beyond += beyond
        return delay

    def reset(self) -> None:
        """Forget the history (a new connection: its sequence numbers start afresh)."""
        with self._lock:
            self._commands.clear()
            self._delays.clear()
            self._times.clear()
            self._recent.clear()
            self._beyond = 0
            self._first = None

    def figures(self, now_ns: int, span_ns: int | None = None) -> HealthFigures | None:
        """The figures of the samples that arrived within ``span_ns`` (default: the whole history) before
        ``now_ns``; None without any sample or without a tolerated delay to compare with."""
        with self._lock:
            tolerated = self._tolerated
            if tolerated is None or not self._delays:
                return None
            times = np.fromiter(self._times, np.int64, len(self._times))
            delays = np.fromiter(self._delays, np.int64, len(self._delays))
        span = self.history * self.period_ns if span_ns is None else span_ns
        d = delays[times > now_ns - span]
        if d.size == 0:
            return None
        beyond = d > tolerated
        w = min(self.window, d.size)
        # each window's count as a difference of running sums: exact on integers, a fraction of a convolution's cost
        # (the report runs in the executor's thread, and holds up the loop's thread for as long as it runs)
        counts = np.concatenate(([0], np.cumsum(beyond)))
        worst = float((counts[w:] - counts[:-w]).max()) / w
        p50, p99 = np.percentile(d, (50, 99))
        return HealthFigures(samples=int(d.size), p50=float(p50), p99=float(p99), max=float(d.max()),
                             excess_share=float(beyond.mean()), worst_window_share=worst)

    def arming_refusal(self, now_ns: int, figures: HealthFigures | None = None) -> str | None:
        """Why arming must be refused now, or None if the loop's delay allows it. ``figures``: this moment's
        ``figures(now_ns)``, where the caller has them already (a report: once, not twice)."""
        if self.tolerated is None:
            return f"{NO_TOLERANCE} (/controller/tolerated_delay)"
        with self._lock:
            watched_ns = now_ns - self._times[0] if self._times else 0
        f = self.figures(now_ns) if figures is None else figures
        need_ns = self.history * self.period_ns // 2
        if f is None or watched_ns < need_ns:
            return f"{NOT_YET}: the loop watched for {watched_ns / 1e9:.2f} s, {need_ns / 1e9:g} s needed"
        if 1.0 - f.excess_share < ARM_SHARE or f.worst_window_share > self.excess_share:
            return f"{LATE} (tolerated delay {self.tolerated} samples): {f.describe()}"
        return None

    def excess(self, now_ns: int) -> str | None:
        """While armed: the reason to trip if the last window of samples was in sustained excess while the chain
        kept answering (at least ``ALIVE_SHARE`` of a window's samples' worth of commands in the window's span),
        else None. A chain that stopped answering is not a late loop: its commands age, and the plant holds
        safe voltages until fresh ones come (``command_timeout``)."""
        with self._lock:
            if self._tolerated is None or len(self._recent) < self.window or \
                    self._beyond <= self.excess_share * self.window:
                return None
            since = now_ns - self.window * self.period_ns
            answers = sum(sent > since for sent, _ in self._commands)
            if answers < ALIVE_SHARE * self.window:
                return None
            self.trips += 1
            worst = max(list(self._delays)[-self.window:])
        return (f"loop late: {self._beyond} of the last {self.window} samples had a delay beyond the "
                f"{self._tolerated} samples the design tolerates (max {worst})")
