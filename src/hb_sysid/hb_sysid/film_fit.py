"""The bearing's own film coefficients K (2x2) and C (2x2) from a closed-loop record (no ROS import).

The equation of motion (Eq. 1), m x'' = -K x - C x' + beta A_e dP - w, with dP = [P3 - P1,
P4 - P2] the recess pressure differences and w the load, integrated over each sample
interval [t_k, t_k+1] is exactly

    m (v_k+1 - v_k) - beta A_e I_P,k + T w_k = -K I_x,k - C (x_k+1 - x_k),

linear in the eight coefficients (the load is held over the interval, as the rig holds
it). The integrals come from the samples. I_x by the quintic Hermite rule
T (x_k + x_k+1)/2 + T^2 (v_k - v_k+1)/10 + T^3 (a_k + a_k+1)/120 (displacement and velocity
are measured, the accelerations a come from the equation itself with the current estimate:
the fit is iterated to its fixed point, from the cubic rule T (x_k + x_k+1)/2 +
T^2 (v_k - v_k+1)/12; error O(T^7)). The quintic rule follows the fast inertial mode (near
-3,400 rad/s) that a load step excites, so the intervals just after a step stay in the
fit: with the load feedforward on (the default controller) they are where the record
says most about K against C, because the feedforward cancels the load's effect on the
motion one sample after it acts. I_P by the trapezoid of the measured pressures plus the
intersample correction of the valve model driven by the recorded voltages (the exact ZOH
integral of the modelled pressure minus the trapezoid of its samples): the valve's fast
pole bends the pressure inside a sample, the correction carries that bend, the
measurements carry the level. Without recorded voltages the correction is left out (and
the fit is biased by the bend).

**Command delay.** The voltage recorded at t_k answers the sample of t_k and acts over
[t_k+d, t_k+d+1) (the rig's d = 1: the command arrives after its sample;
``hb_plant.command_delay``). The bend is computed with the voltages as they act: given
(``command_delay``) or estimated, the integer d in 0..``MAX_COMMAND_DELAY_SEARCH`` whose
fit leaves the smallest equation error (reported with every candidate's).

**Closed loop, consistently.** The controller feeds the noisy measurements back, so the
pressures, displacements and velocities in the regression are all correlated with the
measurement noise in the equation error: least squares would be biased. Instrumental
variables fix it: the instruments are the recent values (lags 0..L) of the external
load, which the experiment makes a PRBS on each axis (``load_profile: prbs``); the load
is independent of the sensor noise, yet drives every regressor through the closed loop.
Two-stage least squares over these instruments is consistent (the estimate converges to
the true coefficients as the record grows, whatever the controller), and its covariance
is the heteroscedasticity- and autocorrelation-consistent (Newey-West) sandwich: the
equation error is a moving average (differences of white noise).

Output: the eight coefficients with standard errors, the open-loop poles they imply
(with standard errors of their real and imaginary parts, by first-order propagation), the
soft principal axis (stiffness and damping with standard errors: what sets the unstable
pole, a small difference of large coefficients), the command delay, the fit of the
integrated equation on validation data, and ``film_stiffness`` / ``film_damping`` for
the plant and the controller's design model (``FILM_PARAMETERS``).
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
from scipy.signal import cont2discrete, lfilter

from hb_sysid.valve_fit import IdentificationError, fit_percent

NAMES = ("K_xx", "K_xy", "K_yx", "K_yy", "C_xx", "C_xy", "C_yx", "C_yy")
MAX_COMMAND_DELAY_SEARCH = 3
"""Largest command delay (samples) the fit tries when it estimates the delay."""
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
    """(N, 4) valve voltages (V) as commanded at each sample (they act ``command_delay`` samples later), or None"""

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.t)))

    def part(self, begin: int, end: int) -> FilmData:
        return FilmData(self.t[begin:end], self.state[begin:end], self.pressure[begin:end], self.load[begin:end],
                        None if self.voltage is None else self.voltage[begin:end])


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
    accelerations of ``film`` (the fixed point's current estimate); the bend with the voltages
    acting ``command_delay`` samples after they are recorded."""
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
    i_p = T * (dp[:-1] + dp[1:]) / 2.0
    if data.voltage is not None and valve is not None:
        bend = pressure_bend(acting_voltage(data.voltage, command_delay), valve, T)
        i_p = i_p + np.column_stack([bend[:, 2] - bend[:, 0], bend[:, 3] - bend[:, 1]])
    dv = np.diff(V, axis=0)
    target = bearing.mass * dv - bearing.force_per_pressure * i_p + T * w
    regressors = np.column_stack([i_x, np.diff(X, axis=0)])
    return Regression(target, regressors, w)


