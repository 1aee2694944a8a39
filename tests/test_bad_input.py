"""Bad input into the running graph never reaches an actuator, and the nodes keep running.

Real node processes over DDS: NaN, infinite and wrong-length messages, and bytes that are no message of
the type, are published into /bearing/state and /controller/pressure_command while a lockstep run goes on.
A bad parameter at start-up ends each node's process with status 2 and a message
naming the parameter, without a traceback.
"""

from __future__ import annotations

import math
import os
import subprocess

import numpy as np
import pytest
import yaml
from hb_common import qos, topics
from hb_experiments.graph_run import RigGraph
from hb_experiments.processes import executable, ros_args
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


MALFORMED = b"\x00\x01\x00\x00\x07"
"""little-endian CDR cut short inside the header: no ShaftState or RecessPressure"""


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
        for pub in (pub_state, pub_command):
            pub.publish(MALFORMED)      # bytes that are no message of the type: never decoded into a command
        result = graph.wait_complete(STEPS)
        # the plant reports complete once its last step is done; the voltages answering that step's state
        # may still be on their way to this subscription, so wait for them as well
        graph.spin_until(lambda: node.value("/sfc_controller", "input_dropped") == "4"
                         and node.value("/valve_driver", "command_dropped") == "4" and len(voltages) >= STEPS + 1
                         and node.value("/sfc_controller", "state_malformed") == "1"
                         and node.value("/valve_driver", "command_malformed") == "1",
                         "the nodes reporting the dropped messages and the last step's voltages")
        for proc in graph.processes:
            proc.check_alive()
    assert result.steps == STEPS
    v = np.asarray(voltages)
    assert v.shape[1] == 4 and len(v) >= STEPS + 1
    assert np.all(np.isfinite(v))
    assert v.min() >= V_MIN and v.max() <= V_MAX
    assert node.value("/sim_plant", "voltage_dropped") == "0"


def _key(tmp_path, text: str | None, mode: int = 0o600) -> str:
    path = tmp_path / "rig.key"
    if text is not None:
        path.write_text(text)
        os.chmod(path, mode)
    return str(path)


GOOD_KEY = "00112233445566778899aabbccddeeff" * 2

REFUSED_AT_START = [     # (package, executable, the node's section, bad values, the name the message must carry)
    ("hb_plant", "hardware_plant", "hardware_plant", lambda t: {"link_layout_version": 2,
                                                                "link_key_file": _key(t, None)}, "link_key_file"),
    ("hb_plant", "hardware_plant", "hardware_plant", lambda t: {"link_layout_version": 2,
                                                                "link_key_file": _key(t, GOOD_KEY, 0o644)},
     "link_key_file"),
    ("hb_plant", "hardware_plant", "hardware_plant", lambda t: {"link_layout_version": 2,
                                                                "link_key_file": _key(t, "not hex at all")},
     "link_key_file"),
    ("hb_plant", "hardware_plant", "hardware_plant", lambda t: {"link_layout_version": 3}, "link_layout_version"),
    ("hb_plant", "sim_plant", "sim_plant", lambda t: {"control_period": 1.0}, "control_period"),
    ("hb_plant", "rig_emulator", "rig_emulator", lambda t: {"fault_channel": 9}, "fault_channel"),
    ("hb_controller", "sfc_controller", "sfc_controller", lambda t: {"control_period": 0.0}, "control_period"),
    ("hb_valve_driver", "valve_driver", "valve_driver", lambda t: {"watchdog_timeout": -1.0}, "watchdog_timeout"),
    ("hb_bag", "bag_recorder", "bag_recorder", lambda t: {"output": "/proc/no/such/bag"}, "output"),
    ("hb_bag", "bag_replay", "bag_replay", lambda t: {"bag": str(t / "no_bag")}, "bag"),
    ("hb_console", "foxglove_server", "hb_console", lambda t: {"port": 70000}, "port"),
    ("hb_bringup", "rig_container", "valve_driver", lambda t: {"rolloff_corner": -5.0}, "rolloff_corner"),
]


@pytest.mark.parametrize("package, name, section, bad, parameter", REFUSED_AT_START,
                         ids=[f"{c[1]}-{c[4]}-{i}" for i, c in enumerate(REFUSED_AT_START)])
def test_a_bad_parameter_at_start_up_exits_2_naming_it_without_a_traceback(tmp_path, package, name, section, bad,
                                                                          parameter):
    overrides = tmp_path / "bad.yaml"       # a node's own YAML section outranks -p: the bad values come last
    overrides.write_text(yaml.safe_dump({section: {"ros__parameters": bad(tmp_path)}}))
    out = subprocess.run([str(executable(package, name)), *ros_args([*step_load_files()[:1], overrides])],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert parameter in out.stderr and "Traceback" not in text, text


MALFORMED_PARAMETER_FILES = {     # what the ROS argument parser refuses: the user's input, not a crash
    "yaml-alias": "a: &shared [1]\nsim_plant:\n  ros__parameters:\n    x: *shared\n",
    "not-a-mapping": "- just\n- a list\n",
}


@pytest.mark.parametrize("content", MALFORMED_PARAMETER_FILES.values(), ids=MALFORMED_PARAMETER_FILES.keys())
@pytest.mark.parametrize("package, name", [("hb_plant", "sim_plant"), ("hb_bringup", "rig_container")])
def test_a_malformed_parameter_file_exits_2_naming_it_without_a_traceback(tmp_path, package, name, content):
    bad = tmp_path / "bad.yaml"
    bad.write_text(content)
    out = subprocess.run([str(executable(package, name)), *ros_args([bad])], capture_output=True, text=True,
                         timeout=60, cwd=tmp_path)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert "invalid ROS arguments" in out.stderr and str(bad) in out.stderr and "Traceback" not in text, text
