"""Command delay: a command computed from the sample at t_k acts only from a later sample (no ROS import).

On the rig the sample of t_k leaves the I/O target at t_k, and the command computed from
it arrives a latency later; the target applies it from its next sample, t_{k+1}: one
sample of delay. ``CommandDelay`` is that transport, d samples long: the command pushed
at step k is the one applied over [t_{k+d}, t_{k+d+1}). d = 0 is the idealised loop in
which a command acts over the very period of the sample it answers.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from hb_model.errors import ParameterError
from numpy.typing import NDArray

MAX_COMMAND_DELAY = 5
"""Largest delay (samples) the plant models."""


class CommandDelay:
    """A FIFO of ``delay`` commands, filled with ``initial`` at start (the voltages already applied).

    Args:
        delay: d (samples), 0..MAX_COMMAND_DELAY.
        initial: the command applied during the first d steps (V, shape (m,)).
    """

    def __init__(self, delay: int, initial: NDArray[np.float64]) -> None:
        if int(delay) != delay or not 0 <= delay <= MAX_COMMAND_DELAY:
            raise ParameterError("command_delay", delay, f"an integer number of samples in [0, {MAX_COMMAND_DELAY}]")
        self.delay = int(delay)
        self._queue: deque[NDArray[np.float64]] = deque(np.array(initial, float) for _ in range(self.delay))

    def push(self, command: NDArray[np.float64]) -> NDArray[np.float64]:
        """Queue ``command`` (the one answering this step's sample); return the one to apply now."""
        if self.delay == 0:
            return command
        self._queue.append(np.array(command, float))
        return self._queue.popleft()
