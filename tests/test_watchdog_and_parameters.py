"""Valve-driver watchdog and parameter refusal, on real node processes."""

from __future__ import annotations

import subprocess
import time

import pytest
import yaml
from hb_common import qos, topics
from hb_common.testing import ERROR, OK, DiagnosticsProbe
from hb_experiments.processes import NodeProcess, executable, ros_args
from hb_bringup.config_files import step_load_files
from hb_msgs.msg import RecessPressure, ValveVoltage
from hb_model.valve import ValveModel

pytestmark = pytest.mark.graph     # starts node processes over DDS

TIMEOUT = 30.0


def test_watchdog_sends_safe_voltage_and_reports_error_then_recovers(tmp_path, probe):
    files = step_load_files()[:1]
    safe = ValveModel().voltage_for_pressure(1.5e6)
    voltages: list[list[float]] = []
    probe.node.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, lambda m: voltages.append(list(m.voltage)),
                                   qos.RIG_DATA)
    driver = DiagnosticsProbe(probe.node).of("/valve_driver")
    pub = probe.node.create_publisher(RecessPressure, topics.PRESSURE_COMMAND, qos.RIG_DATA)

    def send() -> None:
        msg = RecessPressure(pressure=[2.0e6, 1.5e6, 1.0e6, 1.5e6])
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        pub.publish(msg)
    with NodeProcess("hb_valve_driver", "valve_driver", ros_args(files), log_path=tmp_path / "vd.log") as proc:
        # No controller yet: the driver holds the bias pressure, waiting (OK), not tripped.
        probe.spin_until(lambda: voltages and any("waiting" in s.message for s in driver.history),
                         "the safe voltage while waiting", proc, seen=lambda: driver)
        assert all(abs(v - safe) < 1e-9 for v in voltages[-1])
        assert all(s.level == OK for s in driver.history), [s.message for s in driver.history]
        # Commands flow, then stop: after watchdog_timeout the watchdog trips (ERROR, bias pressure).
        probe.spin_until(lambda: send() or any(s.level == OK and s.message == "running"
                                               for s in driver.history), "the driver to run", proc,
                         seen=lambda: driver)
        probe.spin_until(lambda: any(s.level == ERROR for s in driver.history),
                         "the watchdog to trip", proc, seen=lambda: driver)
        probe.spin_until(lambda: all(abs(v - safe) < 1e-9 for v in voltages[-1]), "the safe voltage", proc)
        assert "watchdog" in [s for s in driver.history if s.level == ERROR][-1].message
        # Valid commands again: the watchdog clears and the inverse valve drives the output.
        n_before = driver.count

        def send_and_cleared() -> bool:
            send()
            return any(s.level == OK for s in driver.since(n_before))
        probe.spin_until(send_and_cleared, "the watchdog to clear", proc, seen=lambda: driver)
        assert voltages[-1][0] > voltages[-1][1] > voltages[-1][2]


def _start_with(tmp_path, package: str, name: str, values: dict) -> subprocess.CompletedProcess:
    # A node's own YAML section outranks -p, so the bad values come in a last YAML file.
    overrides = tmp_path / f"{name}.yaml"
    overrides.write_text(yaml.safe_dump({name: {"ros__parameters": values}}))
    return subprocess.run([str(executable(package, name)), *ros_args([*step_load_files()[:1], overrides])],
                          capture_output=True, text=True, timeout=TIMEOUT)


def test_out_of_range_parameter_is_refused_at_start_up_naming_it(tmp_path):
    out = _start_with(tmp_path, "hb_valve_driver", "valve_driver", {"voltage_min": 5.0, "voltage_max": 1.0})
    assert out.returncode == 2
    assert "voltage_max" in out.stderr and "voltage_min" in out.stderr
    out = _start_with(tmp_path, "hb_valve_driver", "valve_driver", {"rolloff_corner": -5.0})
    assert out.returncode == 2
    assert "rolloff_corner" in out.stderr
    out = _start_with(tmp_path, "hb_controller", "sfc_controller", {"bias_pressure": 4.0e6})
    assert out.returncode == 2
    assert "bias_pressure" in out.stderr
    out = _start_with(tmp_path, "hb_plant", "sim_plant", {"load_profile": "earthquake"})
    assert out.returncode == 2
    assert "load_profile" in out.stderr and "step" in out.stderr


def test_out_of_range_parameter_is_refused_at_set_time_naming_it(tmp_path, probe):
    with NodeProcess("hb_valve_driver", "valve_driver", ros_args(step_load_files()[:1]),
                     log_path=tmp_path / "vd.log") as proc:
        refused = probe.set_parameter("/valve_driver", "watchdog_timeout", -1.0, proc)
        assert not refused.successful
        assert "watchdog_timeout" in refused.reason and "0.001" in refused.reason
        accepted = probe.set_parameter("/valve_driver", "watchdog_timeout", 0.2, proc)
        assert accepted.successful, accepted.reason


def test_a_lowered_watchdog_timeout_trips_in_the_new_time(tmp_path, probe):
    """Set at run time, watchdog_timeout changes both the timeout and the period of the check."""
    overrides = tmp_path / "slow_watchdog.yaml"
    overrides.write_text(yaml.safe_dump({"valve_driver": {"ros__parameters": {"watchdog_timeout": 10.0}}}))
    safe = ValveModel().voltage_for_pressure(1.5e6)
    safe_at: list[float] = []
    answers: list[list[float]] = []

    def on_voltage(m: ValveVoltage) -> None:
        answers.append(list(m.voltage))
        if not safe_at and all(abs(v - safe) < 1e-9 for v in m.voltage):
            safe_at.append(time.monotonic())
    probe.node.create_subscription(ValveVoltage, topics.VOLTAGE_COMMAND, on_voltage, qos.RIG_DATA)
    pub = probe.node.create_publisher(RecessPressure, topics.PRESSURE_COMMAND, qos.RIG_DATA)

    def send() -> None:
        msg = RecessPressure(pressure=[2.0e6, 1.5e6, 1.0e6, 1.5e6])
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        pub.publish(msg)
    with NodeProcess("hb_valve_driver", "valve_driver", ros_args([*step_load_files()[:1], overrides]),
                     log_path=tmp_path / "vd.log") as proc:
        probe.spin_until(lambda: send() or len(answers) > 5, "the driver to answer commands", proc)
        assert probe.set_parameter("/valve_driver", "watchdog_timeout", 0.3, proc).successful
        send()
        last_command = time.monotonic()
        safe_at.clear()
        probe.spin_until(lambda: bool(safe_at), "the watchdog to trip at the lowered timeout", proc)
        elapsed = safe_at[0] - last_command
        print(f"watchdog tripped {elapsed:.3f} s after the last command (timeout 0.3 s, was 10 s)")
        # not before the new timeout; long before the old one or its 5 s check period
        assert 0.3 <= elapsed < 3.0
