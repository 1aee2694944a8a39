"""The non-default branches of the hot-path HB_* switches give the same run as the defaults."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hb_analysis.reference import run_in_process
from hb_bringup.config_files import step_load_files
from hb_experiments.graph_run import run_graph
from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 1000


@pytest.mark.parametrize("switch,value,composed", [("HB_EXECUTOR", "single", False),
                                                     ("HB_IN_PROCESS", "off", True)])
def test_a_switched_lockstep_run_is_the_in_process_loop(tmp_path, switch, value, composed):
    """HB_EXECUTOR=single (SingleThreadedExecutor in every process); HB_IN_PROCESS=off (composed, every
    link over DDS): the recorded step load is the in-process loop's to 1e-9, every step recorded."""
    result = run_graph(tmp_path, step_load_files(), STEPS, timeout=240.0, composed=composed,
                       env={**os.environ, switch: value})
    command = np.array([list(m.pressure) for m in mcap_messages(result.bag)["/controller/pressure_command"]])
    ref = run_in_process(step_load_files(), STEPS)
    assert command.shape == ref.pressure_command.shape, (command.shape, ref.pressure_command.shape)
    assert np.abs(command - ref.pressure_command).max() <= 1e-9 * np.abs(ref.pressure_command).max()
