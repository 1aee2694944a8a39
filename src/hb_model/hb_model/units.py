"""The few non-SI units the project accepts, converted once at the edge (REP 103)."""

from __future__ import annotations

import math

PA_PER_BAR = 1.0e5
"""Pascal per bar: the valve model (paper Eq. 12) maps volts to bar."""

M2_PER_MM2 = 1.0e-6
"""Square metre per square millimetre: Table 1 gives A_e in mm^2."""


def bar_to_pa(p_bar: float) -> float:
    return p_bar * PA_PER_BAR


def deg_to_rad(angle_deg: float) -> float:
    return math.radians(angle_deg)


def rpm_to_rad_per_s(speed_rpm: float) -> float:
    return speed_rpm * 2.0 * math.pi / 60.0
