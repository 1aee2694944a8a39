"""The runner's repeated service call over real DDS: a reply slower than the re-ask interval is still taken.

``RepeatedCall`` keeps its earlier asks pending when it asks again, so the reply to any of them answers
the call: a server slower than ``REASK_AFTER`` is answered, not asked again for ever.
"""

from __future__ import annotations

import pytest
import threading
import time

from hb_common.node_main import make_executor
from hb_common.testing import spin_until
from hb_experiments.graph_run import RepeatedCall
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

SLOW_REPLY = 1.5 * RepeatedCall.REASK_AFTER


@pytest.mark.slow
def test_a_reply_later_than_the_reask_interval_answers_the_call(context):
    server = Node("slow_server", context=context)
    asks: list[float] = []

    def answer(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        asks.append(time.monotonic())
        time.sleep(SLOW_REPLY)          # the slow server this test is about, not a wait for something
        response.success, response.message = True, f"answer to ask {len(asks)}"
        return response
    server.create_service(Trigger, "~/slow", answer)
    # the server's own thread: a SingleThreadedExecutor (two EventsExecutors of one process in two threads
    # deadlocked here: the one thread's send waits on the other's event queue, which waits for the GIL)
    server_executor = SingleThreadedExecutor(context=context)
    server_executor.add_node(server)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            server_executor.spin_once(timeout_sec=0.05)
    serving = threading.Thread(target=serve, daemon=True)
    serving.start()

    client_node = Node("asker", context=context)
    executor = make_executor(context)
    executor.add_node(client_node)
    call = RepeatedCall(client_node.create_client(Trigger, "/slow_server/slow"), Trigger.Request())
    replies: list[Trigger.Response] = []

    def answered() -> bool:
        reply = call.poll()
        if reply is not None:
            replies.append(reply)
        return bool(replies)
    spin_until(executor, answered, "an answer to the slow call", 20 * SLOW_REPLY, seen=lambda: f"{call.asks} asks")
    (response,) = replies
    # the first ask's reply came after the second ask went out, and it is the one taken
    assert call.asks >= 2 and response.success and response.message == "answer to ask 1"
    assert not call.pending
    stop.set()                          # the server ends its current answer, then stops
    serving.join(timeout=5 * SLOW_REPLY)
    assert not serving.is_alive()
