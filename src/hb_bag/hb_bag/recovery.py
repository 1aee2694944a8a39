"""``ros2 run hb_bag bag_recover <bag>``: a readable bag from what a killed recorder left.

A recorder that is killed (SIGKILL, power loss) leaves an MCAP file without its summary
and the bag without ``metadata.yaml``. Every chunk the recorder flushed is complete,
and MCAP carries the schemas and channels inside the chunks, so this reads the file as
a stream up to the first incomplete record and writes the messages, with their
definitions and receive times, to a new bag (``<bag>-recovered`` by default; the
original is left as it was). Like ``ros2 bag reindex``, but for a cut-off file.
"""

from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import get_types_from_msg

from hb_bag.bag import BagError, BagWriter, rig_typestore
from hb_bag.recording import count_summary


@dataclass
class Recovery:
    """What ``recover_bag`` did."""

    path: Path
    """The rebuilt bag."""
    counts: dict[str, int] = field(default_factory=dict)
    """Messages recovered per topic."""
    stopped_at: str = ""
    """Why reading stopped ('' if the file ended cleanly)."""


def recover_bag(bag: Path | str, output: Path | str | None = None) -> Recovery:
    """Rebuild a readable bag from the (possibly cut-off) MCAP file(s) of ``bag``.

    Args:
        bag: the bag directory the recorder wrote (or one .mcap file).
        output: the bag directory to create (default: ``<bag>-recovered``).

    Raises:
        BagError: no MCAP file, or nothing readable in it.
    """
    bag = Path(bag)
    files = [bag] if bag.is_file() else sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no .mcap file to recover")
    out = Path(output) if output else bag.with_name(bag.name + "-recovered")
    store = rig_typestore()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[int, str, bytes]] = []
    stopped = ""
    for path in files:
        with open(path, "rb") as f:
            try:
                for record in StreamReader(f, skip_magic=False).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message) and record.channel_id in channels:
                        messages.append((record.log_time, channels[record.channel_id].topic, record.data))
            except (McapError, struct.error, EOFError, ValueError) as err:
                stopped = f"{path.name}: {type(err).__name__}: {err}"
    if not channels:
        raise BagError(f"{bag}: no readable channel in {[f.name for f in files]} ({stopped or 'empty'})")
    connections = []
    for ch in channels.values():
        schema = schemas[ch.schema_id]
        if schema.name not in store.fielddefs:
            store.register(get_types_from_msg(schema.data.decode(), schema.name))
        connections.append((ch.topic, schema.name))
    messages.sort(key=lambda m: m[0])
    with BagWriter(out, connections, typestore=store) as writer:
        for log_time, topic, data in messages:
            writer.write(topic, log_time, data)
        counts = dict(writer.counts)
    return Recovery(out, counts, stopped)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="bag directory (or .mcap file) a killed recorder left")
    parser.add_argument("-o", "--output", type=Path, help="bag to create (default: <bag>-recovered)")
    args = parser.parse_args(argv)
    try:
        result = recover_bag(args.bag, args.output)
    except BagError as err:
        print(f"bag_recover: {err}", file=sys.stderr)
        return 1
    print(f"bag_recover: wrote {result.path}: {count_summary(result.counts)}")
    if result.stopped_at:
        print(f"bag_recover: reading stopped at the cut-off end ({result.stopped_at})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
