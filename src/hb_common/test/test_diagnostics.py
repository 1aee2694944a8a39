"""hb_common.diagnostics: a report hands the interpreter over often while it runs, and not after."""

from __future__ import annotations

import sys

import pytest
from hb_common import diagnostics
from hb_core.realtime import HANDOVER_INTERVAL
from rclpy.node import Node


def test_a_report_runs_with_the_interpreter_handed_over_often_and_the_interval_is_restored(context):
    """A report holds the interpreter for 0.5 to 2 ms; at CPython's 5 ms switch interval a loop thread of the
    same process would wait for all of it. Within the report the interval is HANDOVER_INTERVAL, after it again
    what it was, also when the report raises."""
    node = Node("reporter", context=context)
    seen: list[float] = []

    def report() -> diagnostics.StatusReport:
        seen.append(sys.getswitchinterval())
        if len(seen) == 2:
            raise RuntimeError("a report that fails")
        return diagnostics.OK, "running", {"step": 1}

    before = sys.getswitchinterval()
    assert before > HANDOVER_INTERVAL
    publisher = diagnostics.DiagnosticsPublisher(node, report, period=60.0)
    publisher.publish()
    assert seen == [pytest.approx(HANDOVER_INTERVAL)] and sys.getswitchinterval() == before
    with pytest.raises(RuntimeError, match="a report that fails"):
        publisher.publish()
    assert seen == [pytest.approx(HANDOVER_INTERVAL)] * 2 and sys.getswitchinterval() == before
    node.destroy_node()
