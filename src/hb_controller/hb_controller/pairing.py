"""Pairing the state and the load measured at the same instant (no ROS import).

The plant publishes the state and the load of sample k with the same stamp on two
topics, which may arrive in either order. With load feedforward the control law
needs both, so the controller computes sample k only when both halves are in.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Generic, TypeVar

S = TypeVar("S")
L = TypeVar("L")


class StampPairer(Generic[S, L]):
    """Exact-stamp pairing of two streams, keeping at most ``depth`` unpaired items each."""

    def __init__(self, depth: int = 100) -> None:
        self.depth = depth
        self._states: OrderedDict[int, S] = OrderedDict()
        self._loads: OrderedDict[int, L] = OrderedDict()

    @staticmethod
    def _put(store: OrderedDict, stamp_ns: int, item: object, depth: int) -> None:
        store[stamp_ns] = item
        while len(store) > depth:
            store.popitem(last=False)

    def add_state(self, stamp_ns: int, state: S) -> tuple[S, L] | None:
        """Offer a state; return (state, load) if its load is already in."""
        if stamp_ns in self._loads:
            return state, self._loads.pop(stamp_ns)
        self._put(self._states, stamp_ns, state, self.depth)
        return None

    def add_load(self, stamp_ns: int, load: L) -> tuple[S, L] | None:
        """Offer a load; return (state, load) if its state is already in."""
        if stamp_ns in self._states:
            return self._states.pop(stamp_ns), load
        self._put(self._loads, stamp_ns, load, self.depth)
        return None
