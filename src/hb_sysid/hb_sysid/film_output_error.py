"""The film and the four valves from one closed-loop record, by output error on the held voltages (no ROS import).

``fit_film_output_error(data, start, valves, certain=...)`` fits the film's eight coefficients, the four valves'
gain and pole factors and four pressure offsets together. The displacement fit (``hb_sysid.film_displacement``)
takes the measured pressures as the shaft's input, so their noise is in its input and only instruments keep it
unbiased: on the emulated target its soft axis came out 1 to 4 standard errors on the stable side, with
standard errors of several hundred N/m (docs/film_identification.md). Here nothing noisy is an input:

- **The model.** The shaft (4 states) and the four valves (2 states each), one linear system stepped exactly
  over each period (zero-order hold) from the voltage each valve held, the load and four constant pressure
  offsets (a real valve's pressure at the safe voltage off the model's). Its outputs are both displacements
  and the four recess pressures, each in units of its sensor's noise, so the pressures tell the valves and the
  displacements the film, in one fit.
- **Segments.** Only samples whose held voltage is known (``certain``: the target applied the host's command
  and the host knows which; measured; no pressure at a limit), in runs of at most ``segment`` samples. Each
  segment's 12 initial states are fitted too (a linear least squares inside each evaluation), so what happened
  before a segment (a late host, the target's own safe voltages) does not enter it.
- **Why unbiased in closed loop.** The noise is on the sensors, white, and the voltage held over an interval
  answers an earlier sample, so it is independent of the noise it is fitted against.
- **Segments left out.** First the valves and offsets from the pressures alone (they do not depend on the
  film), with a robust loss; segments whose pressures those valves miss by more than ``reject`` noise units
  (rms over the segment: a held voltage that was not what the valves held) are left out, which does not select
  on the film (a segment of 60 samples or more that only the sensors' noise disturbs reaches 1.5 by chance with
  a probability below 1e-8, chi-squared). Then everything together on all the others, from there (and where
  that does not converge or misses an output by more than ``RETRY_RMS``, again with the soft axis' stiffness
  from the best of ``SOFT_SCAN``: the displacement fit's may have the wrong sign; the better of the two kept).
  The joint fit leaves nothing out: what the film misses stays in its residual, and the residual decides
  whether the film is trusted.
- **Each segment's own forced response.** The response to the inputs is computed from rest at each segment's
  start for the unstable modes (over the whole record for the stable ones): from the record's start the unstable
  mode grows by e^16 over 45 s at the 80 deg rig's film, e^38 at a film the fit passes through, and the fitted
  start state that cancels it left rounding in the residual, which sent the fit to a wrong film.
- **Covariance.** Clustered by segment (the sandwich of each segment's score): a misfit that is not white
  noise inside a segment widens the standard errors instead of hiding in them. Its bread is inverted without
  truncation (``clustered_covariance``): a direction the record hardly determines keeps its huge variance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np
from hb_model.bearing import BearingParameters, FilmCoefficients
from hb_model.sampling import zoh
from hb_model.shaft_and_valves import shaft_and_valves
from hb_model.valve import ValveModel, perturbed_valve
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.signal import lfilter

from hb_sysid.film_displacement import CLIPPED, principal_frame
from hb_sysid.film_fit import FilmData
from hb_sysid.film_fit_result import FilmFit
from hb_sysid.valve_fit import IdentificationError

__all__ = ["MIN_SEGMENT", "REJECT", "SEGMENT", "OutputErrorFit", "clustered_covariance", "fit_film_output_error"]

SEGMENT = 1000
"""samples, the longest segment (longer runs are cut): more segments, more initial states, but a misfit stays local"""
MIN_SEGMENT = 60
"""samples, the shortest segment kept: its 12 initial states must leave most of its 6 x samples for the fit"""
REJECT = 1.5
"""noise units, the rms pressure misfit of a segment under the first pass's valves above which it is left out"""
OFFSET_UNIT = 1e3
"""Pa per unit of the offsets' coordinates"""
VALVE_UNIT = 1e-2
"""the valve factors' coordinates: log-factor / this"""
MAX_NFEV = 100
"""iterations of each joint fit: it converged in 7 to 41 on the emulated target (about 1 s each on 45 s of
record); more would be minutes of the operator's time on a record the model misses"""
RETRY_RMS = 1.1
"""noise units: a joint fit that misses some output by more than this (rms) is tried again from ``SOFT_SCAN``"""
SOFT_SCAN = (-3000.0, -1000.0, -500.0, -250.0, -100.0, 0.0, 250.0, 1000.0, 3000.0)
"""N/m, the soft-axis stiffnesses a second joint fit may start from (the one that explains the record best)"""
STEP = 1e-2
"""the finite differences' step in the scaled coordinates (1e-6 of a stiff coefficient, 1e-4 of a valve factor,
10 Pa): small against the standard errors, large against rounding"""


