"""Declaring a node's parameters from its ``ParamSpec`` table.

``declare_parameters`` declares each row (description, unit, range and read-only flag
go into the descriptor, so ``ros2 param describe`` shows them), checks the start-up
values, and installs a set-parameters callback that refuses a bad value with a reason
naming the parameter and its allowed range; that reason is what ``ros2 param set``
prints.
"""

from __future__ import annotations

import array
import math
from typing import Any, Callable, Sequence

from hb_model.errors import ParameterError
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from hb_common.param_spec import ParamSpec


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


def declare_parameters(node: Node, specs: Sequence[ParamSpec],
                       on_change: Callable[[dict[str, Any]], str | None] | None = None) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their start-up values by name.

    Args:
        node: the node.
        specs: the parameter table.
        on_change: called with the changed (already range-checked) values when a
            writable parameter is set; returns a refusal reason or None to accept.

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
        spec.check(value)
        values[spec.name] = value

    def validate(params: list[Parameter]) -> SetParametersResult:
        changed = {}
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            # rclpy hands array parameters over as array.array: the tables speak lists
            value = list(p.value) if isinstance(p.value, array.array) else p.value
            try:
                spec.check(value)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
            changed[p.name] = value
        if changed and on_change is not None:
            reason = on_change(changed)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    return values
