"""RunSpan: a run's wall time, reported once the run is over."""

import time

from hb_core.run_span import RunSpan


def test_the_span_is_reported_only_once_over_and_its_ends_are_noted_once():
    span = RunSpan()
    span.start()
    started = span.started_ns
    assert started > 0 and not span.ended and span.values() == {}
    time.sleep(0.002)
    span.start()                                # a second start (the next cycle) moves nothing
    span.end()
    ended = span.ended_ns
    span.end()                                  # nor a second end
    assert span.started_ns == started and span.ended_ns == ended and span.ended
    wall = float(span.values()[RunSpan.KEY])
    assert wall == round((ended - started) / 1e9, 6) and wall >= 0.002
