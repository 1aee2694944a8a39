"""rosbag2 bags of the rig: types, writing raw CDR, reading back to arrays (no ROS import).

Bags are MCAP with rosbag2 metadata version 9 (what ``ros2 bag info/play`` read on
Jazzy and newer), written and read with rosbags. The hb_msgs definitions are taken
from the installed ``share/hb_msgs/msg/*.msg``, the standard ones from rosbags' Kilted
type store, so the bag carries every definition a reader needs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Sequence

import numpy as np
from ament_index_python.packages import get_package_share_directory
from hb_common import topics
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

NS_PER_S = 1_000_000_000

# The rig topics as a bag in the root namespace names them.
STATE, PRESSURE, LOAD = (f"/{t}" for t in (topics.STATE, topics.RECESS_PRESSURE, topics.LOAD))
COMMAND, VOLTAGE = (f"/{t}" for t in (topics.PRESSURE_COMMAND, topics.VOLTAGE_COMMAND))
HELD = f"/{topics.HELD_VOLTAGE}"


class BagError(ValueError):
    """A bag that cannot be written or read as asked."""


def rig_typestore() -> Typestore:
    """Kilted's standard types plus hb_msgs, read from its installed .msg files."""
    store = get_typestore(Stores.ROS2_KILTED)
    msg_dir = Path(get_package_share_directory("hb_msgs")) / "msg"
    types = {}
    for path in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"hb_msgs/msg/{path.stem}"))
    store.register(types)
    return store


CLOSING_RESERVE = 256 * 1024
"""Free space kept for closing the bag (summary, metadata.yaml), bytes."""
CHECK_EVERY = 64 * 1024
"""bytes the open chunk may grow between two checks of the free space"""


def bytes_to_close(pending: int) -> int:
    """The most closing the bag can write with ``pending`` bytes in its open chunk: the chunk, its message
    index (16 bytes a message, against at least 31 of each message's record: less than the chunk) and the
    summary and metadata.yaml (``CLOSING_RESERVE``)."""
    return 2 * pending + CLOSING_RESERVE


class BagWriter:
    """Writes raw CDR messages to an MCAP bag; a context manager.

    The writer never fills the disk: each time its open chunk has grown by ``CHECK_EVERY``,
    and before a chunk goes to the file, it checks that the file system keeps room to close
    the bag after the next ``CHECK_EVERY`` bytes (``bytes_to_close``). When it would not, it
    stops: the bag is closed, readable up to the last message written, and every later
    message is counted in ``dropped`` (``stopped`` says why). Checking only as the chunk
    neared rosbags' 1 MiB let a chunk grow past what the reserve could close (seen on a
    2 MiB disk: "closing failed (No space left on device)").

    Args:
        path: the bag directory to create (must not exist).
        connections: (topic, msgtype) pairs, e.g. ("/bearing/state", "hb_msgs/msg/ShaftState").
        typestore: where the definitions come from (default: ``rig_typestore()``).
    """

    def __init__(self, path: Path | str, connections: list[tuple[str, str]],
                 typestore: Typestore | None = None) -> None:
        self.stopped: str | None = None
        self.dropped = 0
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already, not overwriting.")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._store = typestore or rig_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        self._checked_at = 0
        """the open chunk's size (bytes) at the last check of the free space"""
        for topic, msgtype in connections:
            self.add_connection(topic, msgtype)

    def add_connection(self, topic: str, msgtype: str, offered_qos: Sequence[object] = ()) -> None:
        """Add a topic (its definition from the type store) before writing to it.

        Args:
            topic: resolved topic name.
            msgtype: e.g. "hb_msgs/msg/ShaftState".
            offered_qos: rosbags ``Qos`` profiles of its publishers, stored in the metadata.

        Raises:
            BagError: the type store does not know ``msgtype``.
        """
        if msgtype not in self._store.fielddefs:
            raise BagError(f"{self.path}: no message definition for {msgtype} (topic {topic})")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._store, offered_qos_profiles=list(offered_qos))  # type: ignore[arg-type]
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, cdr: bytes) -> None:
        """Add one message; dropped (counted) once the writer has stopped."""
        if self.stopped is not None:
            self.dropped += 1
            return
        pending = self._pending_bytes()
        if pending < self._checked_at:          # a chunk went to the file: its growth counts afresh
            self._checked_at = 0
        if pending + len(cdr) >= self._checked_at + CHECK_EVERY:
            if not self._room_for(pending + len(cdr) + CHECK_EVERY):
                self._stop_full(pending + len(cdr) + CHECK_EVERY)
                self.dropped += 1
                return
            self._checked_at = pending + len(cdr)
        try:
            self._writer.write(self._connections[topic], timestamp_ns, cdr)  # type: ignore[arg-type]
        except OSError as err:
            self._fail(err)
            self.dropped += 1
            return
        self.counts[topic] += 1

    def space_left(self) -> int:
        """Bytes free for this process on the bag's file system."""
        st = os.statvfs(self.path)
        return st.f_bavail * st.f_frsize

    def _pending_bytes(self) -> int:
        storage = self._writer.storage
        return int(storage.chunk.bio.tell()) if storage is not None else 0  # type: ignore[attr-defined]

    def _room_for(self, pending: int) -> bool:
        """Whether the bag could still be closed with ``pending`` bytes in its open chunk."""
        return self.space_left() >= bytes_to_close(pending)

    def _stop_full(self, pending: int) -> None:
        self.stop(f"disk full: less than {bytes_to_close(pending) >> 10} KiB left on the bag's file system")

    def stop(self, reason: str) -> None:
        """Stop recording: close the bag (readable up to here) and drop what comes after."""
        if self.stopped is None:
            self.stopped = reason
            try:
                self.close()
            except OSError as err:          # not even the summary fits: the flushed chunks stay recoverable
                self.stopped = f"{reason}; closing failed ({err.strerror}): run bag_recover"

    def _fail(self, err: OSError) -> None:
        self.stop(f"write failed: {err.strerror or err}")

    def set_custom_data(self, key: str, value: str) -> None:
        """A string stored in metadata.yaml's ``custom_data`` (e.g. the experiment's parameters)."""
        self._writer.set_custom_data(key, value)

    def flush(self) -> None:
        """Put every message written so far into the file as a complete MCAP chunk.

        rosbags closes a chunk only at 1 MiB; the recorder calls this periodically so a
        killed process leaves at most one period of messages unwritten (``bag_recovery``
        rebuilds a bag from the chunks). Uses the MCAP storage's ``close_chunk``
        (rosbags is pinned in requirements.txt).
        """
        storage = self._writer.storage
        if storage is None or self.closed:
            return
        pending = self._pending_bytes()
        # the chunk and its index go to the file now; after them, room to close the next CHECK_EVERY bytes
        if self.space_left() < bytes_to_close(pending) + 2 * CHECK_EVERY:
            self._stop_full(pending + CHECK_EVERY)
            return
        self._checked_at = 0
        try:
            if pending:
                storage.close_chunk()  # type: ignore[attr-defined]
            storage.bio.flush()  # type: ignore[attr-defined]
        except OSError as err:
            self._fail(err)

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


