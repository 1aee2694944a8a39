"""hb_common's pure parts: parameter tables and the reply cache."""

import math

import pytest
from hb_common.param_spec import SHARED_PARAMETERS, ParamSpec, defaults
from hb_common.replies import ReplyCache, Verdict
from hb_model.errors import ParameterError


def test_param_spec_refuses_with_name_and_range():
    spec = ParamSpec("watchdog_timeout", 0.05, "d", "s", low=1e-3, high=10.0)
    spec.check(0.2)
    for bad in (-1.0, math.nan, 11.0):
        with pytest.raises(ParameterError, match=r"watchdog_timeout.*\[0.001, 10\] s"):
            spec.check(bad)
    poles = ParamSpec("poles", (-1.0, -2.0), "d", "rad/s", high=-1e-6, length=2)
    with pytest.raises(ParameterError, match="poles.*2 finite values"):
        poles.check([-1.0])
    choice = ParamSpec("mode", "a", "d", choices=("a", "b"))
    with pytest.raises(ParameterError, match=r"mode.*\['a', 'b'\]"):
        choice.check("c")


def test_defaults_with_overrides_are_checked():
    values = defaults(SHARED_PARAMETERS, control_period=2e-3)
    assert values["control_period"] == 2e-3 and values["valve_denominator"] == [1.0, 943.8, 1132.7]
    with pytest.raises(ParameterError, match="control_period"):
        defaults(SHARED_PARAMETERS, control_period=1.0)
    with pytest.raises(ParameterError, match="no_such"):
        defaults(SHARED_PARAMETERS, no_such=1)


def test_reply_cache_answers_each_stamp_once():
    c: ReplyCache[str] = ReplyCache()
    assert c.classify(0) is Verdict.NEW
    c.store(0, "a0")
    assert c.classify(0) is Verdict.REPEAT and c.reply == "a0" and c.repeats == 1
    assert c.classify(1) is Verdict.NEW
    c.store(1, "a1")
    assert c.classify(0) is Verdict.STALE
