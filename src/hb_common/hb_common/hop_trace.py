"""Per-hop timing of the control path, for bench/hop_budget.py: ``HB_HOP_TRACE=<folder>`` (off by default).

With the variable set, the control path's endpoints in one-node processes (``hb_common.rig_wire``)
stamp each step on ``CLOCK_MONOTONIC`` (``hb_core.hop_budget``: arrived, deserialised, publish
called, serialised, sent), keyed by the sample's header stamp, in one bounded log per process
(``EventLog``). When the process ends the log goes to ``<folder>/<node>-<pid>.npz``. A measurement
of the same code, never a deployment setting: the stamps cost a few microseconds a message.
"""

from __future__ import annotations

import atexit
import os
import threading
from pathlib import Path

from hb_core.hop_budget import EventLog
from rclpy.node import Node

ENVIRONMENT = "HB_HOP_TRACE"

_log: EventLog | None = None
_lock = threading.Lock()


def folder() -> Path | None:
    """Where traced processes write their logs, or None (not traced)."""
    value = os.environ.get(ENVIRONMENT)
    return Path(value) if value else None


def process_log(node: Node) -> EventLog | None:
    """This process's log (None: not traced), made on first use and written at exit, named after ``node``."""
    global _log
    out = folder()
    if out is None:
        return None
    if _log is None:
        log = _log = EventLog()
        path = out / f"{node.get_name()}-{os.getpid()}.npz"
        atexit.register(lambda: log.save(path))
    return _log


def add(log: EventLog, stamp_ns: int, topic: int, *events: tuple[int, int]) -> None:
    """Stamp ``events`` ((event, time ns), ...) of one message."""
    with _lock:     # the plant's loop thread and the executor thread both stamp
        for event, t_ns in events:
            log.add(stamp_ns, topic, event, t_ns)
