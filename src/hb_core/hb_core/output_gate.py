"""What voltages go to the valves: the gate both the valve driver and the hardware plant apply (no ROS import).

The gate holds the latest valve command and hands out the voltages to send. Safe
voltages (the ones that hold the bias pressure, the passive bearing) go out unless the
gate is armed and the latest command is valid and fresh; every voltage that leaves is
finite and inside [v_min, v_max], whatever was commanded. The hardware plant arms it
with its lifecycle and builds every command datagram from it; the valve driver keeps it
armed and its watchdog is the gate's "stale command".
"""

from __future__ import annotations

import threading

import numpy as np
from hb_model.valve import VoltageRange
from numpy.typing import NDArray

SAFE_REASONS = ("not armed", "no command yet", "stale command", "invalid command", "link lost")


class OutputGate:
    """Armed/safe selection of the valve voltages, thread-safe.

    Args:
        voltage_limits: (v_min, v_max) (V); ValueError unless finite, v_min < v_max.
        safe_voltage: the safe voltage of every valve (V); clipped into the limits.
        n_valves: how many valves (the length of every command).
        command_timeout_ns: a command older than this (steady clock) is stale.
    """

    def __init__(self, voltage_limits: tuple[float, float], safe_voltage: float, command_timeout_ns: int,
                 n_valves: int = 4) -> None:
        self.range = VoltageRange.of(*voltage_limits)
        self.v_min, self.v_max = self.range
        self.safe = self.range.clip(np.full(n_valves, float(safe_voltage)))[0]
        self.command_timeout_ns = command_timeout_ns
        self._lock = threading.Lock()
        self._armed = False
        self._command: NDArray[np.float64] | None = None
        self._command_ns = 0
        self._invalid = False
        self.clamped = 0

    def arm(self) -> None:
        """Forward commands from now on; a command from before arming is never used."""
        with self._lock:
            self._command, self._invalid, self._armed = None, False, True

    def disarm(self) -> None:
        with self._lock:
            self._armed, self._command = False, None

    @property
    def armed(self) -> bool:
        return self._armed

    def command(self, voltage: NDArray[np.float64] | None, now_ns: int) -> None:
        """A new command received at ``now_ns``; None (or any non-finite/wrong-length value) means invalid."""
        v = None if voltage is None else np.asarray(voltage, dtype=float)
        valid = v is not None and v.shape == self.safe.shape and bool(np.isfinite(v).all())
        with self._lock:
            if valid:
                self._command, self._command_ns, self._invalid = v, now_ns, False
            else:                       # safe at once, until the next valid command
                self._command, self._invalid = None, True

    def output(self, now_ns: int, link_up: bool = True) -> tuple[NDArray[np.float64], bool, str]:
        """(voltages (V), armed flag for the datagram, why safe or "").

        The armed flag is set only when the voltages come from a command.
        """
        with self._lock:
            if not link_up:
                reason = "link lost"
            elif not self._armed:
                reason = "not armed"
            elif self._invalid:
                reason = "invalid command"
            elif self._command is None:
                reason = "no command yet"
            elif now_ns - self._command_ns > self.command_timeout_ns:
                reason = "stale command"
            else:
                v, clamped = self.range.clip(self._command)
                self.clamped += clamped
                return v, True, ""
        return self.safe.copy(), False, reason
