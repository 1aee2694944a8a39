"""Orbit and spectrum of a run: the excitation frequency is found in the recorded load, a step has none."""

from __future__ import annotations

import numpy as np
import pytest
from hb_bag.bag import LOAD, STATE, Series
from hb_bringup.config_files import step_load_files

from hb_analysis.cases import CASES
from hb_analysis.orbit import amplitude_spectrum, excitation_frequency, plot_orbit, plot_spectrum
from hb_analysis.reference import run_in_process

STEPS = 1000


def _series(case: str) -> dict[str, Series]:
    (spec,) = [c for c in CASES if c.name == case]
    ref = run_in_process(step_load_files(), STEPS, **spec.plant)
    return {STATE: Series(ref.time, ref.state), LOAD: Series(ref.time, ref.load)}


def test_amplitude_spectrum_gives_a_sinusoid_its_amplitude_at_its_frequency():
    t = np.arange(1000) * 1e-3
    f, amp = amplitude_spectrum(t, 3.0 + 2e-6 * np.sin(2 * np.pi * 50.0 * t))
    k = int(np.argmax(amp))
    assert f[k] == pytest.approx(50.0) and amp[k] == pytest.approx(2e-6, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["unbalance", "milling"])
def test_a_periodic_load_has_its_frequency_and_the_shaft_answers_at_it(case, tmp_path):
    series = _series(case)
    frequency = excitation_frequency(series)
    assert frequency == pytest.approx(50.0, abs=2.5)     # 3000 rpm; 50 Hz tooth passing (0.5 s: 2 Hz lines)
    at = plot_spectrum(series, frequency, tmp_path / "spectrum.png", title=case)
    assert (tmp_path / "spectrum.png").stat().st_size > 10_000
    state = series[STATE]
    window = (state.stamp >= 0.1) & (state.stamp < 0.6)
    _, amp = amplitude_spectrum(state.stamp[window], state.values[window, 0])
    assert at["delta_x_amplitude_at_excitation_m"] > 5.0 * float(np.median(amp[1:]))
    plot_orbit(series, tmp_path / "orbit.png", title=case)
    assert (tmp_path / "orbit.png").stat().st_size > 10_000


@pytest.mark.parametrize("case", ["step", "ramp"])
def test_a_load_that_is_not_periodic_has_no_excitation_frequency(case):
    assert excitation_frequency(_series(case)) is None


def test_no_load_no_excitation_frequency():
    series = _series("step")
    assert excitation_frequency({STATE: series[STATE]}) is None
    off = Series(series[LOAD].stamp, np.zeros_like(series[LOAD].values))
    assert excitation_frequency({STATE: series[STATE], LOAD: off}) is None
