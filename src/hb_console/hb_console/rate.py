"""What keeps the console off the loop's back: per-topic rate limits and a bounded send queue (no ROS).

The console's subscription callbacks only decide (``RateLimiter.admit``, a comparison) and
append raw CDR to the ``SendQueue``; a thread of the console's own sends from it. A client
that cannot keep up fills the queue, and then the oldest message is dropped and counted:
nothing ever waits for a client.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Generic, Mapping, Sequence, TypeVar

from hb_model.errors import ParameterError

NS_PER_S = 1_000_000_000
RATE_LIMITS_PARAMETER = "topic_rate_limits"


def parse_rate_limits(entries: Sequence[str], default: float) -> dict[str, float]:
    """``["/bearing/state:200", "/diagnostics:0"]`` -> {topic: Hz}; 0 means every message.

    Raises:
        ParameterError: an entry that is not ``topic:rate`` with a finite rate >= 0 (names the entry).
    """
    if not (math.isfinite(default) and default >= 0.0):
        raise ParameterError("rate_limit", default, "a finite rate >= 0 Hz (0: every message)")
    out: dict[str, float] = {}
    for entry in entries:
        if not entry:
            continue
        topic, sep, rate = entry.rpartition(":")
        try:
            hz = float(rate)
        except ValueError:
            hz = math.nan
        if not sep or not topic or not math.isfinite(hz) or hz < 0.0:
            raise ParameterError(RATE_LIMITS_PARAMETER, entry,
                                 "entries 'topic:rate' with a finite rate >= 0 Hz (0: every message)")
        out[topic] = hz
    return out


class RateLimiter:
    """At most ``rate`` messages a second per topic (wall time of arrival); 0 lets every message through.

    A message is admitted when at least 1/rate has passed since the last admitted one of its
    topic: a 1 kHz topic limited to 100 Hz keeps every tenth message or so, evenly in time.
    """

    def __init__(self, limits: Mapping[str, float], default: float) -> None:
        self._period_ns = {t: (int(NS_PER_S / r) if r > 0 else 0) for t, r in limits.items()}
        self._default_ns = int(NS_PER_S / default) if default > 0 else 0
        self._last: dict[str, int] = {}
        self.admitted: dict[str, int] = {}
        self.limited: dict[str, int] = {}

    def period_ns(self, topic: str) -> int:
        return self._period_ns.get(topic, self._default_ns)

    def admit(self, topic: str, now_ns: int) -> bool:
        period = self.period_ns(topic)
        last = self._last.get(topic)
        if period and last is not None and now_ns - last < period:
            self.limited[topic] = self.limited.get(topic, 0) + 1
            return False
        self._last[topic] = now_ns
        self.admitted[topic] = self.admitted.get(topic, 0) + 1
        return True


T = TypeVar("T")


class SendQueue(Generic[T]):
    """A bounded FIFO between the subscription callbacks and the sending thread.

    ``put`` never blocks: when the queue is full the oldest item is dropped and counted.
    ``get`` waits up to ``timeout`` s for an item (None when none came or the queue is closed).
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ParameterError("queue_capacity", capacity, "at least 1 message")
        self._items: deque[T] = deque()
        self._capacity = capacity
        self._ready = threading.Condition()
        self._closed = False
        self.dropped = 0
        self.put_count = 0

    def put(self, item: T) -> None:
        with self._ready:
            if len(self._items) >= self._capacity:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self.put_count += 1
            self._ready.notify()

    def get(self, timeout: float) -> T | None:
        with self._ready:
            if not self._items and not self._closed:
                self._ready.wait(timeout)
            return self._items.popleft() if self._items else None

    def close(self) -> None:
        with self._ready:
            self._closed = True
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._items)
