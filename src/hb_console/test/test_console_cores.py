"""The console's cores: schema text, rate limits and send queue, parameter mapping, layout (no node)."""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from hb_bag.bag import rig_typestore
from hb_model.errors import ParameterError
from mcap_ros2._dynamic import generate_dynamic
from rcl_interfaces.msg import ParameterType, ParameterValue

from hb_console import (ConversionError, RateLimiter, SchemaError, SendQueue, from_ros, parse_rate_limits,
                        schema_text, split_name, to_ros)
from hb_console.layout import LAYOUT_FILE, check_layout, check_path, layout_text, rig_layout, rig_topic_types
from hb_console.schema import SEPARATOR, installed_schema_text

PACKAGE = Path(__file__).resolve().parents[1]


def _decode(type_name: str, cdr: bytes):
    return generate_dynamic(type_name, installed_schema_text(type_name))[type_name](bytes(cdr))


def test_schema_text_decodes_the_cdr_of_every_rig_type_with_an_independent_decoder():
    store = rig_typestore()
    stamp = store.types["builtin_interfaces/msg/Time"](sec=12, nanosec=345)
    header = store.types["std_msgs/msg/Header"](stamp=stamp, frame_id="bearing")
    state = store.types["hb_msgs/msg/ShaftState"](header=header, displacement=np.array([1e-7, -2e-7]),
                                                 velocity=np.array([3e-4, -4e-4]))
    got = _decode("hb_msgs/msg/ShaftState", store.serialize_cdr(state, "hb_msgs/msg/ShaftState"))
    assert list(got.displacement) == [1e-7, -2e-7] and list(got.velocity) == [3e-4, -4e-4]
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (12, 345, "bearing")
    load = store.types["hb_msgs/msg/BearingLoad"](header=header, magnitude=100.0, angle=-math.pi / 2)
    got = _decode("hb_msgs/msg/BearingLoad", store.serialize_cdr(load, "hb_msgs/msg/BearingLoad"))
    assert (got.magnitude, got.angle) == (100.0, -math.pi / 2)
    kv = store.types["diagnostic_msgs/msg/KeyValue"](key="commands", value="7")
    status = store.types["diagnostic_msgs/msg/DiagnosticStatus"](level=b"\x01"[0], name="/sfc_controller",
                                                                 message="running", hardware_id="hbrig", values=[kv])
    array = store.types["diagnostic_msgs/msg/DiagnosticArray"](header=header, status=[status])
    got = _decode("diagnostic_msgs/msg/DiagnosticArray", store.serialize_cdr(array,
                                                                             "diagnostic_msgs/msg/DiagnosticArray"))
    assert got.status[0].name == "/sfc_controller" and got.status[0].level == 1
    assert (got.status[0].values[0].key, got.status[0].values[0].value) == ("commands", "7")


def test_schema_text_lists_each_dependency_once_after_the_definition():
    text = schema_text("diagnostic_msgs/msg/DiagnosticArray")
    assert text.startswith(Path(get_package_share_directory("diagnostic_msgs"), "msg",
                                "DiagnosticArray.msg").read_text().rstrip("\n"))
    deps = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert deps == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time", "MSG: diagnostic_msgs/DiagnosticStatus",
                    "MSG: diagnostic_msgs/KeyValue"]
    assert text.count(SEPARATOR) == len(deps)


def test_schema_text_of_a_missing_or_malformed_type_is_refused():
    definitions = {("pkg", "A"): "int32 X=3\nstring<=8 s\npkg/B[] bs  # a comment\nC[3] cs\n",
                   ("pkg", "B"): "float64 v\n", ("pkg", "C"): "pkg/B b\n"}
    text = schema_text("pkg/msg/A", lambda p, n: definitions[(p, n)])
    assert [line for line in text.splitlines() if line.startswith("MSG:")] == ["MSG: pkg/B", "MSG: pkg/C"]
    with pytest.raises(SchemaError, match="not installed"):
        schema_text("no_such_pkg/msg/A")
    with pytest.raises(SchemaError, match="no definition"):
        schema_text("hb_msgs/msg/NoSuchType")
    with pytest.raises(SchemaError, match="not a message type"):
        schema_text("ShaftState")


def test_rate_limits_parse_and_refuse_naming_the_entry():
    assert parse_rate_limits(["/diagnostics:0", "/bearing/state:250.5", ""], 100.0) == {
        "/diagnostics": 0.0, "/bearing/state": 250.5}
    for bad in ("/bearing/state", "/bearing/state:-1", "/bearing/state:nan", ":5", "/x:fast"):
        with pytest.raises(ParameterError, match="topic_rate_limits"):
            parse_rate_limits([bad], 100.0)
    with pytest.raises(ParameterError, match="rate_limit"):
        parse_rate_limits([], -1.0)


def test_rate_limiter_decimates_a_1khz_topic_to_100hz_and_passes_unlimited_ones():
    limiter = RateLimiter({"/diagnostics": 0.0}, 100.0)
    period = 1_000_000      # 1 kHz in ns, with 10 % jitter
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.9, 1.1, 2000) * period).astype(int)
    kept = [int(x) for x in t if limiter.admit("/bearing/state", int(x))]
    assert 180 <= len(kept) <= 201                  # 2 s at 100 Hz
    assert np.diff(kept).min() >= 10_000_000        # never two within 10 ms
    assert limiter.limited["/bearing/state"] == 2000 - len(kept)
    assert all(limiter.admit("/diagnostics", int(x)) for x in t[:50])


