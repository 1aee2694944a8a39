"""The record on the target's sample grid: samples at which the valves did not hold the host's voltages."""

from __future__ import annotations

import numpy as np
import pytest
from hb_bag.bag import Series
from hb_sysid.valve_fit import IdentificationError

from hb_experiments.target_grid import NOT_HELD_RUN, target_grid

T = 1e-3


def held_series(n: int, not_held: list[int]) -> Series:
    """``/rig/held_voltage`` of n samples (counter 100.., stamps k T, voltage 3 + k/1000 V, margin 500 us), NaN
    voltages at the rows ``not_held`` (the sample's flag: the target held its own safe voltages)."""
    k = np.arange(n)
    volts = np.repeat((3.0 + k / 1000.0)[:, None], 4, axis=1)
    volts[not_held] = np.nan
    return Series(k * T, np.column_stack([volts, 100 + k, np.full(n, 500e-6)]))


def test_rows_the_target_did_not_apply_are_marked_and_filled_with_the_voltage_before():
    grid = target_grid(held_series(200, [50, 51, 52, 120]), 0.0, 1.0)
    assert grid.n == 200 and grid.first == 100
    assert np.flatnonzero(~grid.host_held).tolist() == [50, 51, 52, 120]
    assert np.allclose(grid.held[50:53], 3.049) and np.allclose(grid.held[120], 3.119)
    assert np.allclose(grid.held[53], 3.053) and not np.isnan(grid.held).any()


def test_leading_rows_not_held_take_the_first_held_voltage():
    grid = target_grid(held_series(100, [0, 1, 2]), 0.0, 1.0)
    assert not grid.host_held[:3].any() and grid.host_held[3:].all()
    assert np.allclose(grid.held[:3], 3.003)


def test_a_run_longer_than_a_trip_allows_refuses_the_window():
    with pytest.raises(IdentificationError, match=f"for {NOT_HELD_RUN + 1} samples"):
        target_grid(held_series(300, list(range(100, 101 + NOT_HELD_RUN))), 0.0, 1.0)
    assert not target_grid(held_series(300, list(range(100, 100 + NOT_HELD_RUN))), 0.0, 1.0).host_held[100:150].any()
    with pytest.raises(IdentificationError, match="no host voltage"):
        target_grid(held_series(20, list(range(20))), 0.0, 1.0)
