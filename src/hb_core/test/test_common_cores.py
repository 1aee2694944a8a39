"""hb_common's pure parts: parameter tables and the reply cache."""

import math

import pytest
from hb_core.param_spec import SHARED_PARAMETERS, ParamSpec, defaults
from hb_core.replies import ReplyCache, Verdict
from hb_model.errors import ParameterError


def test_param_spec_refuses_with_name_and_range():
    spec = ParamSpec("watchdog_timeout", 0.05, "d", "s", low=1e-3, high=10.0)
    spec.check(0.2)
    for bad in (-1.0, math.nan, 11.0):
        with pytest.raises(ParameterError, match=r"watchdog_timeout.*\[0.001, 10\] s"):
            spec.check(bad)
    poles = ParamSpec("poles", (-1.0, -2.0), "d", "rad/s", high=-1e-6, length=2)
    with pytest.raises(ParameterError, match=r"poles.*2 finite values"):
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


def test_a_core_error_in_its_own_terms_is_told_under_the_parameter_name():
    from hb_core.rig_parameters import parameter_names
    from hb_model.load_profiles import UnbalanceLoad
    with pytest.raises(ParameterError, match="'speed'") as core:       # the core: rad/s, its own name
        UnbalanceLoad(speed=-10.0)
    with pytest.raises(ParameterError, match=r"'shaft_speed_rpm' = -95\.5.*for speed = -10\.0") as node:
        with parameter_names({"shaft_speed_rpm": -95.5}, {"speed": "shaft_speed_rpm"}):
            UnbalanceLoad(speed=-10.0)
    assert node.value.name == "shaft_speed_rpm" and core.value.name == "speed"
    with pytest.raises(ParameterError, match="'other'"):                 # not in the map: passed on as it is
        with parameter_names({}, {"speed": "shaft_speed_rpm"}):
            raise ParameterError("other", 1, "no")


def test_snapshots_are_frozen_typed_and_take_list_defaults():
    from hb_core.param_spec import snapshot
    specs = (ParamSpec("gains", [1.0, 2.0], "a list default"), ParamSpec("mode", "a", "d", choices=("a", "b")))
    snap = snapshot(specs, {"gains": [1.0, 2.0], "mode": "a"}, "Demo")
    assert snap.gains == [1.0, 2.0] and snap["mode"] == "a" and dict(snap) == {"gains": [1.0, 2.0], "mode": "a"}
    with pytest.raises(AttributeError):
        snap.mode = "b"                                     # frozen
    assert snap.replace(mode="b").mode == "b" and snap.mode == "a"
    assert type(snapshot(specs, dict(snap), "Demo")) is type(snap)      # one class per table
