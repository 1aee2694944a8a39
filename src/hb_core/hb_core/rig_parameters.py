"""What the shared rig parameters describe: the valve model and the four valves, the film, the voltage range,
the safe voltage.

One home for building these from parameter values (no ROS import): the plant, the
controller, the valve driver and the hardware plant all read the same rows of
``param_spec.SHARED_PARAMETERS`` and ``VOLTAGE_LIMIT_PARAMETERS``. The cores raise
their own errors; this layer names the parameter.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Any, Iterable, Iterator, Mapping

import numpy as np
from hb_model.bearing import N_RECESSES, BearingParameters, FilmCoefficients, bearing_model
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel, VoltageRange, perturbed_valve

from hb_core.param_spec import VALVE_POLE_SCALE

__all__ = ["bearing_from_parameters", "film_from_parameters", "film_summary", "format_poles", "parameter_names",
           "safe_voltage", "valve_from_parameters", "valves_from_parameters", "voltage_range_from_parameters"]


def format_poles(poles: Iterable[complex]) -> str:
    """Poles (rad/s) as a reader wants them in a log line: "-3443.500, -144.700, -2.100, 0.300"."""
    return ", ".join(f"{p.real:.3f}" + (f"{p.imag:+.3f}j" if p.imag else "") for p in poles)


def film_summary(p: Mapping[str, Any]) -> str:
    """The film of the parameters and the open-loop poles it gives the bearing, for a start-up log line."""
    film = film_from_parameters(p)
    poles = bearing_model(bearing_from_parameters(p)).open_loop_poles
    return (f"film K = {film.stiffness.ravel().tolist()} N/m, C = {film.damping.ravel().tolist()} N s/m; "
            f"open-loop poles (rad/s) {format_poles(poles)}")


def film_from_parameters(p: Mapping[str, Any]) -> FilmCoefficients:
    """The film of ``film_stiffness`` / ``film_damping`` (``FILM_PARAMETERS``).

    Raises:
        ParameterError: naming ``film_stiffness`` or ``film_damping``.
    """
    return FilmCoefficients.of(p["film_stiffness"], p["film_damping"])


def bearing_from_parameters(p: Mapping[str, Any]) -> BearingParameters:
    """Table 1 with ``supply_pressure`` and the film of ``film_stiffness`` / ``film_damping``."""
    return BearingParameters(supply_pressure=p["supply_pressure"], film=film_from_parameters(p))


def valve_from_parameters(p: Mapping[str, Any]) -> ValveModel:
    """The valve model G(s) of ``valve_numerator`` / ``valve_denominator``.

    Raises:
        ParameterError: naming ``valve_denominator`` or ``valve_numerator`` (the model's fields carry
            the parameter names) if the model refuses them.
    """
    return ValveModel(numerator_bar_per_v=tuple(p["valve_numerator"]), denominator=tuple(p["valve_denominator"]))


def valves_from_parameters(p: Mapping[str, Any]) -> list[ValveModel]:
    """The four valves, recess 1..4: the valve model of ``valve_from_parameters`` with valve k's DC gain times
    ``valve_gain_scale[k]`` and its poles times ``valve_pole_scale[k n:(k + 1) n]`` (n the valve order;
    ``hb_model.valve.perturbed_valve``). All scales 1: the model itself, four times.

    Raises:
        ParameterError: naming ``valve_pole_scale`` unless it holds 4 x the valve order values, or the valve
            parameters as ``valve_from_parameters`` does.
    """
    valve = valve_from_parameters(p)
    order = len(valve.denominator) - 1
    poles = np.asarray(p["valve_pole_scale"], float)
    if poles.size != N_RECESSES * order:
        raise ParameterError("valve_pole_scale", poles.tolist(), f"{N_RECESSES * order} values (4 valves x order "
                             f"{order}), each in [{VALVE_POLE_SCALE.low:g}, {VALVE_POLE_SCALE.high:g}]")
    gains = p["valve_gain_scale"]
    if all(g == 1.0 for g in gains) and np.all(poles == 1.0):
        return [valve] * N_RECESSES
    return [perturbed_valve(valve, gains[i], tuple(poles[i * order:(i + 1) * order])) for i in range(N_RECESSES)]


def voltage_range_from_parameters(p: Mapping[str, Any]) -> VoltageRange:
    """[``voltage_min``, ``voltage_max``] (V).

    Raises:
        ParameterError: naming ``voltage_max`` unless voltage_min < voltage_max.
    """
    try:
        return VoltageRange.of(p["voltage_min"], p["voltage_max"])
    except ValueError as err:
        raise ParameterError("voltage_max", p["voltage_max"], f"> voltage_min = {p['voltage_min']:g} V") from err


def safe_voltage(p: Mapping[str, Any]) -> float:
    """The voltage that holds ``bias_pressure`` on a valve of the configured model (V), P_0 / G(0).

    Not clipped: the consumers clip it into their voltage range.
    """
    return valve_from_parameters(p).voltage_for_pressure(p["bias_pressure"])


@contextmanager
def parameter_names(p: Mapping[str, Any], names: Mapping[str, str]) -> Iterator[None]:
    """Translate a core's ParameterError about its own argument into one naming the node parameter.

    ``names`` maps the core's argument names to parameter names, e.g. ``{"speed":
    "shaft_speed_rpm"}`` (the core works in rad/s, the parameter is in rpm): the message
    names the parameter with the user's value and says what the core refused.
    """
    try:
        yield
    except ParameterError as err:
        if err.name not in names:
            raise
        param = names[err.name]
        raise ParameterError(param, p[param], f"{err.allowed} for {err.name} = {err.value!r}") from err
