"""Bearing model: Table 1 in SI, film coefficients that reproduce the paper's open-loop poles."""

import numpy as np
import pytest
from hb_model.bearing import (PAPER_FILM, PAPER_OPEN_LOOP_POLES, BearingParameters, bearing_model,
                              film_coefficients_from_poles, load_components)
from hb_model.errors import ParameterError


def test_open_loop_poles_match_the_paper_to_4_significant_digits():
    poles = np.sort(bearing_model().open_loop_poles.real)
    assert np.all(np.abs(bearing_model().open_loop_poles.imag) < 1e-9)
    for got, want in zip(poles, sorted(PAPER_OPEN_LOOP_POLES), strict=True):
        assert got == pytest.approx(want, rel=5e-5)      # 4 significant digits, with margin


def test_film_is_physically_plausible():
    f = PAPER_FILM
    assert f.K_xx > 0 and f.K_yy > 0 and f.C_xx > 0 and f.C_yy > 0
    assert f.K_xy == f.K_yx and f.C_xy == f.C_yx                       # reciprocal film
    assert np.all(np.linalg.eigvalsh(f.damping) > 0)                   # dissipative in every direction
    # stiff along one diagonal (a hydrostatic film: ~1.5e8 N/m = 150 N/um) ...
    assert np.linalg.eigvalsh(f.stiffness).max() == pytest.approx(1.4948e8, rel=1e-4)
    # ... and the unstable +0.3 rad/s pole needs a slightly negative stiffness along the other
    assert np.linalg.eigvalsh(f.stiffness).min() < 0


def test_table1_in_si_and_input_matrices():
    p = BearingParameters()
    assert p.mass == 300.0 and p.effective_area == pytest.approx(1.6e-3) and p.supply_pressure == 3.0e6
    m = bearing_model(p)
    b = p.pressure_ratio * p.effective_area / p.mass
    assert m.B[1].tolist() == [-b, 0, b, 0] and m.B[3].tolist() == [0, -b, 0, b]
    assert np.linalg.matrix_rank(m.B) == 2
    # the load 100 N at 35 deg pushes the shaft towards -x, -y (Eq. 1)
    accel = m.E @ load_components(100.0, np.radians(35.0))
    assert accel[1] == pytest.approx(-100 * np.cos(np.radians(35)) / 300) and accel[3] < 0


def test_derivation_roundtrip_for_other_poles():
    f = film_coefficients_from_poles(300.0, (-1000.0, -50.0), (-20.0, -1.0))
    poles = np.sort(bearing_model(BearingParameters(film=f)).open_loop_poles.real)
    assert np.allclose(poles, [-1000.0, -50.0, -20.0, -1.0])


@pytest.mark.parametrize("field, value", [("mass", 0.0), ("pressure_ratio", 1.5), ("supply_pressure", -1.0)])
def test_bad_parameters_are_refused_naming_them(field, value):
    with pytest.raises(ParameterError, match=field):
        BearingParameters(**{field: value})
