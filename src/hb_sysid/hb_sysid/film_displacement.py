"""The film from displacements alone: the exact two-step equation, fitted with instruments (no ROS import).

``fit_film_displacements(data, start)`` fits the eight film coefficients without reading a velocity. The rig
measures none, and a velocity differenced from 1 kHz displacements is wrong for this shaft: its inertial mode
(near -3,400 rad/s) is above the Nyquist frequency. That is what biased ``hb_sysid.film_fit`` on the hardware
path, where the velocity is the hardware plant's filtered difference (docs/film_identification.md,
"Displacements only").

- **The equation.** Eq. 1 discretised exactly over a sample interval (``shaft_discretisation``: one matrix
  exponential) gives x_k+1 = Phi x_k + G u_k for the state [delta_x, v_x, delta_y, v_y]. Two such steps with
  the velocity eliminated (``two_step``) give the displacements alone:
  X_k+1 = A1 X_k + A2 X_k-1 + B0 u_k + B1 u_k-1, exact, nonlinear in the film.
- **The inputs.** The measured recess pressures, each moving inside a sample as its valve's fast mode does
  (``pressure_inputs``: the fast pole of stage 2's identified valve), the load held, and two constant
  pressure offsets (fitted).
- **The fit.** Nonlinear instrumental variables: the equation errors projected on instruments from the
  known excitation (``hb_sysid.film_fit.instruments``: lags and low-pass filters of it), which is
  independent of both sensors' noise, so neither the displacement noise in X nor the pressure noise in u
  biases it, in closed loop. Least squares of the projections (``scipy.optimize.least_squares``) from
  ``start``, the coefficients in the start's principal frame so that the soft axis is a coordinate.
- **Rows.** An equation needs the samples k-1, k, k+1 measured (a late host superseded some) and no pressure
  at a limit (a clipped recess breaks the linear model inside the interval).
- **Covariance.** The sandwich of the instrument moments' long-run variance (``film_fit._long_run_covariance``:
  the equation error is a moving average of the sensor noise).
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from hb_model.bearing import BearingParameters, FilmCoefficients
from hb_model.valve import ValveModel
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.optimize import least_squares

from hb_sysid.film_fit import (LOW_PASS_TIME_CONSTANTS, FilmData, _long_run_covariance, instrument_signal,
                               instruments)
from hb_sysid.film_fit_result import FilmFit
from hb_sysid.valve_fit import IdentificationError

__all__ = ["DIFFERENCE", "INSTRUMENT", "equation_rows", "fast_pole", "fit_film_displacements", "pressure_inputs",
           "principal_frame", "shaft_discretisation", "two_step", "two_step_fit", "validation_fit_displacements"]

DIFFERENCE = np.array([[-1.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])
"""the recess pressures' differences that push the shaft: [P3 - P1, P4 - P2]"""
INSTRUMENT = "valve_excitation"
"""the instruments' source by default (``film_fit.INSTRUMENTS``): the signal the valve driver adds"""
CLIPPED = 1e-3
"""share of the supply pressure within which of 0 or P_s a recess pressure counts as clipped"""
POS, VEL = [0, 2], [1, 3]
"""the displacements' and the velocities' places in the state"""


def fast_pole(valve: ValveModel) -> float:
    """rad/s, the valve model's fastest pole as a positive rate."""
    return float(-np.min(np.roots(valve.denominator).real))


