"""The commissioning report's figures drawn from what a stage has in hand (no graph): each writes a PNG."""

from __future__ import annotations

import numpy as np
import pytest
from hb_analysis.redesign import CandidateFigures
from hb_analysis.robustness import NO_MARGIN
from hb_bag.bag import LOAD, PRESSURE, STATE, VOLTAGE, Series
from hb_experiments.commission_figures import plot_film, plot_margins, plot_step, plot_valve_residuals
from hb_sysid.valve_structure import Response
from matplotlib.image import imread

PNG = b"\x89PNG\r\n\x1a\n"


def _drawn(path) -> tuple[int, int]:
    assert path.read_bytes()[:8] == PNG
    image = imread(path)
    assert image.std() > 0.01                     # not a blank canvas
    return image.shape[:2]


def test_the_residual_figure_leaves_the_filled_in_samples_out(tmp_path):
    rng = np.random.default_rng(0)
    y_model = np.sin(np.arange(3000) / 30.0)
    measured = np.ones(3000, bool)
    measured[::7] = False
    y = y_model + 0.01 * rng.standard_normal(3000)
    y[~measured] = 1e3                            # a filled-in sample would dwarf every other one
    plot_valve_residuals(tmp_path / "r.png", 2, Response(y_model, y, np.zeros(2), measured), 1e-3)
    assert _drawn(tmp_path / "r.png")[0] > 100


def test_the_film_figure_takes_the_eight_coefficients(tmp_path):
    theta = [2.0e8, 1.0e7, -1.0e7, 1.5e8, 3.0e5, 0.0, 0.0, 3.0e5]
    plot_film(tmp_path / "f.png", theta, np.abs(theta) * 0.01, np.array(theta) * 1.1, trusted=False)
    _drawn(tmp_path / "f.png")
    with pytest.raises(ValueError, match="8 values each"):
        plot_film(tmp_path / "g.png", theta[:4], theta[:4], theta[:4], trusted=True)


def test_the_margin_figure_draws_a_refused_design_beside_the_others(tmp_path):
    ok = CandidateFigures("default", {}, 0.99, (0.5, 6.8, 41.1), 1.0, 2.2, 2.1, 2, ())
    refused = CandidateFigures("identified_q3_r1", {}, float("inf"), NO_MARGIN, 0.0, float("inf"), float("inf"),
                               -1, ("design refused: lqr_pressure_weight",))
    plot_margins(tmp_path / "m.png", [ok, refused], "default")
    _drawn(tmp_path / "m.png")


def _step_series(peak: float, with_voltage: bool) -> dict[str, Series]:
    t = 100.0 + np.arange(1000) * 1e-3
    on = (t >= 100.1) & (t < 100.6)
    load = np.column_stack([np.where(on, 100.0, 0.0), np.full(t.size, np.radians(35.0))])
    x = peak * np.where(on, np.exp(-(t - 100.1) / 0.01), 0.0)
    series = {LOAD: Series(t, load), STATE: Series(t, np.column_stack([x, 0 * x, 0.5 * x, 0 * x])),
              PRESSURE: Series(t, 1.5e6 + 1e5 * np.column_stack([x, -x, x, -x]) / peak)}
    if with_voltage:
        series[VOLTAGE] = Series(t, 5.0 + np.column_stack([x, -x, x, -x]) / peak)
    return series


def test_the_step_figure_takes_each_design_s_record_and_the_prediction(tmp_path):
    runs = {"default": _step_series(2.2e-6, True), "commissioned": _step_series(1.9e-6, False)}
    plot_step(tmp_path / "s.png", runs, 100.0, 1.7e-6)
    _drawn(tmp_path / "s.png")
    plot_step(tmp_path / "t.png", runs, 100.0, None)          # no prediction (stage 5 found none)
    _drawn(tmp_path / "t.png")
