"""The project's own error types."""

from __future__ import annotations


class ParameterError(ValueError):
    """A parameter value outside its allowed range or of the wrong shape.

    The message always names the parameter and says what is allowed, so it can be
    shown to a user unchanged (start-up log, ``ros2 param set`` reason).
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}' = {value!r} is invalid: allowed {allowed}")


def require_range(name: str, value: float, low: float, high: float,
                  *, low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as float if it lies in the interval, else raise ParameterError.

    Args:
        name: parameter name, for the message.
        value: the value to check (NaN is always refused).
        low, high: interval bounds.
        low_open, high_open: exclude the bound itself.

    Raises:
        ParameterError: value outside the interval or not finite.
    """
    v = float(value)
    lo_ok = v > low if low_open else v >= low
    hi_ok = v < high if high_open else v <= high
    if not (lo_ok and hi_ok):
        raise ParameterError(name, value, f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}")
    return v
