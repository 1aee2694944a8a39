"""CycleTimer is shared by the loop (or I/O) thread, which notes each sample published, and the executor
thread, which notes each answer: both at once must neither raise nor lose the bound on what is kept."""

import sys
import threading

import pytest

from hb_plant.timing import CycleTimer

N = 100_000


@pytest.mark.slow
def test_publishing_and_answering_from_two_threads_at_once():
    timer = CycleTimer(1_000_000)
    errors: list[BaseException] = []

    def guarded(work):
        def run() -> None:
            try:
                work()
            except BaseException as err:     # any error in the thread is the failure
                errors.append(err)
        return threading.Thread(target=run)

    def publish() -> None:
        for k in range(N):
            timer.published(k)

    def answer() -> None:
        for k in range(N):
            timer.answered(k - 500)         # answers lag the samples, as in the loop
            if k % 1000 == 0:
                timer.summary()
    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)             # interleave the two threads as often as the interpreter can
    try:
        threads = [guarded(publish), guarded(answer)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(switch)
    assert errors == []
    assert len(timer._published_ns) <= 1000 and timer.latency.count > 0