def instruments(load: NDArray[np.float64], lags: int) -> NDArray[np.float64]:
    """(N-1, 2 (lags + 1) + 1): w_x, w_y at lags 0..``lags`` (zero before the record) and a constant."""
    n = load.shape[0]
    cols = [np.ones(n)]
    for j in range(lags + 1):
        for c in range(2):
            col = np.zeros(n)
            col[j:] = load[:n - j, c]
            cols.append(col)
    return np.column_stack(cols)


@dataclass(frozen=True)
class FilmFit:
    """Identified film coefficients, their covariance, and what they imply."""

    film: FilmCoefficients
    covariance: tuple[tuple[float, ...], ...]
    """of [K_xx, K_xy, K_yx, K_yy, C_xx, C_xy, C_yx, C_yy]"""
    fit_percent_estimation: tuple[float, float]
    """the integrated equation, x and y rows (%)"""
    samples: int
    lags: int
    fit_time_s: float
    bearing: BearingParameters
    command_delay: int = 0
    """samples between a recorded voltage and the interval it acts over"""
    command_delay_search: tuple[tuple[int, float], ...] = ()
    """(d, equation error's rms over both rows) of every delay tried; empty when the delay was given"""
    passes: int = 1
    """passes of the quintic rule's fixed point"""

    @property
    def theta(self) -> NDArray[np.float64]:
        return np.concatenate([self.film.stiffness.ravel(), self.film.damping.ravel()])

    @property
    def std(self) -> NDArray[np.float64]:
        return np.sqrt(np.clip(np.diag(np.array(self.covariance)), 0.0, None))

    def open_loop_poles(self) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
        """Eigenvalues of the bearing's A with this film, with standard errors of their real and imaginary parts.

        First order, by central differences; a pair that is complex here and real at the
        truth (or the reverse) is where this linearisation is least trustworthy: read
        ``soft_axis`` beside it.
        """
        theta = self.theta
        p0 = self._poles(theta)
        Jr, Ji = np.empty((p0.size, theta.size)), np.empty((p0.size, theta.size))
        for i in range(theta.size):
            h = 1e-6 * max(abs(theta[i]), 1.0)
            up, down = theta.copy(), theta.copy()
            up[i] += h
            down[i] -= h
            pu, pd = self._poles(up), self._poles(down)
            Jr[:, i] = (pu.real - pd.real) / (2 * h)
            Ji[:, i] = (np.abs(pu.imag) - np.abs(pd.imag)) / (2 * h)
        cov = np.array(self.covariance)

        def std(J: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.sqrt(np.clip(np.einsum("pi,ij,pj->p", J, cov, J), 0.0, None))
        return p0, std(Jr), std(Ji)

    def _poles(self, theta: NDArray[np.float64]) -> NDArray[np.complex128]:
        b = self.bearing
        return bearing_model(BearingParameters(mass=b.mass, effective_area=b.effective_area,
                                               pressure_ratio=b.pressure_ratio, supply_pressure=b.supply_pressure,
                                               film=FilmCoefficients.of(theta[:4], theta[4:]))).open_loop_poles

    def soft_axis(self) -> dict[str, float]:
        """Stiffness and damping along the soft principal axis of the symmetric stiffness, with standard errors.

        The paper's film is nearly singular (soft stiffness about 1e-5 of the stiff one), so
        the soft axis, which sets the unstable pole, is a small difference of large
        coefficients: its standard error says how well the record determines it.
        """
        K_sym = (self.film.stiffness + self.film.stiffness.T) / 2.0
        _vals, vecs = np.linalg.eigh(K_sym)
        n = vecs[:, 0]
        g = np.outer(n, n).ravel()                      # d(n' K n)/dK_ij
        cov = np.array(self.covariance)
        gk, gc = np.concatenate([g, np.zeros(4)]), np.concatenate([np.zeros(4), g])
        return {"angle_deg": float(np.degrees(np.arctan2(n[1], n[0])) % 180.0),
                "stiffness_N_per_m": float(gk @ self.theta), "stiffness_std": float(np.sqrt(max(gk @ cov @ gk, 0))),
                "damping_N_s_per_m": float(gc @ self.theta), "damping_std": float(np.sqrt(max(gc @ cov @ gc, 0)))}

    def parameters_yaml(self) -> dict[str, object]:
        """``film_stiffness`` / ``film_damping`` under ``/**`` (sim_plant, sfc_controller, design_tool), and
        the controller told to design on them (``design_film: parameters``)."""
        return {"/**": {"ros__parameters": self.film.as_lists()},
                "sfc_controller": {"ros__parameters": {"design_film": "parameters"}}}

    def as_dict(self) -> dict[str, object]:
        poles, p_re, p_im = self.open_loop_poles()
        return {"coefficients": {n: float(v) for n, v in zip(NAMES, self.theta, strict=True)},
                "standard_errors": {n: float(v) for n, v in zip(NAMES, self.std, strict=True)},
                "open_loop_poles_rad_per_s": [str(complex(p)) if p.imag else float(p.real) for p in poles],
                "open_loop_poles_std_real": [float(v) for v in p_re],
                "open_loop_poles_std_imag": [float(v) for v in p_im], "soft_axis": self.soft_axis(),
                "fit_percent_estimation": list(self.fit_percent_estimation), "samples": self.samples,
                "instrument_lags": self.lags, "fit_time_s": self.fit_time_s,
                "command_delay_samples": self.command_delay,
                "command_delay_estimated": bool(self.command_delay_search),
                "command_delay_search": [{"delay_samples": d, "equation_error_rms": e}
                                         for d, e in self.command_delay_search],
                "fixed_point_passes": self.passes}


def settled_rows(load: NDArray[np.float64], after: int) -> NDArray[np.bool_]:
    """Intervals at least ``after`` samples after the last load change (a step excites the fast
    inertial mode, near -3,400 rad/s, which no quadrature of 1 kHz samples follows)."""
    changed = np.zeros(load.shape[0], dtype=bool)
    changed[1:] = np.any(np.diff(load, axis=0) != 0.0, axis=1)
    keep = np.ones(load.shape[0], dtype=bool)
    for j in range(after):
        keep[j:] &= ~changed[:load.shape[0] - j]
    return keep


def fit_film(data: FilmData, *, bearing: BearingParameters = BearingParameters(),
             valve: ValveModel | None = ValveModel(), lags: int = 20, settle: int = 0,
             command_delay: int | None = None) -> FilmFit:
    """Two-stage least squares of the integrated equation of motion with load instruments.

    Args:
        data: a closed-loop record whose load varies (a PRBS on both axes identifies every coefficient).
        bearing: mass, effective area, pressure ratio (Table 1; the film in it is ignored).
        valve: the valve model for the pressures' intersample bend (None: trapezoid only).
        lags: instrument lags 0..lags of each load component.
        settle: leave out the intervals fewer than ``settle`` samples after a load change (0: keep
            them; the quintic rule follows the transient, and with load feedforward they carry the
            information).
        command_delay: samples between a recorded voltage and the interval it acts over (the rig's: 1);
            None: estimated, 0..MAX_COMMAND_DELAY_SEARCH (only the bend depends on it; without
            voltages or valve model it is 0).

    Raises:
        IdentificationError: too few samples, no load variation on an axis, non-finite data, a delay
            out of range.
    """
    began = time.perf_counter()
    n = data.t.size
    if n < 20 * (lags + 2):
        raise IdentificationError(f"{n} samples are too few for {lags + 1} instrument lags (need >= {20 * (lags + 2)})")
    for name, a in (("state", data.state), ("pressure", data.pressure), ("load", data.load)):
        if not np.all(np.isfinite(a)):
            raise IdentificationError(f"the {name} samples contain non-finite values")
    for axis, c in (("x", 0), ("y", 1)):
        if np.ptp(data.load[:, c]) == 0.0:
            raise IdentificationError(f"the load does not vary along {axis}: nothing identifies the film "
                                      "(record with load_profile: prbs)")
    uses_voltage = data.voltage is not None and valve is not None
    if command_delay is not None and not 0 <= command_delay <= n // 2:
        raise IdentificationError(f"command delay {command_delay} samples is outside [0, {n // 2}]")
    keep = settled_rows(data.load[:-1], settle)
    Z = instruments(data.load[:-1], lags)[keep]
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
                   tuple(tuple(map(float, r)) for r in result.covariance), result.fits, n, lags,
                   time.perf_counter() - began, bearing, command_delay=d,
                   command_delay_search=tuple(search) if len(candidates) > 1 else (), passes=passes)


