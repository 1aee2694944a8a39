"""What the valves hold at a sample, as the host tells it: the newest command that had left before the sample
arrived, and none when a newer one was under way at the arrival."""

from __future__ import annotations

import numpy as np

from hb_plant.sent_commands import KEPT, SentCommands


def send(sent: SentCommands, before_ns: int, voltage, after_ns: int | None = None) -> None:
    """A command built at ``before_ns`` whose sendto returned before ``after_ns`` (default: at once)."""
    sent.sending(before_ns, None if voltage is None else np.full(4, float(voltage)))
    sent.went_out(before_ns if after_ns is None else after_ns)


def test_a_sample_holds_the_newest_command_sent_before_it_arrived():
    sent = SentCommands()
    send(sent, 100, 1.0)
    send(sent, 200, 2.0)
    assert np.all(sent.held_at(150)[0] == 1.0)
    assert np.all(sent.held_at(201)[0] == 2.0) and sent.held_at(201)[1] == 1
    assert np.all(sent.held_at(200)[0] == 1.0)          # sent at the same instant: not yet at the target


def test_the_margin_counts_from_when_the_command_had_left_not_from_when_it_was_built():
    sent = SentCommands()
    send(sent, 100, 1.0, after_ns=160)                  # the sending thread lost the CPU for 60 ns
    voltage, margin = sent.held_at(1000)
    assert np.all(voltage == 1.0) and margin == 840


def test_a_sample_that_arrived_while_a_newer_command_was_under_way_is_ambiguous():
    sent = SentCommands()
    send(sent, 100, 1.0)
    send(sent, 200, 2.0, after_ns=900)                  # built at 200, left by 900: at 500 it may have left
    voltage, margin = sent.held_at(500)
    assert np.all(voltage == 1.0) and margin == 0       # margin 0: not credited to either command
    assert sent.held_at(150)[1] == 50                   # before the newer one was begun: certain
    assert np.all(sent.held_at(901)[0] == 2.0) and sent.held_at(901)[1] == 1


def test_a_command_not_yet_out_is_not_held():
    sent = SentCommands()
    send(sent, 100, 1.0)
    sent.sending(200, np.full(4, 2.0))                  # sendto not returned yet
    voltage, margin = sent.held_at(300)
    assert np.all(voltage == 1.0) and margin == 0


def test_before_any_command_and_while_safe_the_held_voltages_are_unknown():
    sent = SentCommands()
    assert np.all(np.isnan(sent.held_at(10)[0])) and sent.held_at(10)[1] == -1
    send(sent, 100, 1.0)
    send(sent, 200, None)                               # safe: the target applies its own safe voltages
    assert np.all(np.isnan(sent.held_at(300)[0])) and np.all(sent.held_at(150)[0] == 1.0)


def test_only_the_last_commands_are_kept():
    sent = SentCommands()
    for k in range(KEPT + 3):
        send(sent, 100 * (k + 1), k)
    assert np.all(np.isnan(sent.held_at(150)[0]))      # forgotten
    assert np.all(sent.held_at(100 * (KEPT + 3) + 1)[0] == KEPT + 2)


def test_the_voltages_kept_are_a_copy():
    sent = SentCommands()
    v = np.full(4, 1.0)
    sent.sending(100, v)
    sent.went_out(100)
    v[:] = 9.0
    assert np.all(sent.held_at(101)[0] == 1.0)
