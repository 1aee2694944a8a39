"""The valve driver's identification signal over DDS: the recorded voltages are the inverse valve's answer to
the recorded pressure commands plus the signal regenerated from the stamps, sample for sample."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from hb_bringup.config_files import step_load_files
from hb_common import messages
from hb_core.param_files import node_parameters
from hb_experiments.graph_run import run_graph
from hb_valve_driver.command_excitation import excitation_from_parameters
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS, valve_bank_from_parameters

from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000
SIGNAL = {"excitation_voltage_x": [-0.2, 0.0, 0.2, 0.0], "excitation_voltage_y": [0.0, -0.2, 0.0, 0.2],
          "excitation_bit_rate": 200.0, "excitation_start": 0.2, "excitation_duration": 0.6}
"""the film pattern on both axes from 0.2 s to 0.8 s of the 1 s step run"""


def _stamp(msg) -> float:
    return messages.stamp_to_ns(msg.header.stamp) * 1e-9


def test_the_recorded_voltages_carry_exactly_the_signal_the_stamps_give(tmp_path):
    extra = tmp_path / "excitation.yaml"
    extra.write_text(yaml.safe_dump({"valve_driver": {"ros__parameters": SIGNAL}}))
    result = run_graph(tmp_path, [*step_load_files(), extra], STEPS, timeout=240.0)
    messages = mcap_messages(result.bag)
    commands, voltages = messages["/controller/pressure_command"], messages["/valve/voltage_command"]
    assert [_stamp(m) for m in commands] == [_stamp(m) for m in voltages]     # one answer per command
    # the driver's own core, fed the recorded commands, without the signal: what it would have sent
    p = node_parameters([*step_load_files(), extra], "valve_driver", VALVE_DRIVER_PARAMETERS)
    bank = valve_bank_from_parameters(p)
    plain = np.array([bank.update(np.array(m.pressure))[0] for m in commands])
    added = np.array([list(m.voltage) for m in voltages]) - plain
    expected = excitation_from_parameters(p).series(np.array([_stamp(m) for m in voltages]))
    assert np.abs(added - expected).max() < 1e-9, np.abs(added - expected).max()
    assert 0.55 * STEPS < np.count_nonzero(expected[:, 0]) <= 0.6 * STEPS + 1       # it was on, then off