@dataclass(frozen=True)
class OutputErrorFit:
    """The output-error fit of a record: the film, the valves, and how well the model explains the record."""

    film: FilmFit
    """the film, its clustered covariance and what it implies (``FilmFit``)"""
    valve_gain_scale: NDArray[np.float64]
    """(4,) each valve's DC gain factor on the valve model"""
    valve_pole_scale: NDArray[np.float64]
    """(4 n,) each valve's pole factors, fast pole first (n the valve order)"""
    valve_gain_std: NDArray[np.float64]
    valve_pole_std: NDArray[np.float64]
    offsets: NDArray[np.float64]
    """(4,) Pa, each recess's pressure offset at the safe voltage"""
    residual_rms: NDArray[np.float64]
    """(6,) rms residual of [delta_x, delta_y, P_1..P_4] in units of the sensors' noise (1: explained to the noise)"""
    segments: int
    segments_left_out: int
    samples: int
    """samples in the kept segments"""


class _Segments:
    """The model's weighted output errors on a record's segments, the initial states projected out."""

    def __init__(self, data: FilmData, certain: NDArray[np.bool_], bearing: BearingParameters,
                 safe_voltage: float, bias_pressure: float, noise: Sequence[float], segment: int) -> None:
        self.period, self.bearing = data.period, bearing
        voltage = np.asarray(data.voltage, float) - safe_voltage
        load = np.asarray(data.load, float)
        # outside the segments an input only moves the state a segment starts from, which is fitted: any value
        self.inputs = np.nan_to_num(np.column_stack([voltage, load]), nan=0.0)
        ps = bearing.supply_pressure
        ok = np.asarray(certain, bool).copy()
        if data.measured is not None:
            ok &= np.asarray(data.measured, bool)
        ok &= np.isfinite(voltage).all(axis=1) & np.isfinite(data.pressure).all(axis=1)
        ok &= ~np.any((data.pressure >= (1.0 - CLIPPED) * ps) | (data.pressure <= CLIPPED * ps), axis=1)
        std = np.asarray(noise, float)
        std = np.repeat(std, [2, 4]) if std.size == 2 else std
        if std.shape != (6,) or not np.all(np.isfinite(std) & (std > 0.0)):
            raise IdentificationError(f"noise: {list(np.atleast_1d(noise))}, not 2 or 6 standard deviations > 0")
        self.weights = 1.0 / std
        """each output's weight: 1 / its sensor's noise"""
        self.y = np.column_stack([data.state[:, [0, 2]], data.pressure - bias_pressure])
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        self.pieces = [np.arange(s, min(s + segment, end)) for a, end in zip(edges[::2], edges[1::2], strict=True)
                       for s in range(a, end, segment) if min(s + segment, end) - s >= MIN_SEGMENT]

    def system(self, theta: NDArray[np.float64], valves: Sequence[ValveModel]) -> tuple[NDArray[np.float64], ...]:
        """(Phi, Gamma, C) of the shaft and the valves; inputs [v (4), w (2), offsets (4)], outputs 6."""
        system = shaft_and_valves(replace(self.bearing, film=FilmCoefficients.of(theta[:4], theta[4:])), valves)
        Phi, Gamma = zoh(system.A, np.hstack([system.B_v, system.B_w, system.B_e]), self.period)
        C = np.zeros((6, system.A.shape[0]))
        C[0, 0] = C[1, 2] = 1.0
        C[2:, 4:] = system.C_v
        return Phi, Gamma, C

    def errors(self, theta: NDArray[np.float64], valves: Sequence[ValveModel], offsets: NDArray[np.float64],
               pieces: Sequence[NDArray[np.int64]],
               weights: NDArray[np.float64] | None = None) -> list[NDArray[np.float64]]:
        """Each piece's (6 L,) weighted residual, its initial state fitted (``weights``: instead of the noise's;
        an output weighted 0 neither counts nor steers the initial state)."""
        w = self.weights if weights is None else weights
        Phi, Gamma, C = self.system(theta, valves)
        lam, V = np.linalg.eig(Phi)
        if np.linalg.cond(V) > 1e10:
            raise IdentificationError("the model's modes are not independent (repeated poles): no output-error fit")
        Vi = np.linalg.inv(V)
        ViG = Vi @ Gamma
        drive = self.inputs @ ViG[:, :6].T + ViG[:, 6:] @ offsets     # (n, modes); the offsets held throughout
        longest = max(q.size for q in pieces)
        kept = np.concatenate(pieces)
        starts = np.cumsum([0] + [q.size for q in pieces])
        # each segment's forced response from rest (a different start differs by a free response, which the
        # fitted start state takes): a stable mode's over the whole record at once, an unstable one's from each
        # segment's own start. From the record's start, an unstable mode grows by e^(p t) (e^16 over 45 s at the
        # 80 deg rig's p of 0.35 rad/s, e^38 at 0.85), and the start state that cancels it leaves rounding
        z = np.empty((lam.size, kept.size), dtype=complex)
        for m in range(lam.size):
            if abs(lam[m]) <= 1.0:
                z[m] = lfilter([0.0, 1.0], [1.0, -lam[m]], drive[:, m])[kept]
            else:
                for i, piece in enumerate(pieces):
                    z[m, starts[i]:starts[i + 1]] = lfilter([0.0, 1.0], [1.0, -lam[m]], drive[piece, m])
        CV = (C @ V) * w[:, None]
        response = (CV @ z).real.T + np.concatenate([[0.0, 0.0], offsets]) * w         # (kept samples, 6)
        # the free response to each initial state, sample by sample: [k, (output, state)] = C V diag(lam^k) V^-1,
        # and its orthonormal basis, one per segment length
        per_mode = (CV[:, :, None] * Vi[None, :, :]).transpose(1, 0, 2).reshape(lam.size, -1)
        free_all = ((lam[None, :] ** np.arange(longest)[:, None]) @ per_mode).real
        bases: dict[int, NDArray[np.float64]] = {}
        out = []
        for i, piece in enumerate(pieces):
            e = (self.y[piece] * w - response[starts[i]:starts[i + 1]]).ravel()
            if piece.size not in bases:
                bases[piece.size] = np.linalg.qr(free_all[:piece.size].reshape(6 * piece.size, -1))[0]
            q = bases[piece.size]
            out.append(e - q @ (q.T @ e))
        return out


