"""What the film fit returns: K, C with their covariance, and what they imply (no ROS import).

``FilmFit`` holds the eight coefficients (``NAMES`` order) and their covariance, and derives
from them: the open-loop poles (first-order standard errors), the soft principal axis
(stiffness and damping with exact standard errors: both are linear in the coefficients),
the slow pole pair with 95 % intervals (``slow_poles``: by drawing the coefficients from
their normal distribution, because the pair may be real at the truth and complex in the
estimate), and whether the record determines the unstable pole (``unstable_pole``: the
sign of det K, and if undetermined, the record it would take). See
``hb_sysid.film_fit`` and docs/film_identification.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hb_model.bearing import BearingParameters, FilmCoefficients, bearing_model
from hb_model.uncertainty import SOFT_MODE
from numpy.typing import NDArray

NAMES = ("K_xx", "K_xy", "K_yx", "K_yy", "C_xx", "C_xy", "C_yx", "C_yy")
DETERMINED_Z = 2.0
"""|estimate| / standard error above which the record determines a sign (about 95 %, two-sided)."""
RESOLVE_STIFFNESS = abs(SOFT_MODE[0])
"""N/m: the soft-axis stiffness magnitude the excitation advice resolves by default (the paper's, 189 N/m)."""
POLE_DRAWS = 4000
"""coefficient draws behind the slow poles' intervals"""


UNDETERMINED = "not determined by the record"
VERDICTS = ("unstable", "no unstable pole", UNDETERMINED)
"""``UnstablePole.verdict``: det K below -2, above +2 standard errors, or in between."""


@dataclass(frozen=True)
class SlowPoles:
    """The two slowest open-loop poles (rad/s) with 95 % intervals of their real parts."""

    poles: tuple[complex, complex]
    """the estimate's, by real part"""
    lower_real_interval: tuple[float, float]
    """of the pair's smaller real part (a complex pair has one real part for both)"""
    upper_real_interval: tuple[float, float]
    """of the larger one: the unstable pole's, if there is one"""
    complex_share: float
    """share of the coefficient draws whose pair is complex"""
    unstable_share: float
    """share of the draws whose upper pole is > 0"""

    def holds(self, poles: NDArray[np.complex128]) -> tuple[bool, bool]:
        """Whether the intervals hold the real parts of the slow pair of ``poles`` (all four, any order)."""
        lower, upper = np.sort(np.sort_complex(poles).real[2:])
        return (bool(self.lower_real_interval[0] <= lower <= self.lower_real_interval[1]),
                bool(self.upper_real_interval[0] <= upper <= self.upper_real_interval[1]))

    def as_dict(self) -> dict[str, object]:
        return {"poles_rad_per_s": [str(p) for p in self.poles],
                "lower_real_interval_95": list(self.lower_real_interval),
                "upper_real_interval_95": list(self.upper_real_interval),
                "complex_share": self.complex_share, "unstable_share": self.unstable_share}


@dataclass(frozen=True)
class ExcitationNeeded:
    """The record that would resolve a soft stiffness of ``resolve`` N/m at 2 standard errors, each factor alone."""

    resolve: float
    """N/m"""
    standard_error: float
    """N/m, the standard error that does it (resolve / 2)"""
    duration_factor: float
    """on the estimation record's length, at the same excitation (the error goes as 1/sqrt(duration))"""
    duration_s: float
    """the estimation record that takes (s)"""
    amplitude_factor: float
    """on the excitation's amplitude along the soft axis, at the same length (the error goes as 1/amplitude)"""

    def as_dict(self) -> dict[str, float]:
        return {"resolve_N_per_m": self.resolve, "standard_error_N_per_m": self.standard_error,
                "duration_factor": self.duration_factor, "duration_s": self.duration_s,
                "amplitude_factor": self.amplitude_factor}


@dataclass(frozen=True)
class UnstablePole:
    """Whether the record determines the film's real unstable pole (``FilmFit.unstable_pole``)."""

    verdict: str
    """one of ``VERDICTS``"""
    z: float
    """``stiffness`` / ``stiffness_std``"""
    stiffness: float
    """det K over the stiff principal stiffness (N/m): the soft-axis stiffness, for a symmetric K"""
    stiffness_std: float
    soft_axis_angle_deg: float
    needed: ExcitationNeeded | None
    """when not determined: the record that would determine it"""

    @property
    def determined(self) -> bool:
        return self.verdict != UNDETERMINED

    def as_dict(self) -> dict[str, object]:
        return {"verdict": self.verdict, "z": self.z, "effective_soft_stiffness_N_per_m": self.stiffness,
                "effective_soft_stiffness_std": self.stiffness_std, "soft_axis_angle_deg": self.soft_axis_angle_deg,
                "needed": None if self.needed is None else self.needed.as_dict()}


@dataclass(frozen=True)
class FilmFit:
    """Identified film coefficients, their covariance, and what they imply."""

    film: FilmCoefficients
    covariance: tuple[tuple[float, ...], ...]
    """of [K_xx, K_xy, K_yx, K_yy, C_xx, C_xy, C_yx, C_yy] (N/m, N s/m)"""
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
    instrument: str = "load"
    """the external signal the instruments come from: ``load`` or ``valve_excitation``"""
    duration_s: float = 0.0
    """length of the estimation record (s)"""

    @property
    def theta(self) -> NDArray[np.float64]:
        """The eight coefficients, ``NAMES`` order."""
        return np.concatenate([self.film.stiffness.ravel(), self.film.damping.ravel()])

    @property
    def std(self) -> NDArray[np.float64]:
        """Their standard errors."""
        return np.sqrt(np.clip(np.diag(np.array(self.covariance)), 0.0, None))

    def open_loop_poles(self) -> tuple[NDArray[np.complex128], NDArray[np.float64], NDArray[np.float64]]:
        """Eigenvalues of the bearing's A with this film (rad/s, by real part), with first-order standard
        errors of their real and imaginary parts (central differences).

        Good for the two stiff poles. For the slow pair use ``slow_poles``: near the point where
        it turns from real to complex the linearisation says nothing useful.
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
        return bearing_model(self._bearing(theta)).open_loop_poles

    def _bearing(self, theta: NDArray[np.float64]) -> BearingParameters:
        b = self.bearing
        return BearingParameters(mass=b.mass, effective_area=b.effective_area, pressure_ratio=b.pressure_ratio,
                                 supply_pressure=b.supply_pressure, film=FilmCoefficients.of(theta[:4], theta[4:]))

    def soft_axis(self) -> dict[str, float]:
        """Stiffness (N/m) and damping (N s/m) along the soft principal axis of the symmetric stiffness,
        with standard errors, and the axis' angle from +x (deg, in [0, 180)).

        n' K n and n' C n for the axis n of the estimate: linear in the coefficients, so the
        standard errors are exact for the covariance. A small difference of large coefficients
        (the paper's soft stiffness is about 1e-6 of the stiff one).
        """
        n = self._soft_direction()
        g = np.outer(n, n).ravel()                      # d(n' K n)/dK_ij
        cov = np.array(self.covariance)
        gk, gc = np.concatenate([g, np.zeros(4)]), np.concatenate([np.zeros(4), g])
        return {"angle_deg": float(np.degrees(np.arctan2(n[1], n[0])) % 180.0),
                "stiffness_N_per_m": float(gk @ self.theta), "stiffness_std": float(np.sqrt(max(gk @ cov @ gk, 0))),
                "damping_N_s_per_m": float(gc @ self.theta), "damping_std": float(np.sqrt(max(gc @ cov @ gc, 0)))}

    def _soft_direction(self) -> NDArray[np.float64]:
        _vals, vecs = np.linalg.eigh((self.film.stiffness + self.film.stiffness.T) / 2.0)
        n: NDArray[np.float64] = vecs[:, 0]
        return n

    def slow_poles(self, draws: int = POLE_DRAWS, seed: int = 0) -> SlowPoles:
        """The two slowest open-loop poles with 95 % intervals of their real parts.

        Intervals: the 2.5 and 97.5 percentiles over ``draws`` coefficient vectors from the
        normal distribution of the estimate (``seed``: reproducible).
        """
        poles = self._poles(self.theta)[2:]
        rng = np.random.default_rng(seed)
        std = np.where(self.std > 0.0, self.std, 1.0)
        vals, vecs = np.linalg.eigh(np.array(self.covariance) / np.outer(std, std))     # correlations: one scale
        root = vecs * np.sqrt(np.clip(vals, 0.0, None))
        thetas = self.theta + (rng.standard_normal((draws, 8)) @ root.T) * std
        slow = np.sort_complex(np.linalg.eigvals(self._system_matrices(thetas)))[:, 2:]
        re = np.sort(slow.real, axis=1)
        lo, hi = np.percentile(re, [2.5, 97.5], axis=0)
        return SlowPoles((complex(poles[0]), complex(poles[1])), (float(lo[0]), float(hi[0])),
                         (float(lo[1]), float(hi[1])), float(np.mean(np.abs(slow.imag).max(axis=1) > 0.0)),
                         float(np.mean(re[:, 1] > 0.0)))

    def _system_matrices(self, thetas: NDArray[np.float64]) -> NDArray[np.float64]:
        """(draws, 4, 4) the bearing's A for each row of ``thetas`` (``bearing_model``'s layout)."""
        m = self.bearing.mass
        A = np.zeros((thetas.shape[0], 4, 4))
        A[:, 0, 1] = A[:, 2, 3] = 1.0
        A[:, 1, [0, 2]] = -thetas[:, 0:2] / m
        A[:, 1, [1, 3]] = -thetas[:, 4:6] / m
        A[:, 3, [0, 2]] = -thetas[:, 2:4] / m
        A[:, 3, [1, 3]] = -thetas[:, 6:8] / m
        return A

    def unstable_pole(self, resolve: float = RESOLVE_STIFFNESS) -> UnstablePole:
        """Whether the record determines the sign of the film's real unstable pole, and if not, what would.

        The characteristic polynomial of the bearing at s = 0 is det(K) / m^2: det K < 0 means
        one real pole > 0 (the stiff axis holds the other three stable). The statistic is det K
        over the stiff principal stiffness (N/m; the soft-axis stiffness for a symmetric K), its
        standard error by first order (det K is bilinear: the second-order term, a product of two
        coefficient errors, is negligible against the stiff stiffness). Verdict ``"unstable"`` at
        z <= -2, ``"no unstable pole"`` at z >= 2, else ``UNDETERMINED`` with the record that
        would resolve ``resolve`` N/m (default the paper's soft stiffness, 189 N/m).
        """
        K = self.film.stiffness
        grad = np.concatenate([[K[1, 1], -K[1, 0], -K[0, 1], K[0, 0]], np.zeros(4)])     # d det / d theta
        det_std = float(np.sqrt(max(grad @ np.array(self.covariance) @ grad, 0.0)))
        stiff = float(np.max(np.linalg.eigvalsh((K + K.T) / 2.0)))
        k, k_std = float(np.linalg.det(K)) / stiff, det_std / abs(stiff)
        z = k / k_std if k_std > 0.0 else float(np.copysign(np.inf, k))
        verdict = "unstable" if z <= -DETERMINED_Z else "no unstable pole" if z >= DETERMINED_Z else UNDETERMINED
        needed = None
        if verdict == UNDETERMINED:
            target = resolve / DETERMINED_Z
            factor = k_std / target
            needed = ExcitationNeeded(resolve, target, factor ** 2, factor ** 2 * self.duration_s, factor)
        return UnstablePole(verdict, float(z), k, k_std, self.soft_axis()["angle_deg"], needed)

    def parameters_yaml(self) -> dict[str, object]:
        """``film_stiffness`` / ``film_damping`` under ``/**`` (sim_plant, sfc_controller, design_tool), and
        the controller told to design on them (``design_film: parameters``)."""
        return {"/**": {"ros__parameters": self.film.as_lists()},
                "sfc_controller": {"ros__parameters": {"design_film": "parameters"}}}

    def as_dict(self) -> dict[str, object]:
        """Everything above, JSON-ready."""
        poles, p_re, p_im = self.open_loop_poles()
        return {"coefficients": {n: float(v) for n, v in zip(NAMES, self.theta, strict=True)},
                "standard_errors": {n: float(v) for n, v in zip(NAMES, self.std, strict=True)},
                "open_loop_poles_rad_per_s": [str(complex(p)) if p.imag else float(p.real) for p in poles],
                "open_loop_poles_std_real": [float(v) for v in p_re],
                "open_loop_poles_std_imag": [float(v) for v in p_im], "slow_poles": self.slow_poles().as_dict(),
                "soft_axis": self.soft_axis(), "unstable_pole": self.unstable_pole().as_dict(),
                "fit_percent_estimation": list(self.fit_percent_estimation), "samples": self.samples,
                "duration_s": self.duration_s, "instrument": self.instrument,
                "instrument_lags": self.lags, "fit_time_s": self.fit_time_s,
                "command_delay_samples": self.command_delay,
                "command_delay_estimated": bool(self.command_delay_search),
                "command_delay_search": [{"delay_samples": d, "equation_error_rms": e}
                                         for d, e in self.command_delay_search],
                "fixed_point_passes": self.passes}