def _theta(film: FilmCoefficients) -> NDArray[np.float64]:
    return np.concatenate([film.stiffness.ravel(), film.damping.ravel()])


@dataclass(frozen=True)
class _Pass:
    theta: NDArray[np.float64]
    covariance: NDArray[np.float64]
    errors: tuple[NDArray[np.float64], NDArray[np.float64]]
    fits: tuple[float, float]


def _two_stage(reg: Regression, keep: NDArray[np.bool_], Z: NDArray[np.float64],
               first_stage: NDArray[np.float64]) -> _Pass:
    """One 2SLS pass on the kept rows: theta in NAMES order, its HAC covariance, residuals, fits."""
    target = reg.target[keep]
    # first stage: the regressors (and the intercept) projected on the instruments
    phi = np.column_stack([reg.regressors, np.ones(reg.target.shape[0])])[keep]
    phi_hat = Z @ (first_stage @ phi)
    theta = np.zeros(8)
    errors = []
    fits = []
    for row in range(2):                       # x rows: K_x., C_x.; y rows: K_y., C_y.
        b, *_ = np.linalg.lstsq(phi_hat, target[:, row], rcond=None)
        errors.append(target[:, row] - phi @ b)
        fits.append(fit_percent(target[:, row], phi @ b))
        theta[[2 * row, 2 * row + 1]] = -b[[0, 1]]
        theta[[4 + 2 * row, 4 + 2 * row + 1]] = -b[[2, 3]]
    cov = _hac_covariance(phi_hat, errors, max_lag=2)
    # map the regression's (row, [Kx, Ky, Cx, Cy, 1]) to NAMES (signs flip, so variances do not)
    index = {(0, 0): 0, (0, 1): 1, (1, 0): 2, (1, 1): 3, (0, 2): 4, (0, 3): 5, (1, 2): 6, (1, 3): 7}
    full = np.zeros((8, 8))
    for (r1, c1), i in index.items():
        for (r2, c2), j in index.items():
            full[i, j] = cov[r1 * 5 + c1, r2 * 5 + c2]
    return _Pass(theta, full, (errors[0], errors[1]), (fits[0], fits[1]))


