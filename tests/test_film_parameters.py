"""The film K, C as parameters of the simulated plant and of the controller's design model (cores, no DDS)."""

from __future__ import annotations

import numpy as np
import pytest
from hb_core.param_spec import FILM_PARAMETERS, check_all, defaults
from hb_core.rig_parameters import bearing_from_parameters, film_from_parameters, film_summary
from hb_controller.config import CONTROLLER_PARAMETERS, design_from_parameters
from hb_model.bearing import PAPER_FILM, BearingParameters, FilmCoefficients, bearing_model
from hb_model.errors import ParameterError
from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters

# not symmetric (K_xy != K_yx, C_xy != C_yx), still a positive-damped film with one unstable pole
OTHER = FilmCoefficients.of(PAPER_FILM.stiffness * np.array([[1.1, 1.25], [0.8, 0.9]]),
                            PAPER_FILM.damping * np.array([[1.05, 1.2], [0.85, 0.95]]))


def test_the_default_is_todays_film_and_both_nodes_read_it():
    for specs in (PLANT_PARAMETERS, CONTROLLER_PARAMETERS):
        p = defaults(specs)
        assert film_from_parameters(p) == PAPER_FILM
        assert bearing_from_parameters(p) == BearingParameters()


def test_a_bad_film_is_refused_naming_the_parameter_and_its_range():
    with pytest.raises(ParameterError, match=r"film_stiffness.*4 finite values in \[-1e\+12, 1e\+12\] N/m"):
        check_all(FILM_PARAMETERS, {"film_stiffness": [1.0, 2.0, 3.0]})
    with pytest.raises(ParameterError, match="film_damping"):
        check_all(FILM_PARAMETERS, {"film_damping": [1.0, 2.0, 3.0, 1e13]})
    with pytest.raises(ParameterError, match=r"film_damping.*finite"):
        FilmCoefficients.of(PAPER_FILM.stiffness, [1.0, float("nan"), 0.0, 1.0])


def test_the_plant_simulates_the_film_it_is_given():
    p = defaults(PLANT_PARAMETERS, **OTHER.as_lists())
    sim = simulator_from_parameters(p)
    poles = bearing_model(BearingParameters(film=OTHER)).open_loop_poles
    assert np.max(poles.real) > 1.0                         # the bearing alone is unstable
    discrete = np.linalg.eigvals(sim._Phi)
    for pole in poles:                                      # every bearing pole is a pole of the sampled rig
        assert np.min(np.abs(discrete - np.exp(pole * sim.period))) < 1e-9
    default_poles = bearing_model().open_loop_poles
    assert not np.allclose(np.sort(poles.real), np.sort(default_poles.real), rtol=1e-3)


def test_the_design_model_uses_the_film_it_is_given_and_the_start_up_line_reports_its_poles():
    p = defaults(CONTROLLER_PARAMETERS, design_film="parameters", **OTHER.as_lists())   # design on the given film
    other = design_from_parameters(p).gains
    default = design_from_parameters(defaults(CONTROLLER_PARAMETERS)).gains
    assert not np.allclose(other.K, default.K)
    assert np.all(np.real(other.closed_loop_poles_continuous) < 0.0)
    line = film_summary(p)
    for pole in bearing_model(BearingParameters(film=OTHER)).open_loop_poles:
        assert f"{pole.real:.3f}" in line
    assert str(OTHER.K_xy) in line