@dataclass
class Series:
    """One topic's messages as arrays: header stamps (s) and the message fields."""

    stamp: NDArray[np.float64]
    values: NDArray[np.float64]


def read_series(path: Path | str, typestore: Typestore | None = None) -> dict[str, Series]:
    """Read the rig topics of a bag into arrays keyed by topic (header stamps, in s).

    /bearing/state values are [delta_x, v_x, delta_y, v_y] (v NaN where the plant publishes
    no velocity); pressure topics [P1..P4];
    /valve/voltage_command [V1..V4]; /bearing/load [W, theta]; /rig/held_voltage [V1..V4, target sample
    counter, margin (s)]. Other topics are skipped.

    Raises:
        BagError: the bag cannot be read.
    """
    store = typestore or rig_typestore()
    extract = {
        "hb_msgs/msg/ShaftState": lambda m: [m.displacement[0], *(m.velocity[:1] if len(m.velocity) else [np.nan]),
                                             m.displacement[1], *(m.velocity[1:2] if len(m.velocity) else [np.nan])],
        "hb_msgs/msg/RecessPressure": lambda m: list(m.pressure),
        "hb_msgs/msg/ValveVoltage": lambda m: list(m.voltage),
        "hb_msgs/msg/BearingLoad": lambda m: [m.magnitude, m.angle],
        "hb_msgs/msg/HeldVoltage": lambda m: [*m.voltage, m.sample, m.margin],
    }
    rows: dict[str, tuple[list[float], list[list[float]]]] = {}
    try:
        with Reader(path) as reader:
            conns = [c for c in reader.connections if c.msgtype in extract]
            for conn, _, raw in reader.messages(connections=conns):
                msg: Any = store.deserialize_cdr(raw, conn.msgtype)
                stamps, values = rows.setdefault(conn.topic, ([], []))
                stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec / NS_PER_S)
                values.append(extract[conn.msgtype](msg))
    except Exception as err:  # rosbags raises several types; say which bag failed
        raise BagError(f"{path}: cannot read bag: {err}") from err
    return {topic: Series(np.asarray(s), np.asarray(v, dtype=float)) for topic, (s, v) in rows.items()}


def unique_by_stamp(s: Series) -> Series:
    """Keep the first message of each stamp (a resent lockstep sample appears twice)."""
    _, idx = np.unique(s.stamp, return_index=True)
    return Series(s.stamp[idx], s.values[idx])
