"""A minimal client of the Foxglove WebSocket protocol (``websockets``), for tests, benchmarks and scripts.

foxglove-sdk 0.30's server speaks the protocol's v1 messages under the subprotocol
``foxglove.sdk.v1``. The client reads in a thread of its own and keeps what the server sent:
server info, channels and services by name, status messages, parameter values by request id,
message data by subscription, service responses by call id. ``decode`` turns a message's CDR
into an object with mcap-ros2-support from the channel's advertised ros2msg schema alone.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
from collections import defaultdict
from typing import Any, Callable

from mcap_ros2._dynamic import generate_dynamic
from websockets.sync.client import connect
from websockets.typing import Subprotocol

SUBPROTOCOL = "foxglove.sdk.v1"

Spin = Callable[[Callable[[], bool], str], None]
"""Runs until a condition holds or fails naming ``what`` (``RigGraph.spin_until``)."""


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now (for a console beside another one)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def decode(channel: dict[str, Any], payload: bytes) -> Any:
    """The message of ``payload`` (CDR), decoded from the channel's own schema."""
    return generate_dynamic(channel["schemaName"], channel["schema"])[channel["schemaName"]](payload)


class FoxgloveClient:
    """The client side of the Foxglove WebSocket protocol, reading in a thread of its own."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout: float = 30.0) -> None:
        self._connection = connect(f"ws://{host}:{port}", subprotocols=[Subprotocol(SUBPROTOCOL)], open_timeout=timeout)
        self.ws = self._connection.__enter__()
        self.changed = threading.Condition()
        self.server_info: dict[str, Any] = {}
        self.channels: dict[str, dict[str, Any]] = {}
        self.services: dict[str, dict[str, Any]] = {}
        self.statuses: list[dict[str, Any]] = []
        self.parameter_values: dict[str, list[dict[str, Any]]] = {}
        self.messages: dict[int, list[tuple[int, bytes]]] = defaultdict(list)
        self.responses: dict[int, dict[str, Any]] = {}
        self._next = 0
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        try:
            while True:
                frame = self.ws.recv()
                with self.changed:
                    if isinstance(frame, str):
                        self._text(json.loads(frame))
                    else:
                        self._binary(frame)
                    self.changed.notify_all()
        except Exception:       # the connection closed under the reader: the test decides what that means
            pass

    def _text(self, msg: dict[str, Any]) -> None:
        op = msg["op"]
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            self.channels.update({c["topic"]: c for c in msg["channels"]})
        elif op == "advertiseServices":
            self.services.update({s["name"]: s for s in msg["services"]})
        elif op == "status":
            self.statuses.append(msg)
        elif op == "parameterValues":
            self.parameter_values[msg.get("id", "")] = msg["parameters"]
        elif op == "serviceCallFailure":
            self.responses[msg["callId"]] = {"failure": msg["message"]}

    def _binary(self, frame: bytes) -> None:
        if frame[0] == 1:       # message data: subscription id, receive time (ns), payload
            sub, stamp = struct.unpack_from("<IQ", frame, 1)
            self.messages[sub].append((stamp, bytes(frame[13:])))
        elif frame[0] == 3:     # service call response: service id, call id, encoding, payload
            _, call, n = struct.unpack_from("<III", frame, 1)
            self.responses[call] = json.loads(frame[13 + n:])

    def wait_for(self, done: Callable[[], bool], what: str, spin: Spin) -> None:
        """Until ``done()``, spinning the runner's graph meanwhile (``RigGraph.spin_until``)."""
        def check() -> bool:
            with self.changed:
                return done()
        spin(check, what)

    def _id(self) -> int:
        self._next += 1
        return self._next

    def subscribe(self, topic: str) -> int:
        sub = self._id()
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sub, "channelId": self.channels[topic]["id"]}]}))
        return sub

    def received(self) -> int:
        """Messages received on every subscription so far."""
        with self.changed:
            return sum(len(m) for m in self.messages.values())

    def get_parameters(self, names: list[str], request: str) -> None:
        """Ask for the parameters ``names`` (Foxglove names: "/sim_plant.seed"; empty: all); the answer is
        ``parameter_values[request]``."""
        self.ws.send(json.dumps({"op": "getParameters", "id": request, "parameterNames": names}))

    def set_parameters(self, values: dict[str, Any], request: str) -> None:
        self.ws.send(json.dumps({"op": "setParameters", "id": request,
                                 "parameters": [{"name": k, "value": v} for k, v in values.items()]}))

    def call(self, service: str) -> int:
        call = self._id()
        encoding = b"json"
        self.ws.send(struct.pack("<BIII", 2, self.services[service]["id"], call, len(encoding)) + encoding + b"{}")
        return call

    def close(self) -> None:
        self._connection.__exit__(None, None, None)
        self._reader.join(5.0)