def fit_film_output_error(data: FilmData, start: FilmCoefficients, valves: Sequence[ValveModel], *,
                          certain: NDArray[np.bool_], noise: Sequence[float], bias_pressure: float,
                          base_valve: ValveModel = ValveModel(), bearing: BearingParameters = BearingParameters(),
                          segment: int = SEGMENT, reject: float = REJECT) -> OutputErrorFit:
    """The film, valves and offsets that best explain the record (module docstring).

    Args:
        data: a closed-loop record whose ``voltage`` is what each valve held over each interval (NaN: not known).
        start: the film the fit starts from (the displacement fit's).
        valves: the four valves it starts from (stage 2's), each ``base_valve`` with its gain and poles scaled.
        certain: (N,) samples whose held voltage is known.
        noise: the sensors' noise standard deviations: [delta_x, delta_y (m), P_1..P_4 (Pa)], or (displacement,
            pressure) for both displacements and all four pressures.
        bias_pressure: Pa, the recesses' pressure at the safe voltage on the valve model.
        base_valve: the valve model the factors scale.
        bearing: mass, area, pressure ratio and supply pressure (its film is ignored).

    Raises:
        IdentificationError: no voltages, too few segments, or a fit that did not converge.
    """
    began = time.perf_counter()
    if data.voltage is None:
        raise IdentificationError("the record has no held voltages: no output-error fit")
    gains0, poles0 = _factors(valves, base_valve)
    order = poles0.size // 4
    model = _Segments(data, certain, bearing, base_valve.voltage_for_pressure(bias_pressure), bias_pressure,
                      noise, segment)
    rot, base, scale = principal_frame(start)
    n_valve = 4 + poles0.size

    def unpack(beta: NDArray[np.float64]) -> tuple[NDArray[np.float64], list[ValveModel], NDArray[np.float64]]:
        q = base + beta[:8] * scale
        theta = np.concatenate([rot @ q[0:4], rot @ q[4:8]])
        factors = np.exp(beta[8:8 + n_valve] * VALVE_UNIT)
        gains, poles = gains0 * factors[:4], poles0 * factors[4:]
        models = [perturbed_valve(base_valve, float(gains[k]), tuple(poles[order * k:order * (k + 1)]))
                  for k in range(4)]
        return theta, models, beta[8 + n_valve:] * OFFSET_UNIT

    n_par = 8 + n_valve + 4
    zero = np.zeros(n_par)
    # 1. the valves and offsets from the pressures alone (they do not depend on the film), robust to the
    #    segments whose held voltage was not what the valves held; those segments are then left out
    pressures = np.concatenate([[0.0, 0.0], model.weights[2:]])

    def pressure_residual(b: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate(model.errors(*unpack(np.concatenate([zero[:8], b])), model.pieces, pressures))

    try:
        first = least_squares(pressure_residual, zero[8:], method="trf", loss="soft_l1", f_scale=reject,
                              x_scale="jac", diff_step=STEP, ftol=1e-12, xtol=1e-10, max_nfev=60)
    except (np.linalg.LinAlgError, ValueError) as err:
        raise IdentificationError(f"the valves' fit met a singular step: {err}") from err
    beta0 = np.concatenate([zero[:8], first.x])
    misfit = model.errors(*unpack(beta0), model.pieces, pressures)
    pieces = _explained(model.pieces, misfit, reject)

    # No segment is left out from here on: a segment the film misses is evidence against that film, and leaving it
    # out lets a wrong film explain what is left (seen: a soft axis of -554 N/m against -227, 35 of 200 segments
    # left out, the rest explained to the noise)
    if len(pieces) < 2 * n_par:
        raise IdentificationError(f"{len(pieces)} segments the valves explain are too few (need >= {2 * n_par} "
                                  f"of {len(model.pieces)}: the others' held voltages were not what the valves "
                                  "held)")

    def residual(beta: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.concatenate(model.errors(*unpack(beta), pieces))

    def joint(beta_start: NDArray[np.float64]) -> Any:
        """Everything together from ``beta_start``: the solution."""
        try:
            # steps of STEP in the scaled coordinates (MINPACK's steps shrink with |x|, to where the
            # differences are rounding: standard errors 100 times too small, seen)
            sol = least_squares(residual, beta_start, method="trf", x_scale="jac", diff_step=STEP, max_nfev=MAX_NFEV)
        except (np.linalg.LinAlgError, ValueError) as err:
            raise IdentificationError(f"the output-error fit met a singular step: {err}") from err
        if not sol.success or not np.all(np.isfinite(sol.x)):
            raise IdentificationError(f"the output-error fit did not converge: {sol.message}")
        return sol

    def worst(sol: Any) -> float:
        return float(_rms(sol.fun).max())

    # 2. from the start; where that ends unconverged or missing an output, again from the soft-axis stiffness
    #    that explains the record best of a scan (the displacement fit's may have the wrong sign: from +837 N/m
    #    against -226 the fit had not converged in 40 iterations), and the better of the two kept
    tries: list[Any] = []
    failure: IdentificationError | None = None
    try:
        tries.append(joint(beta0))
    except IdentificationError as err:
        failure = err
    if not tries or worst(tries[0]) > RETRY_RMS:
        scan = []
        for k_soft in SOFT_SCAN:
            b = beta0.copy()
            b[3] = (k_soft - base[3]) / scale[3]
            scan.append((float(np.sum(residual(b) ** 2)), k_soft, b))
        try:
            tries.append(joint(min(scan, key=lambda c: c[0])[2]))
        except IdentificationError as err:
            failure = failure or err
    if not tries:
        assert failure is not None
        raise failure
    sol = min(tries, key=worst)
    theta, fitted, offsets = unpack(sol.x)
    r = sol.fun
    J = np.stack([(residual(sol.x + STEP * e) - residual(sol.x - STEP * e)) / (2.0 * STEP) for e in np.eye(n_par)],
                 axis=1)       # central differences at the solution, for the covariance
    try:
        cov_beta = clustered_covariance(J, r, [6 * q.size for q in pieces])
    except ValueError as err:
        raise IdentificationError(f"the output-error fit: {err}") from err
    D = np.zeros((8, n_par))                                   # d theta / d beta
    D[0:4, 0:4], D[4:8, 4:8] = rot * scale[0], rot * scale[4]
    cov = D @ cov_beta @ D.T
    factor_std = np.sqrt(np.clip(np.diag(cov_beta)[8:8 + n_valve], 0.0, None)) * VALVE_UNIT
    gains, poles = _factors(fitted, base_valve)
    try:
        film = FilmCoefficients.of(theta[:4], theta[4:])
    except ValueError as err:
        raise IdentificationError(f"the output-error fit is not a usable film: {err}") from err
    rms = _rms(r)
    kept_y = model.y[np.concatenate(pieces)] * model.weights
    fit_percent = tuple(float(100.0 * (1.0 - rms[i] / np.std(kept_y[:, i]))) for i in (0, 1))
    samples = int(sum(q.size for q in pieces))
    result = FilmFit(film, tuple(tuple(map(float, c)) for c in cov), (fit_percent[0], fit_percent[1]), samples, 0,
                     time.perf_counter() - began, bearing, passes=int(sol.nfev), instrument="valve_excitation",
                     duration_s=float(data.t[-1] - data.t[0]))
    return OutputErrorFit(result, gains, poles, gains * factor_std[:4], poles * factor_std[4:], offsets, rms,
                          len(pieces), len(model.pieces) - len(pieces), samples)


def clustered_covariance(J: NDArray[np.float64], r: NDArray[np.float64], sizes: Sequence[int]) -> NDArray[np.float64]:
    """The covariance of a least-squares solution, clustered (the sandwich of each cluster's score ``J_c' r_c``;
    ``sizes``: the clusters' rows, in order), with the small-sample factor c / (c - p).

    The bread (J'J)^-1 is taken from the SVD of J with its columns scaled to unit norm, never truncated: a
    pseudo-inverse sets a direction the record hardly determines to zero variance, so a film the record left
    open would come out with a tiny standard error (seen: a soft axis of -436 +- 0.2 N/m against a truth of
    -227). Here that direction gets the huge variance it has.

    Raises:
        ValueError: a direction the record does not determine at all (a singular value at rounding, numpy's
            rank tolerance): its score is zero too, so the sandwich would give it zero variance. Names the
            parameters (column indices) it moves.
    """
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0.0] = 1.0
    _, sigma, vt = np.linalg.svd(J / norms, full_matrices=False)
    open_directions = sigma <= sigma.max() * max(J.shape) * np.finfo(float).eps
    if open_directions.any():
        moved = sorted({int(i) for v in vt[open_directions] for i in np.flatnonzero(np.abs(v) > 0.1)})
        raise ValueError(f"the record does not determine parameters {moved} (a direction of the fit with no "
                         "information): no standard errors")
    ends = np.cumsum(sizes)
    scores = np.array([J[end - size:end].T @ r[end - size:end] for size, end in zip(sizes, ends, strict=True)])
    # bread @ meat @ bread as the Gram matrix A'A of A = scores @ bread, in the scaled coordinates: formed as a
    # product of the huge bread and the meat it loses its sign to rounding (a variance of -2e17, seen)
    a = ((scores / norms) @ vt.T / sigma ** 2) @ vt
    clusters, n_par = len(sizes), J.shape[1]
    return (a.T @ a) / np.outer(norms, norms) * clusters / max(clusters - n_par, 1)


def _explained(pieces: Sequence[NDArray[np.int64]], errors: Sequence[NDArray[np.float64]],
               reject: float) -> list[NDArray[np.int64]]:
    """The pieces whose rms pressure error (noise units) is within ``reject`` on every pressure."""
    worst = np.array([_rms(e)[2:].max() for e in errors])
    return [q for q, w in zip(pieces, worst, strict=True) if w <= reject]


def _rms(residual: NDArray[np.float64]) -> NDArray[np.float64]:
    """(6,) the rms of a residual laid out sample by sample [delta_x, delta_y, P_1..P_4], per output."""
    return np.asarray(np.sqrt(np.mean(residual.reshape(-1, 6) ** 2, axis=0)), dtype=np.float64)


def _factors(valves: Sequence[ValveModel], base: ValveModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(gain factors (4,), pole factors (4 n,)) of ``valves`` on ``base``, poles in increasing real part."""
    base_poles = np.sort(np.roots(base.denominator).real)
    base_gain = base.dc_gain
    gains = np.array([v.dc_gain / base_gain for v in valves])
    poles = np.concatenate([np.sort(np.roots(v.denominator).real) / base_poles for v in valves])
    return gains, poles
