"""A rig process whose teardown hangs ends itself (``hb_common.node_main.TEARDOWN_LIMIT``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

STUCK_NODE = '''
import threading

from hb_common.node_main import run_node
from rclpy.node import Node


class StuckAtTeardown(Node):
    """Stands in for a middleware teardown that never returns (Fast DDS spinning in rmw_destroy_node,
    seen once in CI), which cannot be produced on demand."""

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


raise SystemExit(run_node(StuckAtTeardown))
'''


def test_a_teardown_that_hangs_ends_the_process_with_every_threads_traceback():
    env = dict(os.environ, HB_TEARDOWN_LIMIT="1.0")
    process = subprocess.Popen([sys.executable, "-c", STUCK_NODE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env)
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "spinning"
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 1, stderr
    assert "Timeout (0:00:01)!" in stderr and "in destroy_node" in stderr, stderr
