"""hb_common.timer_callback: a timer callback whose signature the executor reads at once, still called by rclpy's
executors as before; every timer of the project is made with it."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest
from hb_common.node_main import make_executor
from hb_common.timer_callback import timer_callback
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

SRC = Path(__file__).resolve().parents[2]


def test_the_wrapped_callback_calls_through_with_its_signature_stated():
    calls = []

    def tick():
        calls.append(1)
        return 7

    wrapped = timer_callback(tick)
    assert wrapped() == 7 and calls == [1]
    assert wrapped.__name__ == "tick"
    signature = inspect.signature(wrapped)
    assert signature is wrapped.__signature__ and not signature.parameters     # the stated one, no TimerInfo


@pytest.mark.parametrize("executor_kind", ["events", "single"])
def test_both_executors_fire_it_without_a_timer_info(context, executor_kind):
    node = Node(f"timer_callback_{executor_kind}", context=context)
    executor = make_executor(context) if executor_kind == "events" else SingleThreadedExecutor(context=context)
    fired: list[int] = []
    done = Future()

    def tick():
        fired.append(1)
        if len(fired) == 3:
            done.set_result(True)

    try:
        node.create_timer(0.001, timer_callback(tick))
        executor.add_node(node)
        executor.spin_until_future_complete(done, timeout_sec=10.0)
        assert done.done() and len(fired) >= 3
    finally:
        executor.shutdown()
        node.destroy_node()


def _timer_calls(tree: ast.AST) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
            and n.func.attr == "create_timer"]


def test_every_timer_of_the_project_is_made_with_timer_callback():
    found, bare = 0, []
    for path in sorted(SRC.glob("hb_*/hb_*/**/*.py")):
        for call in _timer_calls(ast.parse(path.read_text())):
            found += 1
            callback = call.args[1] if len(call.args) > 1 else None
            if not (isinstance(callback, ast.Call) and getattr(callback.func, "id", None) == "timer_callback"):
                bare.append(f"{path.relative_to(SRC)}:{call.lineno}")
    assert found >= 10, found           # the scan sees the project's timers
    assert not bare, bare
