"""The uncertainty set: a film family with the paper's poles in every orientation, seeded samples."""

from __future__ import annotations

import numpy as np
import pytest
from hb_model.bearing import PAPER_FILM, PAPER_OPEN_LOOP_POLES, BearingParameters, bearing_model
from hb_model.uncertainty import BOUNDS, NOMINAL, film, film_grid, isotropic_soft_film, plant_parameters, sample


def _poles(f):
    return np.sort(np.linalg.eigvals(bearing_model(BearingParameters(film=f)).A).real)


@pytest.mark.parametrize("degrees", [0.0, 3.0, 10.0, 45.0, 100.0, 179.0])
def test_every_orientation_of_the_film_has_the_papers_open_loop_poles(degrees):
    assert np.allclose(_poles(film(np.radians(degrees))), np.sort(PAPER_OPEN_LOOP_POLES), rtol=1e-9, atol=1e-9)


def test_the_nominal_member_is_the_derived_film():
    got, want = NOMINAL.film(), PAPER_FILM
    assert np.allclose(got.stiffness, want.stiffness, rtol=1e-12) and np.allclose(got.damping, want.damping,
                                                                                   rtol=1e-12)


def test_the_isotropic_design_film_acts_alike_in_every_direction():
    f = isotropic_soft_film()
    assert f.K_xy == 0.0 and f.C_xy == 0.0 and f.K_xx == f.K_yy < 0.0
    assert np.allclose(_poles(f), np.sort([-2.1, -2.1, 0.3, 0.3]), atol=1e-9)


def test_a_sample_is_seeded_and_inside_the_bounds():
    a, b = sample(200, 7), sample(200, 7)
    assert a == b and a != sample(200, 8)
    gains = np.array([m.valve_gain_scale for m in a])
    poles = np.array([m.valve_pole_scale for m in a])
    assert BOUNDS.valve_gain_scale[0] <= gains.min() and gains.max() <= BOUNDS.valve_gain_scale[1]
    assert BOUNDS.valve_pole_scale[0] <= poles.min() and poles.max() <= BOUNDS.valve_pole_scale[1]
    assert {m.delay for m in a} == {0, 1, 2}
    assert np.ptp([m.film_angle for m in a]) > 0.9 * np.pi       # every orientation, not turns of one
    assert len({tuple(m.valve_gain_scale) for m in a}) == 200 and np.ptp(gains, axis=1).min() > 0.0


def test_grid_and_parameters_describe_the_plant():
    grid = film_grid(4)
    assert len(grid) == 4 * 2 * 2 * 3
    p = plant_parameters(grid[5], 3.0e6)
    assert p["command_delay"] == grid[5].delay and len(p["valve_pole_scale"]) == 8
    assert p["film_stiffness"][1] == pytest.approx(p["film_stiffness"][2])        # reciprocal film
