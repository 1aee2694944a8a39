"""What the valves hold at each sample, as the host can tell it: the newest command sent before the sample
arrived (no ROS import).

The I/O target latches each command as it arrives and applies it from its next sample on
(docs/io_target_protocol.md), so at sample n the valves hold the newest command that reached it before n was
taken. The host sees neither moment; it sees when it sent each command and when each sample arrived, and
takes the newest command sent before sample n arrived, as the loop-health figure does
(``hb_plant.loop_health``): a command sent within the link's two transit times before the arrival may
have reached the target just after n was taken. An identification needs this where the loop's delay
varies (a late host): the command stamped with sample m then acts from m + 1 at one sample and from m + 2
at another, and a fit on the commands alone would see a valve that is not there.
"""

from __future__ import annotations

import threading
from collections import deque

import numpy as np
from numpy.typing import NDArray

__all__ = ["NOT_HELD", "SentCommands"]

NOT_HELD = np.full(4, np.nan)
"""the held voltages of a sample at which the valves did not hold the host's (read-only)"""
NOT_HELD.setflags(write=False)

KEPT = 8
"""commands remembered: more than are ever sent between two samples being read"""


class SentCommands:
    """The last ``KEPT`` commands sent, each with two stamps (ns, the clock of the sample arrival stamps): taken
    before it was built and after its ``sendto`` returned. The datagram left somewhere between the two; a thread
    that loses the CPU or the GIL in between makes that span long, and a sample that arrived within it may or
    may not hold the command: that sample is ambiguous (margin 0), never credited to either command."""

    def __init__(self, n_valves: int = 4) -> None:
        self._sent: deque[list] = deque(maxlen=KEPT)
        """[before_ns, after_ns (None until it went out), voltage (None: safe)] per command, oldest first"""
        self._lock = threading.Lock()
        self._unknown = NOT_HELD if n_valves == NOT_HELD.size else np.full(n_valves, np.nan)

    def sending(self, before_ns: int, voltage: NDArray[np.float64] | None) -> None:
        """A command is being built at ``before_ns``: ``voltage`` armed, None for safe (the target then applies its
        own safe voltages). It counts as sent once ``went_out`` says so."""
        with self._lock:
            self._sent.append([before_ns, None, None if voltage is None else np.array(voltage, dtype=float)])

    def went_out(self, after_ns: int) -> None:
        """The command last begun (``sending``) has left: its ``sendto`` returned before ``after_ns``."""
        with self._lock:
            if self._sent and self._sent[-1][1] is None:
                self._sent[-1][1] = after_ns

    def held_at(self, arrived_ns: int) -> tuple[NDArray[np.float64], int]:
        """(the voltages the valves hold from the sample that arrived at ``arrived_ns``: the newest command that had
        left before then, NaN for a safe one or none known; ns from its leaving to the arrival, -1 for none, 0
        when a newer command was already being sent at the arrival: which one the sample holds is not known)."""
        with self._lock:
            newer_under_way = False
            for before_ns, after_ns, voltage in reversed(self._sent):
                if after_ns is not None and after_ns < arrived_ns:
                    held = self._unknown if voltage is None else voltage
                    return held, 0 if newer_under_way else arrived_ns - after_ns
                newer_under_way = newer_under_way or before_ns < arrived_ns
        return self._unknown, -1
