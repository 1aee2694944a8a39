"""Linearised hydrostatic journal bearing: paper Eq. 1-8 and Table 1, in SI units.

State x = [delta_x, d(delta_x)/dt, delta_y, d(delta_y)/dt] (m, m/s).
Input u = [P_s1, P_s2, P_s3, P_s4], the absolute restrictor-input pressures (Pa).
Load W (N) at angle theta (rad) from +x; its force on the shaft is -W [cos, sin].

Table 1 leaves the oil-film coefficients K_ij, C_ij as N/A but gives the open-loop
poles. ``film_coefficients_from_poles`` derives a symmetric set that reproduces them
exactly; see its docstring and docs/model_and_control.md ("Film coefficients") for the reasoning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hb_model.errors import ParameterError, require_range
from hb_model.units import M2_PER_MM2, bar_to_pa

N_RECESSES = 4
"""Oil-fed recesses of the bearing, each with its valve (1: towards -x, 2: -y, 3: +x, 4: +y; Eq. 1)."""

PAPER_OPEN_LOOP_POLES: tuple[float, float, float, float] = (-3443.5, -144.7, -2.1, 0.3)
"""Open-loop poles quoted in the paper, Section 4.1 (rad/s)."""

MASS = 300.0
"""m, shaft mass (kg), Table 1."""
EFFECTIVE_AREA = 1600.0 * M2_PER_MM2
"""A_e, effective bearing area (m^2), Table 1."""
PRESSURE_RATIO = 0.5
"""beta, ratio of recess to restrictor-input pressure (-), Table 1."""
SUPPLY_PRESSURE = bar_to_pa(30.0)
"""P_s, supply pressure (Pa), Table 1."""

SETTLING_BAND = 1.0e-6
"""The band on the eccentricity |delta| (m) the paper holds the shaft within: 1 um (settling, the orbit's band)."""


@dataclass(frozen=True)
class FilmCoefficients:
    """Linearised oil-film stiffness (N/m) and damping (N s/m) coefficients, Eq. 1."""

    K_xx: float
    K_xy: float
    K_yx: float
    K_yy: float
    C_xx: float
    C_xy: float
    C_yx: float
    C_yy: float

    def __post_init__(self) -> None:
        if not np.all(np.isfinite(self.stiffness)):
            raise ParameterError("film_stiffness", self.stiffness.ravel().tolist(), "finite values")
        if not np.all(np.isfinite(self.damping)):
            raise ParameterError("film_damping", self.damping.ravel().tolist(), "finite values")

    @classmethod
    def of(cls, stiffness: object, damping: object) -> FilmCoefficients:
        """From [K_xx, K_xy, K_yx, K_yy] (N/m) and [C_xx, C_xy, C_yx, C_yy] (N s/m), or 2x2 matrices.

        Raises:
            ParameterError: naming ``film_stiffness`` / ``film_damping``: not 4 finite values.
        """
        k, c = np.ravel(np.asarray(stiffness, float)), np.ravel(np.asarray(damping, float))
        for name, v in (("film_stiffness", k), ("film_damping", c)):
            if v.size != 4:
                raise ParameterError(name, v.tolist(), "4 values [xx, xy, yx, yy]")
        return cls(*map(float, k), *map(float, c))

    def as_lists(self) -> dict[str, list[float]]:
        """The rig's parameters ``film_stiffness`` and ``film_damping``."""
        return {"film_stiffness": self.stiffness.ravel().tolist(), "film_damping": self.damping.ravel().tolist()}

    @property
    def stiffness(self) -> NDArray[np.float64]:
        """2x2 stiffness matrix [[K_xx, K_xy], [K_yx, K_yy]] (N/m)."""
        return np.array([[self.K_xx, self.K_xy], [self.K_yx, self.K_yy]])

    @property
    def damping(self) -> NDArray[np.float64]:
        """2x2 damping matrix [[C_xx, C_xy], [C_yx, C_yy]] (N s/m)."""
        return np.array([[self.C_xx, self.C_xy], [self.C_yx, self.C_yy]])


def film_coefficients_from_poles(mass: float,
                                 stiff_mode_poles: tuple[float, float],
                                 soft_mode_poles: tuple[float, float]) -> FilmCoefficients:
    """Symmetric film coefficients whose open-loop poles are the four given ones.

    Assumes the film is reciprocal (K_xy = K_yx, C_xy = C_yx) and that the four recesses
    are identical (K_xx = K_yy, C_xx = C_yy). Then stiffness and damping share the
    eigenvectors [1, 1] and [1, -1] (the 45-degree diagonals), and each diagonal is a
    mass-spring-damper m s^2 + c s + k whose roots are one pole pair:
    c = -m (p1 + p2), k = m p1 p2. Direct and cross terms are the half-sum and
    half-difference of the two modal values.

    Args:
        mass: m (kg), > 0.
        stiff_mode_poles: pole pair of the [1, 1] mode (rad/s).
        soft_mode_poles: pole pair of the [1, -1] mode (rad/s).

    Returns:
        The coefficients; their direct terms are positive for the paper's poles.
    """
    require_range("mass", mass, 0.0, np.inf, low_open=True, high_open=True)
    (a1, a2), (b1, b2) = stiff_mode_poles, soft_mode_poles
    c_a, k_a = -mass * (a1 + a2), mass * a1 * a2
    c_b, k_b = -mass * (b1 + b2), mass * b1 * b2
    k_direct, k_cross = (k_a + k_b) / 2.0, (k_a - k_b) / 2.0
    c_direct, c_cross = (c_a + c_b) / 2.0, (c_a - c_b) / 2.0
    return FilmCoefficients(K_xx=k_direct, K_xy=k_cross, K_yx=k_cross, K_yy=k_direct,
                            C_xx=c_direct, C_xy=c_cross, C_yx=c_cross, C_yy=c_direct)


PAPER_FILM = film_coefficients_from_poles(
    MASS, stiff_mode_poles=PAPER_OPEN_LOOP_POLES[:2], soft_mode_poles=PAPER_OPEN_LOOP_POLES[2:])
"""Film coefficients reproducing the paper's open-loop poles (the default)."""


@dataclass(frozen=True)
class BearingParameters:
    """The bearing's physical parameters, SI (defaults: Table 1 + ``PAPER_FILM``)."""

    mass: float = MASS
    effective_area: float = EFFECTIVE_AREA
    pressure_ratio: float = PRESSURE_RATIO
    supply_pressure: float = SUPPLY_PRESSURE
    film: FilmCoefficients = field(default=PAPER_FILM)

    def __post_init__(self) -> None:
        require_range("mass", self.mass, 0.0, np.inf, low_open=True, high_open=True)
        require_range("effective_area", self.effective_area, 0.0, np.inf, low_open=True, high_open=True)
        require_range("pressure_ratio", self.pressure_ratio, 0.0, 1.0, low_open=True)
        require_range("supply_pressure", self.supply_pressure, 0.0, np.inf, low_open=True, high_open=True)

    @property
    def force_per_pressure(self) -> float:
        """beta * A_e: recess force per restrictor-input pressure (N/Pa)."""
        return self.pressure_ratio * self.effective_area


@dataclass(frozen=True)
class BearingModel:
    """Continuous-time state space of Eq. 5-7: dx/dt = A x + B u + E w, y = C x.

    Here w = [W_x, W_y] = W [cos(theta), sin(theta)] (N), so E w is the paper's F_d.
    Shapes: A (4, 4), B (4, 4), E (4, 2), C (2, 4).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    E: NDArray[np.float64]
    C: NDArray[np.float64]

    @property
    def open_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of A (rad/s), sorted by real part."""
        return np.sort_complex(np.linalg.eigvals(self.A).astype(complex))


def bearing_model(params: BearingParameters = BearingParameters()) -> BearingModel:
    """Build A, B, E, C of Eq. 5-7 from the bearing parameters."""
    m = params.mass
    K, C_film = params.film.stiffness, params.film.damping
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[2, 3] = 1.0
    A[1, [0, 2]] = -K[0] / m
    A[1, [1, 3]] = -C_film[0] / m
    A[3, [0, 2]] = -K[1] / m
    A[3, [1, 3]] = -C_film[1] / m
    b = params.force_per_pressure / m
    B = np.zeros((4, 4))
    B[1, 0], B[1, 2] = -b, b   # recess 1 pushes towards -x, recess 3 towards +x
    B[3, 1], B[3, 3] = -b, b   # recess 2 pushes towards -y, recess 4 towards +y
    E = np.zeros((4, 2))
    E[1, 0] = E[3, 1] = -1.0 / m
    C_out = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return BearingModel(A=A, B=B, E=E, C=C_out)


def load_xy(magnitude: float, angle: float) -> tuple[float, float]:
    """w = W [cos(theta), sin(theta)] (N) from magnitude W (N) and angle theta (rad), as two floats."""
    return magnitude * math.cos(angle), magnitude * math.sin(angle)


def load_components(magnitude: float, angle: float) -> NDArray[np.float64]:
    """``load_xy`` as an array."""
    return np.array(load_xy(magnitude, angle))


def check_state_shape(x: NDArray[np.float64]) -> None:
    """Raise ParameterError unless ``x`` is a finite 4-vector."""
    if np.shape(x) != (4,) or not np.all(np.isfinite(x)):
        raise ParameterError("x", x, "a finite 4-vector [delta_x, v_x, delta_y, v_y]")