def test_send_queue_drops_the_oldest_when_full_and_never_blocks():
    q: SendQueue[int] = SendQueue(3)
    for i in range(10):
        q.put(i)
    assert q.dropped == 7 and len(q) == 3
    assert [q.get(0.0), q.get(0.0), q.get(0.0)] == [7, 8, 9]
    assert q.get(0.01) is None
    got: list[int | None] = []
    reader = threading.Thread(target=lambda: got.append(q.get(5.0)))
    reader.start()
    q.put(42)
    reader.join(5.0)
    assert got == [42]
    q.close()
    assert q.get(5.0) is None and q.closed
    with pytest.raises(ParameterError, match="queue_capacity"):
        SendQueue(0)


def test_parameter_values_convert_to_the_declared_type_or_are_refused_with_the_reason():
    v = to_ros(2, ParameterType.PARAMETER_DOUBLE, "/sfc_controller.lqr_velocity_weight")
    assert v.type == ParameterType.PARAMETER_DOUBLE and v.double_value == 2.0 and isinstance(v.double_value, float)
    v = to_ros([-10, -20.5], ParameterType.PARAMETER_DOUBLE_ARRAY, "p")
    assert list(v.double_array_value) == [-10.0, -20.5]
    assert to_ros(3.0, ParameterType.PARAMETER_INTEGER, "p").integer_value == 3
    assert list(to_ros(["a", "b"], ParameterType.PARAMETER_STRING_ARRAY, "p").string_array_value) == ["a", "b"]
    for value, ros_type, why in ((True, ParameterType.PARAMETER_DOUBLE, "does not fit"),
                                 (3.5, ParameterType.PARAMETER_INTEGER, "does not fit"),
                                 ("lqr", ParameterType.PARAMETER_BOOL, "does not fit"),
                                 (float("inf"), ParameterType.PARAMETER_DOUBLE, "not a finite"),
                                 ([1.0, "x"], ParameterType.PARAMETER_DOUBLE_ARRAY, "does not fit"),
                                 (1.0, ParameterType.PARAMETER_DOUBLE_ARRAY, "double_array")):
        with pytest.raises(ConversionError, match=why):
            to_ros(value, ros_type, "/n.p")
    assert from_ros(ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[1.5, 2.0])) == [
        1.5, 2.0]
    assert from_ros(ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="lqr")) == "lqr"
    assert from_ros(ParameterValue(type=ParameterType.PARAMETER_NOT_SET)) is None
    assert split_name("/sfc_controller.qos_overrides./clock.depth") == ("/sfc_controller", "qos_overrides./clock.depth")
    for bad in ("sfc_controller.poles", "/sfc_controller", "/sfc_controller."):
        with pytest.raises(ConversionError):
            split_name(bad)


def test_the_shipped_layout_is_the_generated_one_and_names_only_existing_topics_and_fields():
    shipped = PACKAGE / "foxglove" / LAYOUT_FILE
    assert shipped.read_text() == layout_text(), "regenerate: ros2 run hb_console write_layout " + str(shipped)
    installed = Path(get_package_share_directory("hb_console")) / "foxglove" / LAYOUT_FILE
    layout = json.loads(installed.read_text())
    assert check_layout(layout) == []
    panels = layout["configById"]
    assert panels["Plot!orbit"]["xAxisVal"] == "custom" and "Parameters!rig" in panels
    assert panels["DiagnosticSummary!rig"]["topicToRender"] == "/diagnostics"
    voltages = [s["value"] for s in panels["Plot!voltage"]["paths"]]
    assert voltages == [f"/valve/voltage_command.voltage[{i}]" for i in range(4)]


def test_layout_check_finds_unknown_topics_fields_and_services():
    types = rig_topic_types()
    assert check_path("/bearing/state.displacement[0]", types, {}) is None
    assert check_path("/bearing/state.header.stamp.sec", types, {}) is None
    assert check_path("/diagnostics.status[:]{name==\"/sfc_controller\"}.message", types, {}) is None
    assert "no such topic" in str(check_path("/bearing/shaft.displacement[0]", types, {}))
    assert "has no field 'displacment'" in str(check_path("/bearing/state.displacment[0]", types, {}))
    assert "not an array" in str(check_path("/bearing/load.magnitude[0]", types, {}))
    assert "has no field 'x'" in str(check_path("/bearing/load.header.x", types, {}))
    assert "script output" in str(check_path("/studio_script/orbit_um.dz_um", types,
                                             {"/studio_script/orbit_um": {"dx_um"}}))
    layout = rig_layout()
    layout["configById"]["Plot!voltage"]["paths"][0]["value"] = "/valve/voltage_command.volts[0]"
    layout["configById"]["CallService!stop"]["serviceName"] = "/hb_console/halt"
    problems = check_layout(layout)
    assert len(problems) == 2 and "volts" in problems[0] and "/hb_console/halt" in problems[1]
