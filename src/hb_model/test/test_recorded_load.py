"""The recorded load profile: a CSV table held row by row, bad tables refused by parameter name."""

from __future__ import annotations

import math

import pytest
from hb_model.errors import ParameterError
from hb_model.load_profiles import RecordedLoad


def test_recorded_load_holds_each_row_and_refuses_a_bad_table(tmp_path):
    table = tmp_path / "load.csv"
    table.write_text("t_s,W_N,theta_rad\n0.0,0,0.5\n0.001,100,0.5\n0.003,50,1.0\n")
    load = RecordedLoad(str(table))
    assert load.at(0.0) == (0.0, 0.5)
    assert load.at(0.001) == (100.0, 0.5) and load.at(3 * 0.001) == (50.0, 1.0)
    assert load.at(0.002) == (100.0, 0.5) and load.at(10.0) == (50.0, 1.0)
    bad = tmp_path / "bad.csv"
    bad.write_text("0.0,1,0\n0.0,2,0\n")
    with pytest.raises(ParameterError, match="load_file"):
        RecordedLoad(str(bad))
    with pytest.raises(ParameterError, match="load_file"):
        RecordedLoad(str(tmp_path / "missing.csv"))
    assert math.isfinite(load.at(0.0)[1])
