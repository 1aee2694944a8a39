"""Reading a recorded bag back with an independent reader (mcap + mcap-ros2-support), for the graph tests."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def mcap_messages(bag: Path) -> dict[str, list]:
    """The decoded messages of the bag's one MCAP file, by topic, in log order."""
    by_topic: dict[str, list] = {}
    (mcap_file,) = sorted(bag.glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    return by_topic
