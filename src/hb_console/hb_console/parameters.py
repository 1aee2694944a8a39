"""The rig nodes' ROS parameters as the console shows them (no ROS client library).

A parameter ``poles`` of node ``/sfc_controller`` is ``/sfc_controller.poles`` in the app
(foxglove_bridge's naming). Values cross as plain Python values; a value set from the app
is converted to the parameter's declared ROS type (the app sends a whole-valued float as an
integer), or refused with the reason when it cannot be.
"""

from __future__ import annotations

import math
from typing import Any

from rcl_interfaces.msg import ParameterType, ParameterValue

_ARRAY_FIELDS = {ParameterType.PARAMETER_BOOL_ARRAY: "bool_array_value",
                 ParameterType.PARAMETER_INTEGER_ARRAY: "integer_array_value",
                 ParameterType.PARAMETER_DOUBLE_ARRAY: "double_array_value",
                 ParameterType.PARAMETER_STRING_ARRAY: "string_array_value",
                 ParameterType.PARAMETER_BYTE_ARRAY: "byte_array_value"}
_SCALAR_FIELDS = {ParameterType.PARAMETER_BOOL: "bool_value", ParameterType.PARAMETER_INTEGER: "integer_value",
                  ParameterType.PARAMETER_DOUBLE: "double_value", ParameterType.PARAMETER_STRING: "string_value"}
FLOAT_TYPES = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY)


class ConversionError(ValueError):
    """A value the app sent that the parameter's type cannot take; the message says why."""


def foxglove_name(node: str, parameter: str) -> str:
    """'/sfc_controller', 'poles' -> '/sfc_controller.poles'."""
    return f"{node}.{parameter}"


def split_name(name: str) -> tuple[str, str]:
    """'/sfc_controller.poles' -> ('/sfc_controller', 'poles'); node names hold no '.', parameter names may."""
    node, sep, parameter = name.partition(".")
    if not sep or not node.startswith("/") or not parameter:
        raise ConversionError(f"{name!r} is not a parameter name of the form /node.parameter")
    return node, parameter


def from_ros(value: ParameterValue) -> Any:
    """The Python value of a ROS ParameterValue (lists for arrays; None when not set)."""
    if value.type in _SCALAR_FIELDS:
        return getattr(value, _SCALAR_FIELDS[value.type])
    if value.type in _ARRAY_FIELDS:
        items = getattr(value, _ARRAY_FIELDS[value.type])
        if value.type == ParameterType.PARAMETER_BYTE_ARRAY:
            return bytes(b[0] if isinstance(b, bytes) else b for b in items)
        return [v.item() if hasattr(v, "item") else v for v in items]
    return None


def _scalar(value: Any, ros_type: int, name: str) -> Any:
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ros_type == ParameterType.PARAMETER_BOOL and isinstance(value, bool):
        return value
    if ros_type == ParameterType.PARAMETER_INTEGER and number and float(value).is_integer():
        return int(value)
    if ros_type == ParameterType.PARAMETER_DOUBLE and number:
        if not math.isfinite(float(value)):
            raise ConversionError(f"{name}: {value!r} is not a finite number")
        return float(value)
    if ros_type == ParameterType.PARAMETER_STRING and isinstance(value, str):
        return value
    raise ConversionError(f"{name}: {value!r} does not fit the parameter's type {type_label(ros_type)}")


def to_ros(value: Any, ros_type: int, name: str = "value") -> ParameterValue:
    """``value`` as a ParameterValue of ``ros_type`` (int -> double where the parameter is a double).

    Raises:
        ConversionError: the value cannot be of that type (says which and why).
    """
    out = ParameterValue(type=ros_type)
    if ros_type in _SCALAR_FIELDS:
        setattr(out, _SCALAR_FIELDS[ros_type], _scalar(value, ros_type, name))
        return out
    if ros_type in _ARRAY_FIELDS and isinstance(value, (list, tuple)):
        if ros_type == ParameterType.PARAMETER_BYTE_ARRAY:
            raise ConversionError(f"{name}: byte arrays are not set from the console")
        element = {ParameterType.PARAMETER_BOOL_ARRAY: ParameterType.PARAMETER_BOOL,
                   ParameterType.PARAMETER_INTEGER_ARRAY: ParameterType.PARAMETER_INTEGER,
                   ParameterType.PARAMETER_DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE,
                   ParameterType.PARAMETER_STRING_ARRAY: ParameterType.PARAMETER_STRING}[ros_type]
        setattr(out, _ARRAY_FIELDS[ros_type], [_scalar(v, element, name) for v in value])
        return out
    raise ConversionError(f"{name}: {value!r} does not fit the parameter's type {type_label(ros_type)}")


def type_label(ros_type: int) -> str:
    names = {v: k for k, v in vars(ParameterType).items() if k.startswith("PARAMETER_") and isinstance(v, int)}
    return names.get(ros_type, str(ros_type)).removeprefix("PARAMETER_").lower()
