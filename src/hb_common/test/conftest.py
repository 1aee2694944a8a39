"""Fixtures of hb_common's graph tests: a context of their own, and spinning until a condition holds."""

import time

import pytest
import rclpy


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def _spin_until(executor, condition, what: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.05)


@pytest.fixture
def spin_until():
    """``spin_until(executor, condition, what)``: spin until ``condition()``; fails naming ``what`` after 10 s."""
    return _spin_until
