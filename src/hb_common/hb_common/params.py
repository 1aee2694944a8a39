"""Declaring a node's parameters from its ``ParamSpec`` table.

``declare_parameters`` declares each row (description, unit, range and read-only flag
go into the descriptor, so ``ros2 param describe`` shows them), checks the start-up
values and returns them as a frozen, typed snapshot (``param_spec.snapshot_type``). As
ros2/demos does, a set is decided in the on-set callback (range check, then the node's
``check``), which refuses a bad value with a reason naming the parameter and its
allowed range (what ``ros2 param set`` prints), and applied in the post-set callback
(the node's ``apply`` gets the new snapshot).
"""

from __future__ import annotations

import array
import math
from typing import Any, Callable, Sequence

from hb_model.errors import ParameterError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from hb_core.param_spec import ParamSnapshot, ParamSpec, snapshot


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of ``spec``: description with unit, range, read-only flag."""
    text = f"{spec.description} [{spec.unit}]" if spec.unit else spec.description
    d = ParameterDescriptor(description=text, read_only=spec.read_only,
                            additional_constraints=f"allowed: {spec.allowed()}")
    scalar = not isinstance(spec.default, (list, tuple, str, bool))
    if scalar and (spec.low is not None or spec.high is not None):
        lo = -math.inf if spec.low is None else spec.low
        hi = math.inf if spec.high is None else spec.high
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(max(lo, -2**31)), to_value=int(min(hi, 2**31 - 1)),
                                            step=0)]
        elif math.isfinite(lo) and math.isfinite(hi):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


Check = Callable[[ParamSnapshot, dict[str, Any]], "str | None"]
"""(candidate snapshot, changed values) -> a refusal reason, or None to accept. Decides only."""
Apply = Callable[[ParamSnapshot, dict[str, Any]], None]
"""(new snapshot, changed values): make the running node follow an accepted set."""


def declare_parameters(node: Node, specs: Sequence[ParamSpec], *, check: Check | None = None,
                       apply: Apply | None = None) -> ParamSnapshot:
    """Declare ``specs`` on ``node`` and return their start-up values as a frozen snapshot.

    Args:
        node: the node.
        specs: the parameter table.
        check: called in the on-set callback with the candidate snapshot and the changed
            (already range-checked) values of a set of writable parameters; returns a
            refusal reason or None. It must not change the node.
        apply: called in the post-set callback with the new snapshot and the changed
            values, once the set has been accepted.

    Raises:
        ParameterError: a start-up value (from YAML or the command line) is not allowed.
    """
    by_name = {s.name: s for s in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        value = node.declare_parameter(spec.name, default, descriptor(spec)).value
        if isinstance(spec.default, float) and isinstance(value, int):
            value = float(value)
        if isinstance(value, array.array):
            value = list(value)
        spec.check(value)
        values[spec.name] = value
    current = [snapshot(specs, values, f"{type(node).__name__}Parameters")]

    def changed_values(params: list[Parameter]) -> dict[str, Any]:
        # rclpy hands array parameters over as array.array: the tables speak lists
        out = {}
        for p in params:
            if p.name in by_name:
                value = list(p.value) if isinstance(p.value, array.array) else p.value
                if isinstance(by_name[p.name].default, float) and isinstance(value, int):
                    value = float(value)
                out[p.name] = value
        return out

    def validate(params: list[Parameter]) -> SetParametersResult:
        changed = changed_values(params)
        for name, value in changed.items():
            try:
                by_name[name].check(value)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
        if changed and check is not None:
            reason = check(current[0].replace(**changed), changed)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def after_set(params: list[Parameter]) -> None:
        changed = changed_values(params)
        if changed:
            current[0] = current[0].replace(**changed)
            if apply is not None:
                apply(current[0], changed)

    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(after_set)
    return current[0]
