"""Property: no command datagram ever carries a voltage outside [voltage_min, voltage_max].

Whatever arrives on /valve/voltage_command (any length, any float including NaN and
infinities, any order of arming, disarming, link loss and time), every datagram the
hardware plant's session builds decodes to finite voltages inside the configured range,
in layout version 1 and in the authenticated version 2.
"""

from __future__ import annotations

import numpy as np
import pytest
from hb_common import messages
from hb_core.param_spec import defaults
from hb_msgs.msg import ValveVoltage
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS
from hb_plant.io_layout import RawMeasurement, decode_command, encode_measurement
from hb_plant.link_key import load_link_key, write_link_key
from hb_plant.target_session import TargetSession
from hypothesis import given, settings, strategies as st

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
event = st.one_of(
    st.tuples(st.just("command"), st.lists(any_float, min_size=0, max_size=6)),
    st.tuples(st.just("arm"), st.none()),
    st.tuples(st.just("disarm"), st.none()),
    st.tuples(st.just("sample"), st.none()),
    st.tuples(st.just("wait"), st.integers(min_value=0, max_value=200_000_000)),
)
limits = st.tuples(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0)).filter(lambda ab: ab[0] < ab[1])


@pytest.fixture(scope="module")
def link_files(tmp_path_factory):
    """Parameters of each layout: version 1, and version 2 with a real key file."""
    key_file = tmp_path_factory.mktemp("link") / "rig.key"
    write_link_key(key_file)
    return {1: {}, 2: {"link_layout_version": 2, "link_key_file": str(key_file)}}


@pytest.mark.slow
@pytest.mark.parametrize("layout", [1, 2])
@settings(max_examples=300, deadline=None)
@given(limits=limits, bias=st.floats(1.0e5, 2.9e6), events=st.lists(event, max_size=40))
def test_no_datagram_leaves_with_a_voltage_outside_the_range(link_files, layout, limits, bias, events):
    v_min, v_max = limits
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, voltage_min=v_min, voltage_max=v_max,
                                     bias_pressure=bias, **link_files[layout]))
    key = load_link_key(link_files[2]["link_key_file"]) if layout == 2 else None
    echo = (lambda: session.binding.own) if layout == 2 else (lambda: 0)
    now, seq, stamp = 0, 0, 0
    sent = []
    for kind, arg in events:
        now += 1
        if kind == "command":
            msg = ValveVoltage(voltage=arg)
            v, _ = messages.voltage_from_msg(msg)
            if session.command(v, stamp, now):
                sent.append(session.command_datagram(now, stamp_ns=stamp))
        elif kind == "arm":
            session.arm()
        elif kind == "disarm":
            session.gate.disarm()
        elif kind == "sample":
            seq += 1
            raw = RawMeasurement(sequence=seq, target_time_ns=now, displacement=np.zeros(2), pressure=np.zeros(4),
                                 load=np.zeros(2), sender_nonce=777 if key else 0, peer_nonce=echo())
            if session.on_datagram(encode_measurement(raw, key), ("127.0.0.1", 50101), now) is not None:
                stamp = now
                session.note_published(stamp, seq, now)
            safe = session.safe_datagram(now)
            if safe is not None:
                sent.append(safe)
        else:
            now += arg
        sent.append(session.command_datagram(now))
    for data in sent:
        v = decode_command(data, key).voltage
        assert np.all(np.isfinite(v)) and np.all(v >= v_min) and np.all(v <= v_max), (v, limits)
