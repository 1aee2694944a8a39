"""Timer callbacks that rclpy's executors call without inspecting them.

On every timer event rclpy's EventsExecutor asks ``inspect.signature`` whether the callback takes a
``TimerInfo``, holding the interpreter meanwhile. With the signature stated the executor thread spends 12
to 65 % less CPU per event of a trivial callback (``python bench/timer_cost.py``). In a
real-time process the loop's thread may wait for the interpreter through all of it (docs/realtime.md,
"Executor timers"). Every timer of the project is made with ``timer_callback``.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

__all__ = ["timer_callback"]

_NO_PARAMETERS = inspect.Signature()


def timer_callback(callback: Callable[[], Any]) -> Callable[[], Any]:
    """``callback`` (no arguments) with its signature stated, so ``inspect.signature`` finds it at once."""
    def call() -> Any:
        return callback()
    call.__signature__ = _NO_PARAMETERS     # type: ignore[attr-defined]
    call.__name__ = call.__qualname__ = getattr(callback, "__name__", "timer_callback")
    return call
