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
    """The last ``KEPT`` commands sent, with their send times (ns, the clock of the sample arrival stamps)."""

    def __init__(self, n_valves: int = 4) -> None:
        self._sent: deque[tuple[int, NDArray[np.float64] | None]] = deque(maxlen=KEPT)
        self._lock = threading.Lock()
        self._unknown = NOT_HELD if n_valves == NOT_HELD.size else np.full(n_valves, np.nan)

    def sent(self, sent_ns: int, voltage: NDArray[np.float64] | None) -> None:
        """A command went out at ``sent_ns``: ``voltage`` armed, None for safe (the target then applies its own
        safe voltages)."""
        with self._lock:
            self._sent.append((sent_ns, None if voltage is None else np.array(voltage, dtype=float)))

    def held_at(self, arrived_ns: int) -> tuple[NDArray[np.float64], int]:
        """(the voltages the valves hold from the sample that arrived at ``arrived_ns``: the newest command sent
        before then, NaN for a safe one or none known; ns from its sending to the arrival, -1 for none)."""
        with self._lock:
            for sent_ns, voltage in reversed(self._sent):
                if sent_ns < arrived_ns:
                    return (self._unknown if voltage is None else voltage), arrived_ns - sent_ns
        return self._unknown, -1
