"""A rig process whose teardown hangs ends itself (``hb_common.node_main.TEARDOWN_LIMIT``)."""

from __future__ import annotations

import pytest
import signal
import subprocess
import sys
import time

from hb_common.node_main import TEARDOWN_LIMIT

LIMIT = 1.0
"""The limit the stuck process runs with (s), set in that process: the shipped 10 s would make the test slow."""

STUCK_NODE = f'''
import threading

from hb_common import node_main
from rclpy.node import Node

node_main.TEARDOWN_LIMIT = {LIMIT}


class StuckAtTeardown(Node):
    """Stands in for a middleware teardown that never returns (Fast DDS spinning in rmw_destroy_node),
    which cannot be produced on demand."""

    def __init__(self):
        super().__init__("stuck_at_teardown")
        self.said = False
        self.create_timer(0.01, self.say_spinning)

    def say_spinning(self):
        if not self.said:
            self.said = True
            print("spinning", flush=True)

    def destroy_node(self):
        threading.Event().wait()


raise SystemExit(node_main.run_node(StuckAtTeardown))
'''


@pytest.mark.slow
def test_a_teardown_that_hangs_ends_the_process_with_every_threads_traceback():
    process = subprocess.Popen([sys.executable, "-c", STUCK_NODE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "spinning"
        asked = time.monotonic()
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
        took = time.monotonic() - asked
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, stderr
    assert "Timeout (0:00:01)!" in stderr and "in destroy_node" in stderr, stderr
    # ended by the limit it was given: not before, and well before the shipped one
    assert LIMIT <= took < TEARDOWN_LIMIT, took
