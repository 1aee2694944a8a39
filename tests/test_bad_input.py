"""Bad input into the running graph never reaches an actuator, and the nodes keep running.

Real node processes over DDS: NaN, infinite and wrong-length messages are published
into /bearing/state and /controller/pressure_command while a lockstep run goes on.
"""

from __future__ import annotations

import pytest

import math

import numpy as np
from hb_common import qos, topics
from hb_experiments.graph_run import RigGraph
from hb_bringup.config_files import step_load_files
from hb_msgs.msg import RecessPressure, ShaftState, ValveVoltage

pytestmark = pytest.mark.graph     # starts node processes over DDS

STEPS = 2000
V_MIN, V_MAX = 0.0, 10.0   # rig.yaml's voltage range


def _bad_states():
    nan, inf = math.nan, math.inf
    return [{"displacement": [nan, 0.0], "velocity": [0.0, 0.0]},
            {"displacement": [0.0, 0.0], "velocity": [inf, 0.0]},
            {"displacement": [1.0e-6], "velocity": [0.0, 0.0]},
            {"displacement": [0.0, 0.0, 0.0], "velocity": [0.0, 0.0, 0.0]}]


def _bad_commands():
    return [[math.nan, 1.5e6, 1.5e6, 1.5e6], [1.5e6, -math.inf, 1.5e6, 1.5e6], [1.5e6] * 3, [1.5e6] * 5]


def test_nan_and_wrong_length_messages_are_dropped_and_counted(tmp_path):
    with RigGraph(tmp_path, step_load_files(), plant_parameters={"duration": STEPS * 1e-3}, record=False) as graph:
        node = graph.monitor
        voltages: list[list[float]] = []
        node.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, lambda m: voltages.append(list(m.voltage)),
                                 qos.RIG_DATA)
        pub_state = node.create_publisher(ShaftState, topics.STATE, qos.RIG_DATA)
        pub_command = node.create_publisher(RecessPressure, topics.PRESSURE_COMMAND, qos.RIG_DATA)
        graph.spin_until(lambda: pub_state.get_subscription_count() >= 1 and pub_command.get_subscription_count() >= 1
                         and node.count_publishers(topics.VOLTAGE_COMMAND) >= 1,
                         "matching the test's publishers")
        graph.start()
        graph.spin_until(lambda: len(voltages) >= STEPS // 4, "running a quarter of the steps")
        for fields in _bad_states():
            msg = ShaftState(**fields)
            msg.header.stamp.sec = 10**6        # far in the future: must not poison stamp ordering either
            pub_state.publish(msg)
        for pressure in _bad_commands():
            msg = RecessPressure(pressure=pressure)
            msg.header.stamp.sec = 10**6
            pub_command.publish(msg)
        result = graph.wait_complete(STEPS)
        graph.spin_until(lambda: node.value("/sfc_controller", "input_dropped") == "4"
                         and node.value("/valve_driver", "command_dropped") == "4",
                         "the nodes reporting the dropped messages")
        for proc in graph.processes:
            proc.check_alive()
    assert result.steps == STEPS
    v = np.asarray(voltages)
    assert v.shape[1] == 4 and len(v) >= STEPS + 1
    assert np.all(np.isfinite(v))
    assert v.min() >= V_MIN and v.max() <= V_MAX
    assert node.value("/sim_plant", "voltage_dropped") == "0"
