"""Property: random parameter sets on every running rig node never crash it, never let an
out-of-range value in, and a refused set changes nothing.

The rig nodes run as real processes (sim_plant waiting for its start, controller, valve
driver, hardware plant unconfigured, rig emulator, bag recorder); hypothesis sets random
names (declared or not) with random types and values through each node's own
SetParameters service, as ``ros2 param set`` does. Every accepted value must pass the
node's ParamSpec; at the end every node is alive and reports, through GetParameters,
exactly the values the accepted sets gave it.

Without a process: generated bad link and key parameters of the hardware plant (key
file missing, readable by others, not hex, too short; ports, layout version) are refused
by the path its constructor and its configure take, naming the parameter.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import pytest
import yaml
from hb_bag.recorder_node import RECORDER_PARAMETERS
from hb_bringup.config_files import config_dir, step_load_files
from hb_core.param_files import node_parameters
from hb_common.testing import rclpy_context, spin_until
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_experiments.processes import NodeProcess, ros_args
from hb_plant.io_link import free_udp_ports
from hb_plant.config import PLANT_PARAMETERS
from hb_core.param_spec import defaults
from hb_model.errors import ParameterError
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS, RIG_EMULATOR_PARAMETERS
from hb_plant.link_key import write_link_key
from hb_plant.target_session import TargetSession
from hb_valve_driver.config import VALVE_DRIVER_PARAMETERS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import rclpy
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python

graph = pytest.mark.graph     # starts node processes over DDS

NODES = {"sim_plant": ("hb_plant", PLANT_PARAMETERS), "sfc_controller": ("hb_controller", CONTROLLER_PARAMETERS),
         "valve_driver": ("hb_valve_driver", VALVE_DRIVER_PARAMETERS),
         "hardware_plant": ("hb_plant", HARDWARE_PLANT_PARAMETERS),
         "rig_emulator": ("hb_plant", RIG_EMULATOR_PARAMETERS), "bag_recorder": ("hb_bag", RECORDER_PARAMETERS)}

values = st.one_of(
    st.booleans(), st.integers(-10**9, 10**9), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=10),
    st.lists(st.text(max_size=8), min_size=1, max_size=3), st.sampled_from(["lqr", "pole_placement", "drop"]),
    st.floats(0.001, 10.0))      # in range for most run-time settable floats (watchdog_timeout, weights)


def in_spec(spec):
    """Values the spec allows (so that sets get accepted too, not only refused)."""
    d = spec.default
    if spec.choices is not None:
        return st.sampled_from(spec.choices)
    if isinstance(d, bool):
        return st.booleans()
    if isinstance(d, str):
        return st.text(max_size=8)
    lo = -1e6 if spec.low is None else spec.low
    hi = 1e6 if spec.high is None else spec.high
    number = st.integers(math.ceil(lo), int(hi)) if isinstance(d, int) else st.floats(lo, hi)
    if isinstance(d, (list, tuple)):
        n = spec.length or len(d)
        return st.lists(st.floats(lo, hi), min_size=n, max_size=n)
    return number


@st.composite
def parameter_sets(draw):
    node = draw(st.sampled_from(sorted(NODES)))
    specs = NODES[node][1]
    writable = [s for s in specs if not s.read_only]
    if writable and draw(st.booleans()):                 # a writable parameter, a value in or out of its range
        spec = draw(st.sampled_from(writable))
        return node, spec.name, draw(st.one_of(in_spec(spec), values))
    name = draw(st.one_of(st.sampled_from([s.name for s in specs]),
                          st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)))
    return node, name, draw(values)


HEX = "0123456789abcdefABCDEF"


@st.composite
def bad_link_parameters(draw):
    """(parameter overrides, what to put at the key path, the parameter that must be named)."""
    kinds = ["missing", "shared", "not_hex", "short", "directory", "empty_path", "port", "source_port", "version"]
    kind = draw(st.sampled_from(kinds + ["unreadable"] * (os.geteuid() != 0)))     # root reads any mode
    if kind == "port":
        name = draw(st.sampled_from(["target_port", "local_port"]))
        return {name: draw(st.one_of(st.integers(-10**6, 0), st.integers(65536, 10**9)))}, None, name
    if kind == "source_port":
        return {"target_source_port": draw(st.one_of(st.integers(-10**6, -1), st.integers(65536, 10**9)))}, \
            None, "target_source_port"
    if kind == "version":
        return {"link_layout_version": draw(st.one_of(st.integers(-10**6, 0), st.integers(3, 10**6)))}, None, \
            "link_layout_version"
    if kind == "empty_path":
        return {"link_layout_version": 2, "link_key_file": ""}, None, "link_key_file"
    if kind == "shared":        # a good key that group or others may read, write or execute
        content = ("good", 0o600 | draw(st.integers(1, 0o077)))
    elif kind == "not_hex":
        text = draw(st.text(min_size=1, max_size=80).filter(lambda t: any(c not in HEX for c in t.strip())))
        content = (text, 0o600)
    elif kind == "short":       # fewer than 16 bytes
        content = (draw(st.binary(min_size=0, max_size=15)).hex(), 0o600)
    elif kind == "unreadable":
        content = ("good", draw(st.sampled_from([0o200, 0o000, 0o100])))
    else:
        content = kind
    return {"link_layout_version": 2}, content, "link_key_file"


def _make_key(path: Path, content) -> None:
    if content == "directory":
        path.mkdir()
    elif content != "missing":
        text, mode = content
        if text == "good":
            write_link_key(path)
        else:
            path.write_text(text)
        os.chmod(path, mode)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(case=bad_link_parameters())
def test_bad_link_and_key_parameters_are_refused_naming_them(case):
    """The hardware plant's start-up checks (each value against its row, then TargetSession, which its
    configure builds again) refuse every generated bad value with a ParameterError naming the parameter."""
    overrides, content, name = case
    with tempfile.TemporaryDirectory() as tmp:
        if content is not None:
            key = Path(tmp) / "rig.key"
            _make_key(key, content)
            overrides = {**overrides, "link_key_file": str(key)}
        with pytest.raises(ParameterError) as refused:
            TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, **overrides))
    assert refused.value.name == name and f"'{name}'" in str(refused.value), (case, str(refused.value))


def test_a_good_key_passes_the_same_path(tmp_path):
    """The property above is not vacuous: the same path with a private hex key of 32 bytes accepts it."""
    key = tmp_path / "rig.key"
    write_link_key(key)
    session = TargetSession(defaults(HARDWARE_PLANT_PARAMETERS, link_layout_version=2, link_key_file=str(key)))
    assert session.key is not None and len(session.key.secret) == 32


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("params")
    files = [*step_load_files(), config_dir() / "hardware.yaml"]
    extra = tmp / "extra.yaml"
    host_port, target_port = free_udp_ports(2)
    extra.write_text(yaml.safe_dump({
        "sim_plant": {"ros__parameters": {"wait_for_start": True}},
        "bag_recorder": {"ros__parameters": {"output": str(tmp / "bag")}},
        "hardware_plant": {"ros__parameters": {"local_port": host_port, "target_port": target_port,
                                               "target_source_port": target_port}},
        "rig_emulator": {"ros__parameters": {"host_port": host_port, "local_port": target_port}}}))
    files.append(extra)
    procs = {name: NodeProcess(pkg, name, ros_args(files), log_path=tmp / f"{name}.log").start()
             for name, (pkg, _) in NODES.items()}
    expected = {name: dict(node_parameters(files, name, specs)) for name, (_, specs) in NODES.items()}
    _wait_for_parameter_services(procs)
    yield procs, expected, {"accepted": 0, "refused": 0}
    for p in procs.values():
        p.stop()


def _wait_for_parameter_services(procs: dict[str, NodeProcess], timeout: float = 120.0) -> None:
    """Discovery of six processes' services, once, before the examples (it is not what is tested)."""
    with rclpy_context() as context:
        node = rclpy.create_node("parameter_property_discovery", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        clients = {name: node.create_client(SetParameters, f"/{name}/set_parameters") for name in procs}

        def missing() -> list[str]:
            return [client.service_name for client in clients.values() if not client.service_is_ready()]

        def alive() -> None:
            for proc in procs.values():
                proc.check_alive()
        spin_until(executor, lambda: not missing(), "every node's set_parameters service", timeout, alive=alive,
                   seen=lambda: f"not yet {missing()}")
        executor.shutdown()
        node.destroy_node()



def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@graph
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=parameter_sets())
def test_random_sets_never_let_a_bad_value_in(rig, probe, case):
    procs, expected, counts = rig
    node, name, value = case
    result = probe.set_parameter(f"/{node}", name, value, procs[node])
    spec = {s.name: s for s in NODES[node][1]}.get(name)
    if result.successful:
        assert spec is not None and not spec.read_only, f"{node} accepted {name} = {value!r}"
        spec.check(value)               # raises: an out-of-range value got in
        expected[node][name] = value
        counts["accepted"] += 1
    else:
        assert result.reason, f"{node} refused {name} = {value!r} without a reason"
        counts["refused"] += 1
    procs[node].check_alive()


@graph
def test_after_the_sets_every_node_runs_with_exactly_the_accepted_values(rig, probe):
    procs, expected, counts = rig
    print(f"parameter sets: {counts}")
    assert counts["accepted"] > 0 and counts["refused"] > 0, counts     # both paths were exercised
    for node, want in expected.items():
        client = probe.node.create_client(GetParameters, f"/{node}/get_parameters")
        probe.spin_until(client.service_is_ready, f"{node}'s parameter service", procs[node])
        future = client.call_async(GetParameters.Request(names=list(want)))
        probe.spin_until(future.done, f"{node}'s parameters", procs[node])
        got = {n: parameter_value_to_python(v) for n, v in zip(want, future.result().values, strict=True)}
        for n, v in want.items():
            assert _same(list(got[n]) if isinstance(got[n], (list, tuple)) else got[n],
                         list(v) if isinstance(v, (list, tuple)) else v), (node, n, got[n], v)
        procs[node].check_alive()
