"""The bearing's own film coefficients K (2x2) and C (2x2) from a closed-loop record (no ROS import).

``fit_film(data)`` takes a ``FilmData`` record (SI units: the measured state, recess pressures,
load, and, if recorded, the valve voltages and a known excitation added to them) and returns a
``FilmFit`` (``hb_sysid.film_fit_result``): the eight coefficients with their covariance, the
open-loop poles, the soft principal axis, the slow poles with 95 % intervals, and whether the
record determines the unstable pole (and if not, the record that would). It fits the equation of
motion integrated over each sample interval (linear in K and C) by two-stage least squares, with
instruments from an external signal independent of the sensor noise: the load (a PRBS load,
``instrument="load"``) or a known signal added to the valve commands (``"valve_excitation"``).
It raises ``IdentificationError`` for a record it cannot fit (too short, non-finite, an instrument
that does not vary on both axes, a delay out of range, no usable film).

The derivation, the choices (quadrature rule, intersample bend, command delay, instruments,
covariance) and what a record determines: docs/film_identification.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from hb_model.bearing import BearingParameters, FilmCoefficients, bearing_model
from hb_model.errors import ParameterError
from hb_model.units import PA_PER_BAR
from hb_model.valve import ValveModel
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.ndimage import uniform_filter1d
from scipy.signal import cont2discrete, lfilter

from hb_sysid.film_fit_result import NAMES, FilmFit
from hb_sysid.valve_fit import IdentificationError, fit_percent

__all__ = ["FIXED_POINT_PASSES", "INSTRUMENTS", "LOW_PASS_TIME_CONSTANTS", "MAX_COMMAND_DELAY_SEARCH", "NAMES",
           "SPECTRUM_BINS", "FilmData", "FilmFit", "Regression", "acting_voltage", "fit_film", "instrument_signal",
           "instruments", "pressure_bend", "quadrature_correction", "regression", "settled_rows", "validation_fit"]

INSTRUMENTS = ("load", "valve_excitation")
"""External signals the instruments can come from (``fit_film``'s ``instrument``)."""
LOW_PASS_TIME_CONSTANTS = (0.005, 0.02, 0.08, 0.3, 1.0)
"""s: first-order low-pass filters of the instrument signal, instruments beside its lags (the closed
loop's slow response to the excitation outlasts any affordable number of lags)."""
MAX_COMMAND_DELAY_SEARCH = 3
"""Largest command delay (samples) the fit tries when it estimates the delay."""
SPECTRUM_BINS = 21
"""frequencies the equation error's periodogram is averaged over (Daniell window) for the covariance"""
FIXED_POINT_PASSES = 8
"""Most passes of the quintic rule's fixed point (it converges in 3-4: the T^3 term is small)."""


@dataclass(frozen=True)
class FilmData:
    """Paired samples of a closed-loop record (N samples, period T)."""

    t: NDArray[np.float64]
    state: NDArray[np.float64]
    """(N, 4) measured [delta_x, v_x, delta_y, v_y] (m, m/s)"""
    pressure: NDArray[np.float64]
    """(N, 4) measured restrictor-input pressures P_s1..P_s4 (Pa)"""
    load: NDArray[np.float64]
    """(N, 2) w = W [cos theta, sin theta] (N), held over each interval"""
    voltage: NDArray[np.float64] | None
    """(N, 4) valve voltages (V) as commanded at each sample, the excitation included (they act
    ``command_delay`` samples later), or None"""
    excitation: NDArray[np.float64] | None = None
    """(N, 4) the known signal (V) added to each valve's command at each sample, independent of the
    sensor noise (``hb_sysid.excitation.ValveForceExcitation``), or None"""
    measured: NDArray[np.bool_] | None = None
    """(N,) which samples were measured (None: all); an interval with a sample filled in at either end (a
    late host superseded it) is no row of the fit"""

    def intervals(self) -> NDArray[np.bool_]:
        """(N-1,) the intervals whose two samples were measured."""
        if self.measured is None:
            return np.ones(self.t.size - 1, dtype=bool)
        return self.measured[:-1] & self.measured[1:]

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.t)))

    def part(self, begin: int, end: int) -> FilmData:
        """Samples ``begin:end``."""
        def cut(a: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
            return None if a is None else a[begin:end]
        return FilmData(self.t[begin:end], self.state[begin:end], self.pressure[begin:end], self.load[begin:end],
                        cut(self.voltage), cut(self.excitation),
                        None if self.measured is None else self.measured[begin:end])


def acting_voltage(voltage: NDArray[np.float64], command_delay: int) -> NDArray[np.float64]:
    """(N, 4) the voltage held over each interval: the one commanded ``command_delay`` samples earlier
    (before the record, the first one: the record starts at rest)."""
    if command_delay == 0:
        return voltage
    return np.vstack([np.repeat(voltage[:1], command_delay, axis=0), voltage[:voltage.shape[0] - command_delay]])


def pressure_bend(voltage: NDArray[np.float64], valve: ValveModel, period: float) -> NDArray[np.float64]:
    """(N-1, 4) exact interval integral of the modelled pressure minus its trapezoid (Pa s), per valve.

    ``voltage``: held over each interval (``acting_voltage``).

    The model's pressure P = G u (u held) sampled is lfilter(ZOH G); its integral Q = G/s u
    sampled likewise; the interval integral is Q_k+1 - Q_k. Deviations from the first
    voltage (the record starting at rest): the bend does not depend on the level.
    """
    num = np.asarray(valve.numerator_bar_per_v) * PA_PER_BAR
    den = np.asarray(valve.denominator, float)
    bp, ap, _ = cont2discrete((num, den), period, method="zoh")
    bq, aq, _ = cont2discrete((num, np.append(den, 0.0)), period, method="zoh")
    du = voltage - voltage[0]
    p = lfilter(np.ravel(bp), ap, du, axis=0)
    q = lfilter(np.ravel(bq), aq, du, axis=0)
    return (q[1:] - q[:-1]) - period * (p[1:] + p[:-1]) / 2.0


def quadrature_correction(film: FilmCoefficients, bearing: BearingParameters, period: float) -> NDArray[np.float64]:
    """(2, 10) the exact interval integral of [delta_x, delta_y] minus the quintic rule's, for the
    bearing with ``film``, as a linear map of [x_k (4), dP_k (2), dP_k+1 (2), w_k (2)].

    The model's own motion over one interval from the state x_k, the pressure differences
    linear between their samples and the load held (the exact solution: one matrix
    exponential), integrated exactly and by the rule; their difference is what the rule
    misses of the fast inertial mode that a load step starts.
    """
    b = bearing
    model = bearing_model(BearingParameters(mass=b.mass, effective_area=b.effective_area,
                                            pressure_ratio=b.pressure_ratio, supply_pressure=b.supply_pressure,
                                            film=film))
    A, E, T = model.A, model.E, period
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = b.force_per_pressure / b.mass
    Cx, Cv = np.zeros((2, 4)), np.zeros((2, 4))
    Cx[0, 0] = Cx[1, 2] = Cv[0, 1] = Cv[1, 3] = 1.0
    # y = [x (4), int x (2), slope * t (2), dP_k (2), slope (2), w (2)], held inputs as states
    M = np.zeros((14, 14))
    M[0:4, 0:4], M[0:4, 6:8], M[0:4, 8:10], M[0:4, 12:14] = A, B, B, E
    M[4:6, 0:4] = Cx
    M[6:8, 10:12] = np.eye(2)
    Y0 = np.zeros((14, 10))                      # y(0) from z = [x_k, dP_k, dP_k+1, w_k]
    Y0[0:4, 0:4] = np.eye(4)
    Y0[8:10, 4:6] = np.eye(2)
    Y0[10:12, 4:6], Y0[10:12, 6:8] = -np.eye(2) / T, np.eye(2) / T
    Y0[12:14, 8:10] = np.eye(2)
    YT = expm(M * T) @ Y0
    x0, xT, w = Y0[0:4], YT[0:4], Y0[12:14]
    a0 = Cv @ (A @ x0 + B @ Y0[8:10] + E @ w)
    aT = Cv @ (A @ xT + B @ (Y0[8:10] + T * Y0[10:12]) + E @ w)
    rule = T * Cx @ (x0 + xT) / 2.0 + T * T * Cv @ (x0 - xT) / 10.0 + T ** 3 * (a0 + aT) / 120.0
    return np.asarray(YT[4:6] - rule, dtype=np.float64)


@dataclass(frozen=True)
class Regression:
    """The integrated equation of motion, one row per interval and axis: target = -regressors . theta."""

    target: NDArray[np.float64]
    """(N-1, 2): m dv - beta A_e I_P + T w"""
    regressors: NDArray[np.float64]
    """(N-1, 4): [I_x, I_y, dx, dy]"""
    load: NDArray[np.float64]
    """(N-1, 2): w_k, the instruments' source"""


def regression(data: FilmData, bearing: BearingParameters = BearingParameters(),
               valve: ValveModel | None = ValveModel(), *, command_delay: int = 0,
               film: FilmCoefficients | None = None) -> Regression:
    """The integrated equation's rows: I_x by the cubic Hermite rule, or by the quintic one with the
    accelerations of ``film`` (the fixed point's current estimate) and its ``quadrature_correction``;
    the bend with the voltages acting ``command_delay`` samples after they are recorded."""
    T = data.period
    s = data.state
    X, V = s[:, [0, 2]], s[:, [1, 3]]
    dp = np.column_stack([data.pressure[:, 2] - data.pressure[:, 0], data.pressure[:, 3] - data.pressure[:, 1]])
    w = data.load[:-1]
    if film is None:
        i_x = T * (X[:-1] + X[1:]) / 2.0 + T * T * (V[:-1] - V[1:]) / 12.0
    else:
        force = bearing.force_per_pressure * dp - X @ film.stiffness.T - V @ film.damping.T
        accel_sum = (force[:-1] + force[1:] - 2.0 * w) / bearing.mass       # a_k + a_k+1, w held over the interval
        i_x = T * (X[:-1] + X[1:]) / 2.0 + T * T * (V[:-1] - V[1:]) / 10.0 + T ** 3 * accel_sum / 120.0
        i_x = i_x + np.column_stack([s[:-1], dp[:-1], dp[1:], w]) @ quadrature_correction(film, bearing, T).T
    i_p = T * (dp[:-1] + dp[1:]) / 2.0
    if data.voltage is not None and valve is not None:
        bend = pressure_bend(acting_voltage(data.voltage, command_delay), valve, T)
        i_p = i_p + np.column_stack([bend[:, 2] - bend[:, 0], bend[:, 3] - bend[:, 1]])
    dv = np.diff(V, axis=0)
    target = bearing.mass * dv - bearing.force_per_pressure * i_p + T * w
    regressors = np.column_stack([i_x, np.diff(X, axis=0)])
    return Regression(target, regressors, w)


def instrument_signal(data: FilmData, source: str) -> NDArray[np.float64]:
    """(N, 2) the external signal along x and y that ``source`` names (one of ``INSTRUMENTS``).

    ``load``: w (N). ``valve_excitation``: the push-pull parts of the excitation,
    [e_3 - e_1, e_4 - e_2] (V), the ones that move the shaft (a common part on opposite valves
    changes no force of the linear model).

    Raises:
        IdentificationError: an unknown source, or a valve excitation the record does not carry.
    """
    if source == "load":
        return data.load
    if source == "valve_excitation":
        if data.excitation is None:
            raise IdentificationError("instrument valve_excitation: the record carries no valve excitation")
        e = data.excitation
        return np.column_stack([e[:, 2] - e[:, 0], e[:, 3] - e[:, 1]])
    raise IdentificationError(f"instrument must be one of {INSTRUMENTS}, got {source!r}")


def instruments(signal: NDArray[np.float64], lags: int, *, period: float = 1.0e-3,
                low_pass: tuple[float, ...] = ()) -> NDArray[np.float64]:
    """(N, 1 + 2 (lags + 1) + 2 len(low_pass)): a constant, both components of ``signal`` at lags
    0..``lags`` (zero before the record), and each through the first-order low-pass filters of
    time constants ``low_pass`` (s; zero initial state). All are functions of the signal's past,
    so they stay independent of the sensor noise."""
    n = signal.shape[0]
    cols = [np.ones(n)]
    for j in range(lags + 1):
        for c in range(2):
            col = np.zeros(n)
            col[j:] = signal[:n - j, c]
            cols.append(col)
    for tau in low_pass:
        a = np.exp(-period / tau)
        cols.extend(lfilter([1.0 - a], [1.0, -a], signal, axis=0).T)
    return np.column_stack(cols)


def settled_rows(signal: NDArray[np.float64], after: int) -> NDArray[np.bool_]:
    """Intervals at least ``after`` samples after the last change of ``signal`` (N, k) (a load step
    excites the fast inertial mode, near -3,400 rad/s, which no quadrature of 1 kHz samples follows)."""
    changed = np.zeros(signal.shape[0], dtype=bool)
    changed[1:] = np.any(np.diff(signal, axis=0) != 0.0, axis=1)
    keep = np.ones(signal.shape[0], dtype=bool)
    for j in range(after):
        keep[j:] &= ~changed[:signal.shape[0] - j]
    return keep


def fit_film(data: FilmData, *, bearing: BearingParameters = BearingParameters(),
             valve: ValveModel | None = ValveModel(), lags: int = 20, settle: int = 0,
             command_delay: int | None = None, instrument: str | None = None,
             low_pass: tuple[float, ...] = LOW_PASS_TIME_CONSTANTS) -> FilmFit:
    """Two-stage least squares of the integrated equation of motion with instruments from an external signal.

    Args:
        data: a closed-loop record excited on both axes by the load (a PRBS load) or by a known
            signal added to the valve commands (``data.excitation``).
        bearing: mass, effective area, pressure ratio (Table 1; the film in it is ignored).
        valve: the valve model for the pressures' intersample bend (None: trapezoid only).
        lags: instrument lags 0..lags of each component of the instrument signal.
        settle: leave out the intervals fewer than ``settle`` samples after a change of the load or
            of the excitation (0: keep them; the quintic rule follows the transient, and with load
            feedforward they carry the information).
        command_delay: samples between a recorded voltage and the interval it acts over (the rig's: 1);
            None: estimated, 0..MAX_COMMAND_DELAY_SEARCH (only the bend depends on it; without
            voltages or valve model it is 0).
        instrument: ``"load"`` or ``"valve_excitation"`` (``INSTRUMENTS``); None: the valve excitation
            when the record carries one, else the load.
        low_pass: time constants (s) of the low-pass filtered instrument signals beside the lags.

    Raises:
        IdentificationError: too few samples, an instrument signal that does not vary on an axis,
            non-finite data, a delay out of range, an unknown instrument, no usable film.
    """
    began = time.perf_counter()
    n = data.t.size
    if n < 20 * (lags + 2):
        raise IdentificationError(f"{n} samples are too few for {lags + 1} instrument lags (need >= {20 * (lags + 2)})")
    for name, a in (("state", data.state), ("pressure", data.pressure), ("load", data.load),
                    ("excitation", data.excitation)):
        if a is not None and not np.all(np.isfinite(a)):
            raise IdentificationError(f"the {name} samples contain non-finite values")
    source = instrument or ("valve_excitation" if data.excitation is not None else "load")
    signal = instrument_signal(data, source)[:-1]
    for axis, c in (("x", 0), ("y", 1)):
        if np.ptp(signal[:, c]) == 0.0:
            what = ("the load does not vary" if source == "load"
                    else "the valve excitation does not push and pull")
            raise IdentificationError(f"{what} along {axis}: nothing identifies the film "
                                      "(record with load_profile: prbs, or a valve excitation on both axes)")
    uses_voltage = data.voltage is not None and valve is not None
    if command_delay is not None and not 0 <= command_delay <= n // 2:
        raise IdentificationError(f"command delay {command_delay} samples is outside [0, {n // 2}]")
    keep = settled_rows(signal, settle) & data.intervals()
    Z = instruments(signal, lags, period=data.period, low_pass=low_pass)[keep]
    first_stage = np.asarray(np.linalg.pinv(Z), dtype=np.float64)   # projection on the instruments, every pass
    if command_delay is not None or not uses_voltage:
        candidates = [command_delay or 0]
    else:
        candidates = list(range(MAX_COMMAND_DELAY_SEARCH + 1))
    best: tuple[float, int, _Pass, int] | None = None
    search = []
    for d in candidates:
        film: FilmCoefficients | None = None
        result = None
        passes = 0
        while passes < FIXED_POINT_PASSES:
            passes += 1
            result = _two_stage(regression(data, bearing, valve, command_delay=d, film=film), keep, Z, first_stage)
            change = np.inf if film is None else np.max(np.abs(result.theta - _theta(film)) / np.abs(result.theta))
            try:
                film = FilmCoefficients.of(result.theta[:4], result.theta[4:])
            except ParameterError as err:
                if len(candidates) == 1:
                    raise IdentificationError(f"the fit is not a usable film: {err}") from err
                film = None
                break
            if change < 1e-8:
                break
        assert result is not None
        rms = float(np.sqrt(np.mean(np.concatenate(result.errors) ** 2)))
        search.append((d, rms))
        if film is not None and (best is None or rms < best[0]):
            best = (rms, d, result, passes)
    if best is None:
        raise IdentificationError("the fit is not a usable film at any command delay "
                                  f"0..{MAX_COMMAND_DELAY_SEARCH}")
    _, d, result, passes = best
    return FilmFit(FilmCoefficients.of(result.theta[:4], result.theta[4:]),
                   tuple(tuple(map(float, r)) for r in result.covariance()), result.fits, n, lags,
                   time.perf_counter() - began, bearing, command_delay=d,
                   command_delay_search=tuple(search) if len(candidates) > 1 else (), passes=passes,
                   instrument=source, duration_s=float(data.t[-1] - data.t[0]))


def _theta(film: FilmCoefficients) -> NDArray[np.float64]:
    return np.concatenate([film.stiffness.ravel(), film.damping.ravel()])


@dataclass(frozen=True)
class _Pass:
    theta: NDArray[np.float64]
    errors: tuple[NDArray[np.float64], NDArray[np.float64]]
    fits: tuple[float, float]
    phi_hat: NDArray[np.float64]
    """the regressors' projections on the instruments, columns scaled to unit norm by ``scale``"""
    scale: NDArray[np.float64]

    def covariance(self) -> NDArray[np.float64]:
        """(8, 8) of theta, NAMES order."""
        both = np.tile(self.scale, 2)                    # both rows' columns
        cov = _long_run_covariance(self.phi_hat, list(self.errors)) / np.outer(both, both)
        # map the regression's (row, [Kx, Ky, Cx, Cy, 1]) to NAMES (signs flip, so variances do not)
        index = {(0, 0): 0, (0, 1): 1, (1, 0): 2, (1, 1): 3, (0, 2): 4, (0, 3): 5, (1, 2): 6, (1, 3): 7}
        full = np.zeros((8, 8))
        for (r1, c1), i in index.items():
            for (r2, c2), j in index.items():
                full[i, j] = cov[r1 * 5 + c1, r2 * 5 + c2]
        return full


def _two_stage(reg: Regression, keep: NDArray[np.bool_], Z: NDArray[np.float64],
               first_stage: NDArray[np.float64]) -> _Pass:
    """One 2SLS pass on the kept rows: theta in NAMES order, residuals, fits (the covariance on demand)."""
    target = reg.target[keep]
    # first stage: the regressors (and the intercept) projected on the instruments
    phi = np.column_stack([reg.regressors, np.ones(reg.target.shape[0])])[keep]
    phi_hat = Z @ (first_stage @ phi)
    # columns scaled to unit norm: I_x (~1e-9 m s), dx (~1e-8 m) and the intercept differ by 1e9
    scale = np.linalg.norm(phi_hat, axis=0)
    scale[scale == 0.0] = 1.0
    phi_hat = phi_hat / scale
    theta = np.zeros(8)
    errors = []
    fits = []
    for row in range(2):                       # x rows: K_x., C_x.; y rows: K_y., C_y.
        b, *_ = np.linalg.lstsq(phi_hat, target[:, row], rcond=None)
        b = b / scale
        errors.append(target[:, row] - phi @ b)
        fits.append(fit_percent(target[:, row], phi @ b))
        theta[[2 * row, 2 * row + 1]] = -b[[0, 1]]
        theta[[4 + 2 * row, 4 + 2 * row + 1]] = -b[[2, 3]]
    return _Pass(theta, (errors[0], errors[1]), (fits[0], fits[1]), phi_hat, scale)


def _long_run_covariance(phi_hat: NDArray[np.float64], errors: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Covariance of the stacked 2SLS estimates of both rows (10 x 10), from the equation error's spectrum.

    The sandwich around Var(sum_k phi_hat_k e_k) = (1/N) sum_j conj(Phi_a(w_j)) Phi_b(w_j) F_rs(w_j),
    Phi the DFT of the regressors' projections, F the 2 x 2 spectrum of the two rows' errors
    estimated by the periodogram smoothed over ``SPECTRUM_BINS`` frequencies. It takes the error
    as stationary and independent of the instruments (sensor noise is), and unlike a sum of
    lagged autocovariances it resolves a long-run variance near zero: the differenced
    displacement and velocity noise in the rows (C (x_k+1 - x_k), m (v_k+1 - v_k)) has none,
    which Newey-West's weights overstate (up to 5 times in a standard error) and unweighted
    lag-1 terms cannot resolve against their own sampling noise.
    """
    n = phi_hat.shape[0]
    # A^-1 from A's eigenvalues, not inv(): regressors that one record leaves (nearly) collinear make A
    # numerically singular, and inv() then returned a "covariance" with negative variances of 1e12. Here
    # such a direction gets a huge variance, which says what is true: the record does not determine it.
    lam, V = np.linalg.eigh(phi_hat.T @ phi_hat)
    lam = np.maximum(lam, np.finfo(float).eps * max(float(lam[-1]), np.finfo(float).tiny))
    A_inv = (V / lam) @ V.T
    P = np.fft.fft(phi_hat, axis=0)
    E = np.fft.fft(np.column_stack(errors), axis=0)
    periodogram = E[:, :, None] * np.conj(E[:, None, :]) / n
    F = (uniform_filter1d(periodogram.real, SPECTRUM_BINS, axis=0, mode="wrap")
         + 1j * uniform_filter1d(periodogram.imag, SPECTRUM_BINS, axis=0, mode="wrap"))
    p = phi_hat.shape[1]
    S = np.einsum("jrs,ja,jb->rasb", F, np.conj(P), P).real.reshape(2 * p, 2 * p) / n
    # S is a covariance: factor it (its rounding's negative eigenvalues to zero) so that the sandwich is
    # one by construction, symmetric with a non-negative diagonal, however ill-conditioned the bread
    w, U = np.linalg.eigh((S + S.T) / 2.0)
    root = np.kron(np.eye(len(errors)), A_inv) @ (U * np.sqrt(np.clip(w, 0.0, None)))
    return np.asarray(root @ root.T, dtype=np.float64)


def validation_fit(fit: FilmFit, data: FilmData, valve: ValveModel | None = ValveModel()) -> tuple[float, float]:
    """The integrated equation on other data with the identified film: fit (%) of the x and y rows.

    The intercepts are refitted (the operating point may differ); the coefficients are not.
    """
    reg = regression(data, fit.bearing, valve, command_delay=fit.command_delay, film=fit.film)
    K, C = fit.film.stiffness, fit.film.damping
    rows = data.intervals()
    out = []
    for row in range(2):
        pred = -(reg.regressors[rows, :2] @ K[row] + reg.regressors[rows, 2:] @ C[row])
        offset = np.mean(reg.target[rows, row] - pred)
        out.append(fit_percent(reg.target[rows, row], pred + offset))
    return out[0], out[1]
