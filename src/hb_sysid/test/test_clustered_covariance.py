"""The clustered covariance of the output-error fit (hb_sysid.film_output_error.clustered_covariance): a direction
the record hardly determines gets the huge variance it has, not the zero a pseudo-inverse gives it."""

from __future__ import annotations

import numpy as np
import pytest

from hb_sysid.film_output_error import clustered_covariance

ROWS, CLUSTERS = 4000, 80


def _problem(seed: int = 3) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """A well-determined Jacobian with three columns, a residual of white noise, 80 clusters of 50 rows."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(ROWS, 3)), rng.normal(size=ROWS), [ROWS // CLUSTERS] * CLUSTERS


def test_on_a_well_determined_problem_it_is_the_sandwich_of_the_exact_inverse():
    J, r, sizes = _problem()
    bread = np.linalg.inv(J.T @ J)
    scores = np.array([J[k:k + 50].T @ r[k:k + 50] for k in range(0, ROWS, 50)])
    expected = bread @ (scores.T @ scores) @ bread * CLUSTERS / (CLUSTERS - 3)
    assert np.allclose(clustered_covariance(J, r, sizes), expected, rtol=1e-10, atol=0.0)


def test_columns_of_very_different_scales_give_the_same_standard_errors_in_their_own_units():
    J, r, sizes = _problem()
    units = np.array([1e-6, 1.0, 1e6])                  # the same problem, parameters in other units
    scaled = clustered_covariance(J * units, r, sizes)
    assert np.allclose(scaled * np.outer(units, units), clustered_covariance(J, r, sizes), rtol=1e-8)


def test_a_direction_the_record_hardly_determines_keeps_its_huge_variance():
    J, r, sizes = _problem()
    a, b = J[:, 0], J[:, 1]
    epsilon = 1e-9                                      # columns a and a + eps b: only their difference / eps is seen
    nearly_collinear = np.column_stack([a, a + epsilon * b, J[:, 2]])
    # the same fit in the well-determined coordinates (a, b), mapped back: beta = M^-1 (alpha)
    M = np.array([[1.0, 1.0, 0.0], [0.0, epsilon, 0.0], [0.0, 0.0, 1.0]])
    m_inv = np.linalg.inv(M)
    expected = m_inv @ clustered_covariance(J, r, sizes) @ m_inv.T
    got = clustered_covariance(nearly_collinear, r, sizes)
    assert np.diag(got)[0] > 1e13                       # var(alpha_b) / eps^2: about 1 / (4000 eps^2)
    assert np.allclose(np.diag(got), np.diag(expected), rtol=1e-3)
    # what the pseudo-inverse of J'J gave: that direction dropped, a standard error of order 1
    dropped = np.linalg.pinv(nearly_collinear.T @ nearly_collinear)
    assert dropped[0, 0] < 1e-2


def test_a_parameter_the_record_does_not_touch_is_refused_by_name():
    J, r, sizes = _problem()
    J[:, 1] = 0.0                                       # its score is zero too: the sandwich would say variance 0
    with pytest.raises(ValueError, match=r"does not determine parameters \[1\]"):
        clustered_covariance(J, r, sizes)
