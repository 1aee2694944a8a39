"""Clipping a few values into a range, once per sample (no ROS import)."""

from __future__ import annotations

from collections.abc import Sequence


def clip_floats(values: Sequence[float], low: float, high: float) -> tuple[list[float], bool]:
    """``values`` clipped into [low, high] as floats, and whether any was clipped.

    On the four pressures or voltages of a cycle, comparisons on floats cost a fraction of the
    array calls (``clip``, ``!=``, ``any``) that do the same; the control law and the valve driver
    run this every sample.
    """
    clipped = [high if v > high else low if v < low else v for v in values]
    return clipped, clipped != list(values)
