"""Cores of the real-time hot path: bounded latency statistics, input freshness, thread settings."""

from __future__ import annotations

import os
import struct
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from hb_core.cpu_steal import NOTICEABLE_STEAL, REPORT_KEY, StealMeter, cpu_times, steal_note, steal_share
from hb_core.freshness import InputFreshness
from hb_core.latency import LATE_LOOP_SHARE, LatencyStats, late_loop_warning
from hb_core.realtime import (CPU_DMA_LATENCY, HANDOVER_INTERVAL, NO_AFFINITY, apply_thread_settings,
                              hold_wakeup_latency, interpreter_handed_over_often, name_this_thread, requested)

T = 1_000_000   # 1 ms in ns


def test_latency_stats_stay_bounded_and_match_the_exact_percentiles():
    stats = LatencyStats(T, window=1000, bin_ns=1_000)
    rng = np.random.default_rng(1)
    lat = rng.gamma(4.0, 100_000.0, size=50_000).astype(np.int64)      # ~0.4 ms typical, tail past 1 ms
    sizes = set()
    for i, x in enumerate(lat):
        stats.add(int(x), i * T)
        if i % 10_000 == 0:
            sizes.add((stats._hist.nbytes, stats._ring_at.nbytes, stats._ring_latency.nbytes))
    assert len(sizes) == 1                       # nothing grew with the number of cycles
    for q in (50, 99):
        assert abs(stats.percentile_ns(q) - np.percentile(lat, q)) <= 1_000 + 1
    assert stats.max_ns == lat.max() and stats.count == lat.size
    assert stats.late == int(np.count_nonzero(lat > T))
    now = (lat.size - 1) * T
    assert stats.worst_recent_ns(now) == lat[-1001:].max()     # the answers of the last second
    s = stats.summary(cycles=lat.size, now_ns=now)
    assert s["on_time_share"] == pytest.approx(1.0 - stats.late / lat.size)


@pytest.mark.parametrize("seed", range(5))
def test_latency_stats_percentile_by_blocks_equals_the_sum_over_every_bin(seed):
    """The block sums give exactly the bin the plain cumulative sum over all bins gives."""
    rng = np.random.default_rng(seed)
    stats = LatencyStats(T)                          # 40,001 bins of 5 us: 41 blocks
    lat = np.concatenate([rng.gamma(4.0, 100_000.0, 3000), rng.uniform(0, 3e8, 30)]).astype(np.int64)
    for i, x in enumerate(rng.permutation(lat)):
        stats.add(int(x), i)
    for q in (0.1, 1, 50, 90, 99, 99.9, 100):
        k = int(np.searchsorted(np.cumsum(stats._hist), np.ceil(q / 100.0 * stats.count)))
        plain = float(stats.max_ns) if k >= stats._hist.size - 1 else float(min((k + 1) * stats.bin_ns,
                                                                                  stats.max_ns))
        assert stats.percentile_ns(q) == plain, q
    assert stats._block_counts.sum() == stats.count


