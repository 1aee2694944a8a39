"""The loop-health gate's core: the delay each sample is acted on with, arming and tripping."""

from __future__ import annotations

import numpy as np
from hb_plant.io_layout import SEQUENCE_MODULUS
from hb_plant.loop_health import NO_TOLERANCE, NOT_YET, LoopHealth

T = 1_000_000   # 1 ms
WINDOW, SHARE, HISTORY = 50 * T, 0.5, 2000 * T


def _health(tolerated: int | None = 2) -> LoopHealth:
    h = LoopHealth(T, WINDOW, SHARE, HISTORY)
    h.tolerated = tolerated
    return h


def _run(h: LoopHealth, start: int, count: int, chain_samples: float, first_seq: int = 0) -> int:
    """Samples ``start..start+count`` arriving every T, each answered ``chain_samples`` periods later;
    returns the time after the last. Events are fed in time order, as the two threads would."""
    events = []
    for k in range(count):
        t = start + k * T
        events.append((t, 1, first_seq + k))
        events.append((t + round(chain_samples * T), 0, first_seq + k))
    for t, kind, seq in sorted(events):
        if kind:
            h.sample(seq % SEQUENCE_MODULUS, t)
        else:
            h.command(seq % SEQUENCE_MODULUS, t)
    return start + count * T


def test_a_command_back_within_the_period_is_acted_on_with_one_sample_of_delay():
    h = _health()
    h.command(7, 5 * T)                 # answers sample 7
    assert h.sample(8, 6 * T) == 1      # in force when 8 is taken
    assert h.sample(9, 7 * T) == 2      # nothing newer: 9 is acted on with 7's command
    h.command(9, 7 * T + 1)
    assert h.sample(10, 7 * T + 1) == 3   # sent at the same instant 10 was taken: too late for it
    assert h.sample(11, 8 * T) == 2


def test_before_any_command_the_delay_counts_the_samples_waited_and_sequences_wrap():
    h = _health()
    assert [h.sample(s, s * T) for s in (3, 4, 5)] == [1, 2, 3]
    h.command(SEQUENCE_MODULUS - 1, 6 * T)
    assert h.sample(0, 7 * T) == 1


def test_arming_waits_for_the_tolerance_and_a_history_then_refuses_a_late_loop():
    h = _health(None)
    assert h.arming_refusal(0).startswith(NO_TOLERANCE)
    h.tolerated = 2
    now = _run(h, 0, 500, 0.3)
    assert h.arming_refusal(now).startswith(NOT_YET)
    now = _run(h, now, 1500, 0.3, first_seq=500)
    assert h.arming_refusal(now) is None
    f = h.figures(now)
    assert f is not None and f.p50 == 1 and f.max == 1 and f.excess_share == 0

    late = _health()
    now = _run(late, 0, 2000, 3.4)      # every answer 3.4 periods late: acted on 4 samples late
    why = late.arming_refusal(now)
    assert why is not None and "late for this design" in why and "p50 4" in why
    assert late.excess(now) is not None


def test_one_hiccup_is_tolerated_a_sustained_excess_trips():
    h = _health()
    now = _run(h, 0, 2000, 0.3)
    now = _run(h, now, 10, 6.0, first_seq=2000)    # one 10-sample stall: 6 periods behind
    now = _run(h, now, 100, 0.3, first_seq=2010)
    assert h.excess(now) is None and h.arming_refusal(now) is None
    now = _run(h, now, 40, 3.5, first_seq=2110)    # the chain late by 3.5 periods, 40 samples long
    why = h.excess(now)
    assert why is not None and "of the last 50 samples" in why and h.trips == 1
    assert h.arming_refusal(now) is not None        # and it cannot be armed again at once


def test_a_chain_that_stops_answering_is_not_a_late_loop():
    h = _health()
    now = _run(h, 0, 2000, 0.3)
    for k in range(100):                             # 100 samples, no command: a frozen controller
        h.sample(2000 + k, now + k * T)
    now += 100 * T
    assert h.excess(now) is None                     # the stale-command path holds it safe, and it resumes
    assert h.arming_refusal(now) is not None         # but it could not be armed like this


def test_a_new_tolerance_is_applied_to_the_samples_already_kept():
    h = _health(5)
    now = _run(h, 0, 100, 3.5)           # delay 4: within 5, beyond 2
    assert h.excess(now) is None
    h.tolerated = 2
    assert h.excess(now) is not None
    h.reset()
    assert h.excess(now) is None and h.figures(now) is None


def test_the_figures_are_those_of_the_delays_kept_and_a_report_may_hand_them_to_the_gate():
    """p50 and p99 as numpy's percentiles, the worst window's share as the largest mean of ``window``
    consecutive samples (written out here as a convolution, independently of the core's running sums)."""
    rng = np.random.default_rng(5)
    h = _health()
    now, seq = 0, 0
    for k in range(120):                      # on-time stretches between short late ones, about 3,000 samples
        late = float(rng.choice([2.5, 4.5])) if k % 2 else 0.3
        count = int(rng.integers(3, 15)) if k % 2 else int(rng.integers(20, 60))
        now = _run(h, now, count, late, first_seq=seq)
        seq += count
    f = h.figures(now)
    times, delays = np.array(h._times), np.array(h._delays)
    delays = delays[times > now - HISTORY]      # what it kept, within the history's span
    beyond = delays > 2
    assert f.samples == delays.size and f.p50 == np.percentile(delays, 50) and f.p99 == np.percentile(delays, 99)
    assert f.worst_window_share == np.convolve(beyond, np.ones(50), "valid").max() / 50
    assert 0.0 < f.worst_window_share < 1.0 and f.excess_share == beyond.mean()
    assert h.arming_refusal(now, f) == h.arming_refusal(now) is not None
