"""A record on the I/O target's sample grid, from ``/rig/held_voltage`` (no ROS import).

A loaded host supersedes samples (it publishes only the newest of those that queued up) and its stamps
jitter, so the published topics alone cannot say where a sample sits. ``/rig/held_voltage`` covers every
sample the target took, superseded ones included, with the target's own sample counter and the voltages
the valves held at it. ``target_grid`` lays out one row per target sample from it; ``TargetGrid.place``
puts a published topic's values on those rows and says which rows were measured (the others filled in
by interpolation, for the fits to leave out). Stages 2 and 4 of commissioning read their records so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hb_bag.bag import Series
from hb_sysid.valve_fit import IdentificationError
from numpy.typing import NDArray

__all__ = ["AMBIGUOUS", "NOT_HELD_RUN", "TargetGrid", "target_grid"]

AMBIGUOUS = 400e-6
"""s: a held voltage whose command was sent less than this before the sample arrived may have reached the
target only after it took the sample: two transit times of the link and the target's own lateness in taking
it (on this machine's emulated target 200 us left the fast pole 2 % low, 400 us did not; docs/commissioning.md)"""

NOT_HELD_RUN = 50
"""samples: the longest run at which the valves may not hold the host's voltages in a record (a stale command,
the target's watchdog: those rows are marked, ``host_held``); longer, the host had tripped (its command_timeout,
50 ms at 1 kHz) and the window is refused"""


@dataclass(frozen=True)
class TargetGrid:
    """One row per target sample, ``first`` .. ``first + n - 1`` of its counter."""

    first: int
    """the target's counter at row 0"""
    start: float
    """s, the stamp of row 0"""
    held: NDArray[np.float64]
    """(n, 4) V each valve held at each sample (a sample lost on the link: the one before, as the target does)"""
    margin: NDArray[np.float64]
    """(n,) s between the newest command sent before each sample and the sample's arrival (NaN: not known)"""
    host_held: NDArray[np.bool_]
    """(n,) whether the valves held the host's voltages at each sample (False: the target's own safe ones, a stale
    command or its watchdog, by the sample's flag; ``held`` there is the host's voltage before, a placeholder)"""
    index_of_stamp: dict[float, int]
    """published stamp -> its row (a stamp names the newest sample published with it)"""

    @property
    def n(self) -> int:
        return int(self.held.shape[0])

    @property
    def certain(self) -> NDArray[np.bool_]:
        """(n,) whether what the valves held at each sample is known: the host's voltages (``host_held``), their
        command sent ``AMBIGUOUS`` or more before the sample arrived (a margin not known: not certain)."""
        return self.host_held & (np.nan_to_num(self.margin, nan=-1.0) >= AMBIGUOUS)

    def place(self, stamps: NDArray[np.float64],
              values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """``values`` (one row per stamp of ``stamps``) on the grid: (n, m) values, rows without a published
        sample interpolated, and (n,) whether each row was measured. Stamps off the grid are ignored.

        Raises:
            IdentificationError: no stamp on the grid.
        """
        rows = [(self.index_of_stamp[t], i) for i, t in enumerate(stamps) if t in self.index_of_stamp]
        if not rows:
            raise IdentificationError("no published sample on the target's grid in the window")
        at = np.array([r for r, _ in rows])
        v = np.asarray(values, float).reshape(len(stamps), -1)[[i for _, i in rows]]
        order = np.argsort(at, kind="stable")
        at, v = at[order], v[order]
        grid = np.arange(self.n)
        placed = np.column_stack([np.interp(grid, at, v[:, j]) for j in range(v.shape[1])])
        measured = np.zeros(self.n, dtype=bool)
        measured[at] = True
        return placed, measured


def target_grid(held: Series, begin: float, end: float) -> TargetGrid:
    """The grid of the samples of ``held`` (``/rig/held_voltage``: 4 voltages, counter, margin) stamped in
    [``begin``, ``end``) s.

    Raises:
        IdentificationError: no held voltages in the window, or a run of more than ``NOT_HELD_RUN`` samples in it
            at which the valves did not hold the host's voltages (NaN: a trip, or a host that stopped).
    """
    counter = held.values[:, 4].astype(np.int64)
    order = np.argsort(counter, kind="stable")
    counter, volts, stamps, margin = counter[order], held.values[order, :4], held.stamp[order], held.values[order, 5]
    keep = np.concatenate([[True], np.diff(counter) > 0])
    counter, volts, stamps, margin = counter[keep], volts[keep], stamps[keep], margin[keep]
    inside = (stamps >= begin) & (stamps < end)
    if not inside.any():
        raise IdentificationError(f"no held voltages stamped in [{begin:.3f}, {end:.3f}) s")
    gone = np.isnan(volts[inside, 0])
    if (longest := _longest_run(gone)) > NOT_HELD_RUN:
        raise IdentificationError(f"the valves did not hold the host's voltages for {longest} samples in the "
                                  f"window (a trip?)")
    first, last = int(counter[inside][0]), int(counter[inside][-1])
    n = last - first + 1
    rows = counter[inside] - first
    grid_volts = np.full((n, 4), np.nan)
    grid_volts[rows] = volts[inside]
    grid_margin = np.full(n, np.nan)
    grid_margin[rows] = margin[inside]
    host_held = np.ones(n, bool)
    host_held[rows[gone]] = False
    known = ~np.isnan(grid_volts[:, 0])
    if not known.any():
        raise IdentificationError("the valves held no host voltage in the window")
    filled = np.maximum.accumulate(np.where(known, np.arange(n), -1))
    grid_volts = grid_volts[np.where(filled < 0, np.argmax(known), filled)]     # leading rows: the first known
    newest: dict[float, int] = {}
    for t, c in zip(stamps[inside], rows, strict=True):
        newest[float(t)] = max(int(c), newest.get(float(t), int(c)))
    return TargetGrid(first, float(stamps[inside][0]), grid_volts, grid_margin, host_held, newest)


def _longest_run(flags: NDArray[np.bool_]) -> int:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int), [0]])))
    return int(np.max(edges[1::2] - edges[::2])) if edges.size else 0