def test_a_loop_answering_fewer_than_nine_in_ten_samples_of_the_last_second_in_time_is_reported_late():
    stats = LatencyStats(T)
    for k in range(2000):       # the first second late throughout, the second on time but for 1 in 20
        late = k < 1000 or k % 20 == 0
        stats.add(3 * T if late else T // 2, k * T)
    now = 1999 * T
    assert stats.recent(now) == (1000, 950)     # (answers, in time) of the last second: the late one is gone
    assert late_loop_warning(stats, 1000, now) is None
    # the same answers against twice as many samples (half superseded, never answered): late
    message = late_loop_warning(stats, 2000, now)
    assert message is not None and "48 % of the last second's 2000 samples" in message and "3.0 ms" in message
    assert late_loop_warning(stats, 0, now) is None       # no samples: nothing to judge
    first_second = LatencyStats(T)
    for k in range(1000):
        first_second.add(3 * T, k * T)
    assert late_loop_warning(first_second, 1000, 999 * T).startswith("loop late: 0 %")     # every answer late
    assert 950 / 1000 >= LATE_LOOP_SHARE > 950 / 2000


def test_latency_stats_overflow_bin_keeps_the_max():
    stats = LatencyStats(T, bin_ns=1_000, range_ns=10_000)
    stats.add(5 * 10**9, 0)
    assert stats.max_ns == 5 * 10**9 and stats.percentile_ns(99) == 5 * 10**9


def test_stale_inputs_are_dropped_and_counted_gaps_counted_as_skipped():
    f = InputFreshness(T, max_age_ns=5 * T)
    assert f.fresh(10 * T, lambda: 10 * T + 200_000)
    assert f.fresh(13 * T, lambda: 13 * T + 100_000)        # samples 11 and 12 never reached the node
    assert f.skipped == 2
    assert not f.fresh(14 * T, lambda: 14 * T + 6 * T)       # six periods old: stale
    assert f.stale == 1 and f.skipped == 2
    assert not f.fresh(2 * T, lambda: 20 * T)                # an old sample from elsewhere: stale, not a gap
    assert f.stale == 2 and f.skipped == 2
    assert f.values("state", 20 * T)["state_stale_dropped"] == 2
    assert f.out_of_order() and f.stale == 3


def test_freshness_off_in_lockstep():
    f = InputFreshness(T, max_age_ns=T, enabled=False)

    def clock_not_to_be_read() -> int:
        raise AssertionError("lockstep: the freshness check read the clock")
    assert f.fresh(0, clock_not_to_be_read) and f.stale == 0 and f.values("state", 0) == {}
    assert not f.out_of_order() and f.stale == 0      # the node counts it as it always did


def test_priority_refused_is_reported_not_raised():
    def refuse(pid, policy, param):
        raise PermissionError(1, "Operation not permitted")
    r = apply_thread_settings("loop", 50, NO_AFFINITY, set_scheduler=refuse)
    assert r.fallback and not r.priority_applied
    assert "thread_priority 50 not applied" in r.problems[0] and "CAP_SYS_NICE" in r.problems[0]
    assert r.values()["loop_scheduling"] == "default"


def test_priority_granted_is_reported():
    calls = []
    r = apply_thread_settings("loop", 50, NO_AFFINITY, set_scheduler=lambda *a: calls.append(a))
    assert r.priority_applied and not r.fallback and calls[0][0] == 0      # 0: the calling thread
    assert calls[0][2].sched_priority == 50
    assert r.values() == {"loop_scheduling": "SCHED_FIFO 50", "loop_cpus": "any", "loop_rt_fallback": "-"}


def test_affinity_to_a_core_that_does_not_exist_falls_back():
    before = os.sched_getaffinity(0)
    r = apply_thread_settings("executor", 0, (1023,))
    assert r.fallback and not r.affinity_applied and "cpu_affinity [1023] not applied" in r.problems[0]
    assert os.sched_getaffinity(0) == before


def test_nothing_asked_nothing_done():
    r = apply_thread_settings("loop", 0, NO_AFFINITY, set_scheduler=None, set_affinity=None)
    assert not r.fallback and not r.priority_applied and not r.affinity_applied
    assert requested({}) == (0, NO_AFFINITY)
    assert requested({"thread_priority": 80, "cpu_affinity": [1]}) == (80, (1,))


def _effective_wakeup_latency_us() -> int:
    """The kernel's current request: the smallest any open file on the device holds (reading gives it)."""
    with open(CPU_DMA_LATENCY, "rb") as f:
        return struct.unpack("i", f.read(4))[0]


def test_the_wakeup_latency_request_is_held_until_released_and_the_kernel_applies_it():
    before = _effective_wakeup_latency_us()
    hold = hold_wakeup_latency(0.0)
    try:
        assert hold.held and not hold.fallback
        assert hold.values() == {"cpu_wakeup_latency": "held at 0 us", "cpu_wakeup_rt_fallback": "-"}
        assert _effective_wakeup_latency_us() == 0
    finally:
        hold.release()
    assert not hold.held and _effective_wakeup_latency_us() == before


def test_the_wakeup_latency_request_writes_microseconds_and_a_refusal_says_why(tmp_path):
    """On a plain file standing in for the device: what would be written; then a device that is not there."""
    stand_in = tmp_path / "cpu_dma_latency"
    stand_in.write_bytes(b"")
    hold = hold_wakeup_latency(50e-6, device=str(stand_in))
    hold.release()
    assert struct.unpack("i", stand_in.read_bytes()) == (50,)
    refused = hold_wakeup_latency(0.0, device=str(tmp_path / "missing"))
    assert refused.fallback and not refused.held and refused.values()["cpu_wakeup_latency"] == "not held"
    assert "cpu_wakeup_latency 0 s not held" in refused.problems[0] and "missing" in refused.problems[0]
    nothing = hold_wakeup_latency(-1.0, device=str(tmp_path / "missing"))
    assert not nothing.held and not nothing.fallback


def test_a_thread_named_shows_its_name_to_the_operating_system():
    names: list[str] = []

    def body() -> None:
        assert name_this_thread("hb_io_and_more_than_15")
        names.append(Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text().strip())

    thread = threading.Thread(target=body)
    thread.start()
    thread.join()
    assert names == ["hb_io_and_more_"]       # cut to the kernel's 15 bytes


PROC_STAT_TEXT = ("cpu  7236765 0 881162 8431854 27677 0 55181 213991 0 0\n"
                  "cpu0 3618382 0 440581 4215927 13838 0 27590 106995 0 0\n")


def test_the_hypervisors_share_of_the_cpu_is_read_from_proc_stat_and_named_when_noticeable():
    times = cpu_times(lambda: PROC_STAT_TEXT)
    assert times == [7236765, 0, 881162, 8431854, 27677, 0, 55181, 213991, 0, 0]
    later = list(times)
    later[0] += 900         # user
    later[3] += 50          # idle
    later[7] += 50          # steal: 50 of 1000 ticks
    later[8] += 400         # guest, already counted in user: not a tick of its own
    assert steal_share(times, later) == pytest.approx(0.05)
    assert steal_share(times, times) == 0.0                      # no time passed
    for text in ("", "intr 1 2 3\n", "cpu 1 2 3\n"):             # not a Linux /proc/stat line
        assert cpu_times(lambda t=text: t) is None
    assert cpu_times(lambda: (_ for _ in ()).throw(OSError("no /proc"))) is None

    readings = iter([times, later, None, later])
    meter = StealMeter(lambda: next(readings))
    assert meter.share() == pytest.approx(0.05)                  # since the meter was made
    assert meter.share() is None and meter.share() is None       # unknown on either side of a failed reading
    values: dict[str, object] = {}
    third = list(later)
    third[0], third[7] = third[0] + 2999, third[7] + 1      # 1 of 3000 ticks stolen: reported as rounded
    reporting = StealMeter(iter([later, third, None]).__next__)
    assert reporting.report(values) == 0.0003 and values == {REPORT_KEY: 0.0003}
    assert reporting.report(values := {}) is None and values == {}       # unknown: no key at all
    assert steal_note(None) == "" and steal_note(NOTICEABLE_STEAL / 2) == ""
    assert steal_note(0.05) == "; the hypervisor took 5.0 % of this machine's CPU since the last report (steal)"
    if Path("/proc/stat").exists():                              # this machine: the real file parses
        real = cpu_times()
        assert real is not None and len(real) > 7 and steal_share(real, cpu_times()) >= 0.0


def test_the_interpreter_is_handed_over_often_only_within_and_after_an_error_too():
    before = sys.getswitchinterval()
    with interpreter_handed_over_often():
        assert sys.getswitchinterval() == pytest.approx(HANDOVER_INTERVAL)
    assert sys.getswitchinterval() == before
    with pytest.raises(ValueError), interpreter_handed_over_often(2e-4):
        assert sys.getswitchinterval() == pytest.approx(2e-4)
        raise ValueError("a refused design")
    assert sys.getswitchinterval() == before