def shaft_discretisation(theta: NDArray[np.float64], bearing: BearingParameters, period: float,
                         fast_poles: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(Phi (4, 4), G (4, 12)) of x_k+1 = Phi x_k + G u_k for film ``theta`` (``NAMES`` order), the state
    [delta_x, v_x, delta_y, v_y] and u_k = [p_k (4), c_k (4), w_k (2), o (2)].

    Inside an interval each recess pressure moves as its valve's fast mode does,
    p_i(t) = p_i,k + c_i (1 - exp(-a_i t)) with c_i = (p_i,k+1 - p_i,k) / (1 - exp(-a_i T)) and a_i
    ``fast_poles`` (rad/s; the slow pole moves a pressure by some Pa in a sample); the load w is held, and o
    is a pressure difference held (x: P3 - P1, y: P4 - P2)."""
    m, b = bearing.mass, bearing.force_per_pressure
    K, C = theta[:4].reshape(2, 2), theta[4:].reshape(2, 2)
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, [0, 2]], A[1, [1, 3]] = -K[0] / m, -C[0] / m
    A[3, [0, 2]], A[3, [1, 3]] = -K[1] / m, -C[1] / m
    Bp = np.zeros((4, 2))
    Bp[1, 0] = Bp[3, 1] = b / m
    BpS = Bp @ DIFFERENCE
    Ew = np.zeros((4, 2))
    Ew[1, 0] = Ew[3, 1] = -1.0 / m
    # z = [x (4), h (4): dh_i/dt = -a_i h_i, h_i(0) = c_i; p_k (4), c (4), w (2), o (2)]
    M = np.zeros((20, 20))
    M[0:4, 0:4] = A
    M[0:4, 4:8] = -BpS
    M[0:4, 8:12] = M[0:4, 12:16] = BpS
    M[0:4, 16:18] = Ew
    M[0:4, 18:20] = Bp
    M[4:8, 4:8] = -np.diag(fast_poles)
    P = expm(M * period)
    G = P[0:4, 8:20].copy()
    G[:, 4:8] += P[0:4, 4:8]                            # h starts at c
    return P[0:4, 0:4], G


def pressure_inputs(pressure: NDArray[np.float64], fast_poles: NDArray[np.float64],
                    period: float) -> NDArray[np.float64]:
    """(N, 8) [p_k, c_k] of ``shaft_discretisation`` from the (N, 4) measured recess pressures (the last row's
    c: 0)."""
    c = np.zeros_like(pressure)
    c[:-1] = np.diff(pressure, axis=0) / (1.0 - np.exp(-fast_poles * period))
    return np.column_stack([pressure, c])


def two_step(theta: NDArray[np.float64], bearing: BearingParameters, period: float,
             fast_poles: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """(A1, A2 (2, 2), B0, B1 (2, 12)) of X_k+1 = A1 X_k + A2 X_k-1 + B0 u_k + B1 u_k-1: two steps of
    ``shaft_discretisation`` with the velocity eliminated (from the first step: the displacement block of
    Phi that the velocity enters is invertible for any film, T v_k being most of a step's travel)."""
    phi, g = shaft_discretisation(theta, bearing, period, fast_poles)
    pxx, pxv, pvx, pvv = phi[np.ix_(POS, POS)], phi[np.ix_(POS, VEL)], phi[np.ix_(VEL, POS)], phi[np.ix_(VEL, VEL)]
    gx, gv = g[POS], g[VEL]
    M = pxv @ pvv @ np.linalg.inv(pxv)
    return pxx + M, pxv @ pvx - M @ pxx, gx, pxv @ gv - M @ gx


def equation_rows(data: FilmData, bearing: BearingParameters) -> NDArray[np.int64]:
    """The samples k whose equation (X_k+1 from X_k, X_k-1) has k-1, k and k+1 measured and no pressure clipped."""
    n = data.t.size
    ok = np.ones(n, bool) if data.measured is None else np.asarray(data.measured, bool).copy()
    ps = bearing.supply_pressure
    ok &= ~np.any((data.pressure >= (1.0 - CLIPPED) * ps) | (data.pressure <= CLIPPED * ps), axis=1)
    rows = np.zeros(n, bool)
    rows[1:-1] = ok[:-2] & ok[1:-1] & ok[2:]
    return np.flatnonzero(rows)


class _Equation:
    """The two-step equation's errors on a record's rows, in units of the displacements' spread."""

    def __init__(self, data: FilmData, rows: NDArray[np.int64], bearing: BearingParameters,
                 fast_poles: NDArray[np.float64]) -> None:
        self.bearing, self.period, self.poles = bearing, data.period, fast_poles
        u = np.column_stack([pressure_inputs(data.pressure, fast_poles, data.period), data.load])
        X = data.state[:, POS]
        self.unit = float(np.std(X[rows])) or 1.0
        self.next, self.now, self.before = X[rows + 1] / self.unit, X[rows] / self.unit, X[rows - 1] / self.unit
        self.u_now, self.u_before = u[rows], u[rows - 1]
        self.ones = np.ones(rows.size)

    def errors(self, theta: NDArray[np.float64], offset: NDArray[np.float64]) -> NDArray[np.float64]:
        """(rows, 2) X_k+1 - A1 X_k - A2 X_k-1 - B0 u_k - B1 u_k-1 (offset: the held pressure differences, Pa)."""
        A1, A2, B0, B1 = two_step(theta, self.bearing, self.period, self.poles)
        forced = self.u_now @ B0[:, :10].T + self.u_before @ B1[:, :10].T
        forced = forced + np.outer(self.ones, (B0[:, 10:12] + B1[:, 10:12]) @ offset)
        return np.asarray(self.next - self.now @ A1.T - self.before @ A2.T - forced / self.unit, dtype=np.float64)


def principal_frame(start: FilmCoefficients) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(R kron R, the start's coefficients in its principal frame (8), their scale (8)): the film's coordinates."""
    vals, vecs = np.linalg.eigh((start.stiffness + start.stiffness.T) / 2.0)
    R = vecs[:, ::-1]                                           # columns: stiff axis, soft axis
    stiff = float(np.max(np.abs(vals)))
    damp = float(np.max(np.abs(np.linalg.eigvalsh((start.damping + start.damping.T) / 2.0))))
    base = np.concatenate([(R.T @ start.stiffness @ R).ravel(), (R.T @ start.damping @ R).ravel()])
    return np.kron(R, R), base, np.concatenate([np.full(4, 1e-4 * stiff), np.full(4, 1e-4 * damp)])


def fit_film_displacements(data: FilmData, start: FilmCoefficients, *,
                           bearing: BearingParameters = BearingParameters(),
                           valves: Sequence[ValveModel] | None = None, instrument: str = INSTRUMENT,
                           lags: int = 20, low_pass: tuple[float, ...] = LOW_PASS_TIME_CONSTANTS) -> FilmFit:
    """The film from the displacements and pressures of a closed-loop record (module docstring).

    Args:
        data: excited on both axes by a known signal (``instrument``: a valve excitation or a load); its
            velocity is not read.
        start: where the fit starts (``fit_film``'s estimate, or the rig's nominal film).
        bearing: mass, effective area, pressure ratio, supply pressure (the film in it is ignored).
        valves: the four valves (recess 1..4), whose fast poles shape the pressures inside a sample (stage 2's
            identified ones; None: the valve model, four times).
        instrument, lags, low_pass: the instruments, as ``fit_film`` takes them.

    Raises:
        IdentificationError: too few usable rows, non-finite data, an instrument that does not vary on an
            axis, or no film the fit converges to.
    """
    began = time.perf_counter()
    models = list(valves) if valves is not None else [ValveModel()] * 4
    if len(models) != 4:
        raise IdentificationError(f"valves must be 4 valve models (recess 1..4), got {len(models)}")
    for name, a in (("displacement", data.state[:, POS]), ("pressure", data.pressure), ("load", data.load)):
        if not np.all(np.isfinite(a)):
            raise IdentificationError(f"the {name} samples contain non-finite values")
    rows = equation_rows(data, bearing)
    if rows.size < 20 * (lags + 2):
        raise IdentificationError(f"{rows.size} usable equations are too few for {lags + 1} instrument lags "
                                  f"(need >= {20 * (lags + 2)}: samples measured three in a row, no pressure clipped)")
    signal = instrument_signal(data, instrument)
    for axis, c in (("x", 0), ("y", 1)):
        if np.ptp(signal[rows, c]) == 0.0:
            raise IdentificationError(f"the {instrument} does not vary along {axis}: nothing identifies the film")
    Q, _ = np.linalg.qr(instruments(signal, lags, period=data.period, low_pass=low_pass)[rows])
    poles = np.array([fast_pole(v) for v in models])
    equation = _Equation(data, rows, bearing, poles)
    rot, base, scale = principal_frame(start)
    offset_unit = 1e3                                            # Pa per unit of the offsets' coordinates

    def theta_of(beta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        p = base + beta[:8] * scale
        return np.concatenate([rot @ p[0:4], rot @ p[4:8]]), beta[8:10] * offset_unit

    def errors(beta: NDArray[np.float64]) -> NDArray[np.float64]:
        return equation.errors(*theta_of(beta))

    def moments(beta: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.asarray((Q.T @ errors(beta)).ravel(), dtype=np.float64)

    try:
        sol = least_squares(moments, np.zeros(10), method="lm", x_scale="jac", xtol=1e-12, ftol=1e-14, max_nfev=400)
    except np.linalg.LinAlgError as err:
        raise IdentificationError(f"the displacement fit met a singular step: {err}") from err
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise IdentificationError(f"the displacement fit did not converge: {sol.message}")
    beta = sol.x
    e = errors(beta)
    # d errors / d beta by forward differences (the moments' Jacobian is Q' times it)
    D = np.stack([(errors(beta + 1e-4 * np.eye(10)[i]) - e) / 1e-4 for i in range(10)], axis=-1)
    Dq = np.einsum("na,nrp->rap", Q, D).reshape(-1, 10)          # moments ordered (row r, instrument a)
    S = _long_run_covariance(Q, [e[:, 0], e[:, 1]])               # Q'Q = I: the moments' long-run covariance
    bread = np.linalg.pinv(Dq.T @ Dq)
    cov_beta = bread @ Dq.T @ S @ Dq @ bread
    theta, _offset = theta_of(beta)
    J = np.zeros((8, 10))                                          # d theta / d beta
    J[0:4, 0:4], J[4:8, 4:8] = rot * scale[0], rot * scale[4]
    cov = J @ cov_beta @ J.T
    try:
        film = FilmCoefficients.of(theta[:4], theta[4:])
    except ValueError as err:
        raise IdentificationError(f"the displacement fit is not a usable film: {err}") from err
    fits = two_step_fit(equation, theta, _offset)
    return FilmFit(film, tuple(tuple(map(float, r)) for r in cov), fits, data.t.size, lags,
                   time.perf_counter() - began, bearing, passes=int(sol.nfev), instrument=instrument,
                   duration_s=float(data.t[-1] - data.t[0]))


def two_step_fit(equation: _Equation, theta: NDArray[np.float64], offset: NDArray[np.float64]) -> tuple[float, float]:
    """Fit (%) of the two-step prediction of the displacements' second difference, x and y (the part of
    X_k+1 - 2 X_k + X_k-1 the model predicts): 100 % is every sample's curvature, 0 % none of it."""
    e = equation.errors(theta, offset)
    curvature = equation.next - 2.0 * equation.now + equation.before
    out = [float(100.0 * (1.0 - np.linalg.norm(e[:, i] - e[:, i].mean())
                          / np.linalg.norm(curvature[:, i] - curvature[:, i].mean()))) for i in range(2)]
    return out[0], out[1]


def validation_fit_displacements(fit: FilmFit, data: FilmData, valves: Sequence[ValveModel] | None = None,
                                 ) -> tuple[float, float]:
    """``two_step_fit`` of the identified film on other data (the offsets refitted as the equation's mean)."""
    models = list(valves) if valves is not None else [ValveModel()] * 4
    rows = equation_rows(data, fit.bearing)
    if rows.size < 10:
        raise IdentificationError(f"{rows.size} usable equations are too few to validate on")
    equation = _Equation(data, rows, fit.bearing, np.array([fast_pole(v) for v in models]))
    return two_step_fit(equation, fit.theta, np.zeros(2))
