"""Conversion between hb_msgs messages and numpy arrays, with validation.

Receivers never trust a message: ``*_from_msg`` return ``None`` and a reason for any
array of the wrong length or with a non-finite value, so the node can drop, count and
report it.

``*_msg`` build ROS message objects, for any publisher. ``*_out`` build the same messages as
``rig_cdr.RigMessage``, for the control path's publishers only (``LINKS.publisher``, which encode
them with ``struct``): no ROS message object on the hot path (docs/realtime.md, "Message
conversion and the per-cycle graph query").
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from hb_core.rig_cdr import RigMessage, message
from hb_msgs.msg import BearingLoad, HeldVoltage, RecessPressure, ShaftState, ValveVoltage
from numpy.typing import NDArray

NS_PER_S = 1_000_000_000
FRAME_ID = "bearing"
"""header.frame_id of rig data: x, y axes of the bearing (paper Figure 3)."""

Checked = tuple[NDArray[np.float64] | None, str]


def ns_to_stamp(ns: int) -> Time:
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def _stamped(msg: Any, stamp_ns: int) -> Any:
    """``msg`` with its header filled in place: cheaper than a new Time per message (docs/realtime.md, "Message
    conversion and the per-cycle graph query")."""
    header = msg.header
    header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, NS_PER_S)
    header.frame_id = FRAME_ID
    return msg


def _floats(values: Sequence[float] | NDArray[np.float64]) -> list[float]:
    """Python floats for a float64[] field: ``tolist``, cheaper than converting each element (docs/realtime.md,
    "Message conversion and the per-cycle graph query")."""
    return np.asarray(values, dtype=float).tolist()


def _finite_vector(values: Sequence[float], length: int, what: str) -> Checked:
    if len(values) != length:
        return None, f"{what} has {len(values)} elements, expected {length}"
    if not all(map(math.isfinite, values)):     # on a few elements: cheaper than np.isfinite (docs/realtime.md)
        return None, f"{what} has a non-finite value"
    return np.asarray(values, dtype=float), ""


def state_from_msg(msg: ShaftState, *, require_velocity: bool = True) -> Checked:
    """x = [delta_x, v_x, delta_y, v_y] (m, m/s) or (None, reason).

    With ``require_velocity`` false, a message without velocity (a rig that measures
    displacement only) is accepted and its velocities are NaN: the receiver must not
    read them (the controller's estimator uses the displacements only).
    """
    d, why = _finite_vector(msg.displacement, 2, "displacement")
    if d is None:
        return None, why
    if not require_velocity and len(msg.velocity) == 0:
        return np.array([d[0], np.nan, d[1], np.nan]), ""
    v, why = _finite_vector(msg.velocity, 2, "velocity")
    if v is None:
        return None, why
    return np.array([d[0], v[0], d[1], v[1]]), ""


def state_msg(stamp_ns: int, x: NDArray[np.float64], *, with_velocity: bool = True) -> ShaftState:
    msg = _stamped(ShaftState(), stamp_ns)
    msg.displacement = [float(x[0]), float(x[2])]
    msg.velocity = [float(x[1]), float(x[3])] if with_velocity else []
    return msg


def _out(stamp_ns: int, **fields: Any) -> RigMessage:
    """A rig message of rig data (``FRAME_ID``) stamped ``stamp_ns``, for a control-path publisher."""
    return message(*divmod(stamp_ns, NS_PER_S), FRAME_ID, **fields)


def state_out(stamp_ns: int, x: NDArray[np.float64], *, with_velocity: bool = True) -> RigMessage:
    """``state_msg`` for a control-path publisher."""
    return _out(stamp_ns, displacement=(float(x[0]), float(x[2])),
                velocity=(float(x[1]), float(x[3])) if with_velocity else ())


def pressure_from_msg(msg: RecessPressure) -> Checked:
    """P_s1..P_s4 (Pa) or (None, reason)."""
    return _finite_vector(msg.pressure, 4, "pressure")


def pressure_msg(stamp_ns: int, pressure: NDArray[np.float64]) -> RecessPressure:
    msg = _stamped(RecessPressure(), stamp_ns)
    msg.pressure = _floats(pressure)
    return msg


def pressure_out(stamp_ns: int, pressure: NDArray[np.float64]) -> RigMessage:
    """``pressure_msg`` for a control-path publisher."""
    return _out(stamp_ns, pressure=_floats(pressure))


def voltage_from_msg(msg: ValveVoltage) -> Checked:
    """Valve voltages (V, 4) or (None, reason)."""
    return _finite_vector(msg.voltage, 4, "voltage")


def voltage_msg(stamp_ns: int, voltage: NDArray[np.float64]) -> ValveVoltage:
    msg = _stamped(ValveVoltage(), stamp_ns)
    msg.voltage = _floats(voltage)
    return msg


def voltage_out(stamp_ns: int, voltage: NDArray[np.float64]) -> RigMessage:
    """``voltage_msg`` for a control-path publisher."""
    return _out(stamp_ns, voltage=_floats(voltage))


def held_voltage_msg(stamp_ns: int, sample: int, voltage: NDArray[np.float64], margin_ns: int) -> HeldVoltage:
    msg = _stamped(HeldVoltage(), stamp_ns)
    msg.sample = int(sample)
    msg.margin = margin_ns * 1e-9
    msg.voltage = _floats(voltage)
    return msg


def load_from_msg(msg: BearingLoad) -> tuple[tuple[float, float] | None, str]:
    """(W (N), theta (rad)) or (None, reason)."""
    if not (math.isfinite(msg.magnitude) and math.isfinite(msg.angle)):
        return None, "load has a non-finite value"
    if msg.magnitude < 0.0:
        return None, "load magnitude is negative"
    return (float(msg.magnitude), float(msg.angle)), ""


def load_msg(stamp_ns: int, load: tuple[float, float]) -> BearingLoad:
    msg = _stamped(BearingLoad(), stamp_ns)
    msg.magnitude, msg.angle = float(load[0]), float(load[1])
    return msg


def load_out(stamp_ns: int, load: tuple[float, float]) -> RigMessage:
    """``load_msg`` for a control-path publisher."""
    return _out(stamp_ns, magnitude=float(load[0]), angle=float(load[1]))


def _topic_types() -> dict[str, type]:
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from hb_common import topics
    return {topics.STATE: ShaftState, topics.RECESS_PRESSURE: RecessPressure, topics.LOAD: BearingLoad,
            topics.PRESSURE_COMMAND: RecessPressure, topics.VOLTAGE_COMMAND: ValveVoltage,
            topics.CLOCK: Clock, topics.DIAGNOSTICS: DiagnosticArray}


TOPIC_TYPES: dict[str, type] = _topic_types()
"""Message class of every topic of the rig graph, by (unresolved) topic name."""


def type_name(msg_class: type) -> str:
    """'pkg/msg/Name' of a generated message class."""
    return f"{msg_class.__module__.split('.')[0]}/msg/{msg_class.__name__}"