def _hac_covariance(phi_hat: NDArray[np.float64], errors: list[NDArray[np.float64]],
                    max_lag: int) -> NDArray[np.float64]:
    """Newey-West covariance of the stacked 2SLS estimates of both rows (10 x 10)."""
    p = phi_hat.shape[1]
    A_inv = np.linalg.inv(phi_hat.T @ phi_hat)
    scores = np.hstack([phi_hat * e[:, None] for e in errors])       # (N, 2p)
    S = scores.T @ scores
    for lag in range(1, max_lag + 1):
        weight = 1.0 - lag / (max_lag + 1)
        G = scores[lag:].T @ scores[:-lag]
        S += weight * (G + G.T)
    bread = np.kron(np.eye(len(errors)), A_inv)
    return bread @ S @ bread.T if p else S


def validation_fit(fit: FilmFit, data: FilmData, valve: ValveModel | None = ValveModel()) -> tuple[float, float]:
    """The integrated equation on other data with the identified film: fit (%) of the x and y rows.

    The intercepts are refitted (the operating point may differ); the coefficients are not.
    """
    reg = regression(data, fit.bearing, valve, command_delay=fit.command_delay, film=fit.film)
    K, C = fit.film.stiffness, fit.film.damping
    out = []
    for row in range(2):
        pred = -(reg.regressors[:, :2] @ K[row] + reg.regressors[:, 2:] @ C[row])
        offset = np.mean(reg.target[:, row] - pred)
        out.append(fit_percent(reg.target[:, row], pred + offset))
    return out[0], out[1]
