"""What the valves hold at a sample, as the host tells it: the newest command sent before the sample arrived."""

from __future__ import annotations

import numpy as np

from hb_plant.sent_commands import KEPT, SentCommands


def test_a_sample_holds_the_newest_command_sent_before_it_arrived():
    sent = SentCommands()
    sent.sent(100, np.full(4, 1.0))
    sent.sent(200, np.full(4, 2.0))
    assert np.all(sent.held_at(150)[0] == 1.0)
    assert np.all(sent.held_at(201)[0] == 2.0) and sent.held_at(201)[1] == 1
    assert np.all(sent.held_at(200)[0] == 1.0)          # sent at the same instant: not yet at the target


def test_before_any_command_and_while_safe_the_held_voltages_are_unknown():
    sent = SentCommands()
    assert np.all(np.isnan(sent.held_at(10)[0])) and sent.held_at(10)[1] == -1
    sent.sent(100, np.full(4, 1.0))
    sent.sent(200, None)                               # safe: the target applies its own safe voltages
    assert np.all(np.isnan(sent.held_at(300)[0])) and np.all(sent.held_at(150)[0] == 1.0)


def test_only_the_last_commands_are_kept():
    sent = SentCommands()
    for k in range(KEPT + 3):
        sent.sent(100 * (k + 1), np.full(4, float(k)))
    assert np.all(np.isnan(sent.held_at(150)[0]))      # forgotten
    assert np.all(sent.held_at(100 * (KEPT + 3) + 1)[0] == KEPT + 2)


def test_the_voltages_kept_are_a_copy():
    sent = SentCommands()
    v = np.full(4, 1.0)
    sent.sent(100, v)
    v[:] = 9.0
    assert np.all(sent.held_at(101)[0] == 1.0)
