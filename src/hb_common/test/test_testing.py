"""The test-support module (hb_common.testing): its waits fail saying what they waited for and what they saw,
and its probe reads a node's /diagnostics reports as hb_common.diagnostics publishes them."""

from __future__ import annotations

import pytest
from hb_common import diagnostics
from hb_common.node_main import make_executor
from hb_common.testing import OK, WARN, DiagnosticsProbe, spin_until, wait_until
from rclpy.node import Node


def test_a_wait_that_times_out_names_what_it_waited_for_and_what_it_saw():
    asked = []
    with pytest.raises(AssertionError, match=r"^timed out after 0.05 s waiting for the moon; seen: the sky$"):
        wait_until(lambda: asked.append(1), "the moon", timeout=0.05, seen=lambda: "the sky")
    assert len(asked) >= 2                  # asked again until the deadline, not once


def test_a_wait_ends_at_the_first_true_answer_without_calling_between_after_it():
    answers = iter([0, "", "yes", "never asked"])
    between = []
    wait_until(lambda: next(answers), "a true answer", between=lambda: between.append(1))
    assert between == [1, 1] and next(answers) == "never asked"


def test_the_probe_reads_a_nodes_reports_typed_and_in_order(context):
    reporter, reader = Node("reporter", context=context), Node("reader", context=context)
    values = {"step": 7, "link_up": True, "latency_us": 12.5, "reason": "-"}
    level = [diagnostics.OK]
    diagnostics.DiagnosticsPublisher(reporter, lambda: (level[0], "running", values), period=0.05)
    probe = DiagnosticsProbe(reader)
    reports = probe.of("/reporter")
    executor = make_executor(context)
    for node in (reporter, reader):
        executor.add_node(node)
    assert reports.latest is None and reports.int_value("step", -1) == -1 and reports.flag("link_up") is None
    spin_until(executor, reports.fresh(), "the first report", seen=lambda: probe)
    assert (reports.level, reports.message) == (OK, "running")
    assert (reports.int_value("step"), reports.flag("link_up"), reports.float_value("latency_us")) == (7, True, 12.5)
    assert reports.value("reason") == "-" and reports.value("absent", "none") == "none"
    with pytest.raises(ValueError, match="reason = '-', not True or False"):
        reports.flag("reason")

    count = reports.count
    level[0], values["step"] = diagnostics.WARN, 8
    spin_until(executor, lambda: reports.holds(lambda s: s.level == WARN), "the WARN report", seen=lambda: probe)
    assert reports.since(count)[-1].values["step"] == "8" and reports.history[0].values["step"] == "7"
    assert "/reporter: level 1 'running'" in str(probe)
    assert probe.of("/nobody").count == 0 and str(probe.of("/nobody")) == "/nobody: no report"
    executor.shutdown()
    for node in (reporter, reader):
        node.destroy_node()
