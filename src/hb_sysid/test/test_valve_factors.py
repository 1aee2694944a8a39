"""The valve as the documented set describes it: gain and pole factors on the model, fitted with honest errors."""

from __future__ import annotations

import numpy as np
import pytest
from hb_model.prbs import PrbsPair
from hb_model.valve import ValveModel, perturbed_valve
from hb_sysid.valve_factors import fit_factors
from hb_sysid.valve_structure import IdentificationError
from scipy.signal import cont2discrete, lfilter

T = 1e-3


def _record(gain, poles, seconds=10.0, noise=0.02, seed=0):
    """PRBS of 0.3 V at 200 bit/s (as commissioning's valve stage) plus a slow wander (the closed loop's own
    commands), through the valve, with white pressure noise (bar)."""
    rng = np.random.default_rng(seed)
    n = round(seconds / T)
    u = 0.3 * PrbsPair(200.0, 0.0, seconds).series(np.arange(n) * T)[:, 0]
    u += np.cumsum(rng.standard_normal(n)) * 2e-3
    real = perturbed_valve(ValveModel(), gain, poles)
    b, a, _ = cont2discrete((real.numerator_bar_per_v, real.denominator), T, "zoh")
    return u, lfilter(np.ravel(b), a, u) + noise * rng.standard_normal(n)


@pytest.mark.parametrize("gain, poles", [(0.85, (1.2, 0.8)), (1.2, (0.7, 1.4)), (1.0, (1.0, 1.0))])
def test_the_factors_are_found_within_their_standard_errors(gain, poles):
    u, y = _record(gain, poles)
    fit = fit_factors(u, y, T, ValveModel())
    for value, std, truth in zip(fit.factors, fit.std, (gain, *poles), strict=True):
        assert abs(value - truth) < 3.5 * std, (fit.factors, fit.std)
    assert fit.delay == 0 and fit.fit_percent > 95.0


def test_over_seeds_the_errors_are_as_stated():
    """20 records: the normalised errors of each factor have a spread near 1 (the stated errors are honest)."""
    z = []
    for seed in range(20):
        u, y = _record(0.9, (1.1, 0.8), seconds=6.0, seed=seed)
        fit = fit_factors(u, y, T, ValveModel(), delays=(0,))
        z.append([(v - t) / s for v, s, t in zip(fit.factors, fit.std, (0.9, 1.1, 0.8), strict=True)])
    spread = np.std(np.array(z), axis=0)
    assert np.all((spread > 0.5) & (spread < 1.6)), spread


def test_a_delay_beyond_the_hold_is_found():
    u, y = _record(1.0, (1.0, 1.0))
    delayed = np.concatenate([np.zeros(2), y[:-2]])
    assert fit_factors(u, delayed, T, ValveModel()).delay == 2


def test_missing_outputs_are_left_out_and_a_constant_input_is_refused():
    u, y = _record(0.85, (1.2, 0.8))
    measured = np.ones(y.size, bool)
    measured[::37] = False
    spoiled = np.where(measured, y, 50.0)          # whatever is there, it must not count
    fit = fit_factors(u, spoiled, T, ValveModel(), measured=measured)
    assert abs(fit.gain - 0.85) < 3.5 * fit.std[0]
    with pytest.raises(IdentificationError, match="constant"):
        fit_factors(np.zeros(1000), y[:1000], T, ValveModel())
