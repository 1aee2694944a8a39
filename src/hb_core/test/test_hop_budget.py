"""The stage table of a traced chain: events of several processes joined by sample and topic."""

from __future__ import annotations

import numpy as np
import pytest
from hb_core.hop_budget import (ARRIVED, DESERIALISED, LINK, PUBLISH_CALLED, READ, SENT, SERIALISED, EventLog,
                                format_table, hardware_stage_table, load_logs, stage_table)

CHAIN = (("plant", "/a"), ("relay", "/b"))


def _logs(samples: int, jitter: bool = False) -> list[EventLog]:
    """Two processes: the plant publishes /a at k ms and takes /b; the relay takes /a and publishes /b.
    Each stage takes a known time (us): plant serialise 5, send 7; -> relay 100; relay deserialise 11,
    work 20, serialise 6, send 8; -> plant 200 (+ k us with ``jitter``); plant deserialise 9."""
    plant, relay = EventLog(), EventLog()
    a_plant, b_plant = plant.topic_index("/a"), plant.topic_index("/b")
    a_relay, b_relay = relay.topic_index("/a"), relay.topic_index("/b")
    for k in range(samples):
        stamp, t = 10**9 + k * 10**6, k * 10**6
        us = 1000
        plant.add(stamp, a_plant, PUBLISH_CALLED, t)
        plant.add(stamp, a_plant, SERIALISED, t + 5 * us)
        plant.add(stamp, a_plant, SENT, t + 12 * us)
        relay.add(stamp, a_relay, ARRIVED, t + 112 * us)
        relay.add(stamp, a_relay, DESERIALISED, t + 123 * us)
        relay.add(stamp, b_relay, PUBLISH_CALLED, t + 143 * us)
        relay.add(stamp, b_relay, SERIALISED, t + 149 * us)
        relay.add(stamp, b_relay, SENT, t + 157 * us)
        back = t + 357 * us + (k * us if jitter else 0)
        plant.add(stamp, b_plant, ARRIVED, back)
        plant.add(stamp, b_plant, DESERIALISED, back + 9 * us)
    return [relay, plant]


def test_each_stage_is_the_time_between_its_two_events_joined_across_processes_by_sample():
    stages = stage_table(_logs(50), CHAIN)
    expected = {"plant: serialise": 5, "plant: send": 7, "-> relay (transport, wake-up, take)": 100,
                "relay: deserialise": 11, "relay: its work": 20, "relay: serialise": 6, "relay: send": 8,
                "-> plant (transport, wake-up, take)": 200, "plant: deserialise": 9}
    by_name = {s.name: s for s in stages}
    for name, us in expected.items():
        assert by_name[name].durations_ns.size == 50, name
        assert by_name[name].percentile_us(50) == pytest.approx(us), name
    chain = stages[-1]
    assert chain.name.startswith("the chain") and chain.percentile_us(99) == pytest.approx(366)
    # the stages of one sample add up to the chain
    assert sum(expected.values()) == 366


def test_a_sample_one_process_did_not_log_is_left_out_not_paired_with_another():
    relay, plant = _logs(10, jitter=True)
    relay.size -= 5     # the relay's last sample: its /b events lost, and the arrival of /a
    stages = {s.name: s for s in stage_table([relay, plant], CHAIN)}
    assert stages["relay: its work"].durations_ns.size == 9
    assert stages["-> plant (transport, wake-up, take)"].durations_ns.size == 9
    assert stages["-> plant (transport, wake-up, take)"].durations_ns.max() == 208 * 1000   # k = 8, not 9


def test_the_log_is_bounded_and_survives_a_round_trip_through_a_file(tmp_path):
    log = EventLog(capacity=3)
    i = log.topic_index("/a")
    for k in range(5):
        log.add(k, i, ARRIVED, 10 * k)
    assert log.size == 3 and log.overflowed == 2 and log.rows.shape == (3, 4)
    log.save(tmp_path / "p-1.npz")
    (back,) = load_logs(tmp_path)
    assert back.topics == ["/a"] and back.overflowed == 2
    assert np.array_equal(back.events(), log.events())


def test_the_table_prints_a_row_per_stage_with_the_baseline_beside_it():
    stages = stage_table(_logs(20), CHAIN)
    text = format_table(stages, [("ring", stages[:3])])
    lines = text.splitlines()
    assert len(lines) == 2 + len(stages)
    assert lines[2].startswith("| plant: serialise | 5 | 5 | 20 | 5 | 5 |")
    assert lines[-1].endswith(" - | - |")        # no baseline row there


def test_the_hardware_paths_stages_run_from_the_datagram_in_the_kernel_to_the_command_sent():
    """One composed process: the link's datagram events, then hand-overs (publish called -> arrived) between
    the plant, a controller and a driver; each stage a known time (us)."""
    log = EventLog()
    link, state, cmd, volt = (log.topic_index(t) for t in (LINK, "/s", "/c", "/v"))
    us = 1000
    for k in range(20):
        stamp, t = k * 10**6, k * 10**6
        for topic, event, at in ((link, ARRIVED, 0), (link, READ, 25), (link, DESERIALISED, 45),
                                 (state, PUBLISH_CALLED, 80), (state, ARRIVED, 83), (cmd, PUBLISH_CALLED, 133),
                                 (cmd, ARRIVED, 135), (volt, PUBLISH_CALLED, 175), (volt, ARRIVED, 176),
                                 (link, SENT, 200)):
            log.add(stamp, topic, event, t + at * us)
    stages = hardware_stage_table([log], "plant", (("plant", "/s"), ("controller", "/c"), ("driver", "/v")))
    assert [round(s.percentile_us(50)) for s in stages] == [25, 20, 35, 3, 50, 2, 40, 1, 24, 200]
    assert stages[0].name.startswith("datagram in the kernel") and stages[-1].name.startswith("the host")
    assert all(s.durations_ns.size == 20 for s in stages)
