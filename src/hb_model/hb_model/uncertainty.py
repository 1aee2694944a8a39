"""The uncertainty set a design must hold: the plants hbrig cannot tell from the paper's rig.

Written down once, in ``hb_model.uncertainty`` (``hb_analysis.robustness`` checks every design against it):

- **Film.** Table 1 gives the film only through its open-loop poles. The derivation in
  ``bearing.film_coefficients_from_poles`` gives each principal axis of a reciprocal film
  one pole pair (stiff: -3443.5, -144.7 rad/s; soft: -2.1, +0.3 rad/s) and then assumes
  four identical recesses, which fixes the axes at 45 degrees. Without that assumption
  every orientation of the principal axes reproduces the same four poles: the family
  is K = R(phi) diag(k_stiff, k_soft) R(phi)', C likewise, phi in [0, 180) degrees
  (``film``). On top of it, each principal stiffness and damping may be x0.7..x1.3
  (the poles then move: the film is not known better than that).
- **Valves.** Each of the four valves on its own: DC gain x0.7..x1.3, each of its two
  poles x0.5..x1.5 (``hb_model.valve.perturbed_valve``), calibrated at the operating
  point (the safe voltage still holds the bias pressure, see ``hb_plant.simulator``).
- **Delay.** 0, 1 or 2 samples from the sample a command answers to the first one it
  acts on (1 is the rig's).
- **Supply pressure** x0.9..x1.1 (the recess pressures' physical range [0, P_s]).

``sample`` draws members uniformly (seeded); ``film_grid`` walks the film family.
A member becomes the sim plant's parameters with ``plant_parameters``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hb_model.bearing import MASS, PAPER_FILM, PAPER_OPEN_LOOP_POLES, SUPPLY_PRESSURE, FilmCoefficients
from hb_model.errors import ParameterError

N_VALVES = 4
NOMINAL_FILM_ANGLE = np.pi / 4
"""phi of the derived film (rad): its stiff axis is the [1, 1] diagonal."""
STIFF_MODE = (MASS * PAPER_OPEN_LOOP_POLES[0] * PAPER_OPEN_LOOP_POLES[1],
              -MASS * (PAPER_OPEN_LOOP_POLES[0] + PAPER_OPEN_LOOP_POLES[1]))
"""(k (N/m), c (N s/m)) of the stiff principal axis."""
SOFT_MODE = (MASS * PAPER_OPEN_LOOP_POLES[2] * PAPER_OPEN_LOOP_POLES[3],
             -MASS * (PAPER_OPEN_LOOP_POLES[2] + PAPER_OPEN_LOOP_POLES[3]))
"""(k (N/m), c (N s/m)) of the soft principal axis (negative stiffness: the +0.3 rad/s pole)."""


@dataclass(frozen=True)
class UncertaintyBounds:
    """The ranges of the set (factors on the nominal value unless stated)."""

    film_scale: tuple[float, float] = (0.7, 1.3)
    """each principal stiffness and damping"""
    valve_gain_scale: tuple[float, float] = (0.7, 1.3)
    valve_pole_scale: tuple[float, float] = (0.5, 1.5)
    delay: tuple[int, int] = (0, 2)
    """samples, inclusive"""
    supply_scale: tuple[float, float] = (0.9, 1.1)


BOUNDS = UncertaintyBounds()


@dataclass(frozen=True)
class PlantVariation:
    """One member of the set.

    Attributes:
        film_angle: phi (rad), direction of the stiff principal axis from +x.
        stiffness_scale: factors on (k_stiff, k_soft).
        damping_scale: factors on (c_stiff, c_soft).
        valve_gain_scale: DC gain factor of valve 1..4, shape (4,).
        valve_pole_scale: factors on each valve's poles (fast, slow), shape (4, 2).
        delay: command delay (samples).
        supply_scale: factor on the supply pressure.
    """

    film_angle: float = NOMINAL_FILM_ANGLE
    stiffness_scale: tuple[float, float] = (1.0, 1.0)
    damping_scale: tuple[float, float] = (1.0, 1.0)
    valve_gain_scale: tuple[float, ...] = (1.0,) * N_VALVES
    valve_pole_scale: tuple[tuple[float, float], ...] = ((1.0, 1.0),) * N_VALVES
    delay: int = 1
    supply_scale: float = 1.0

    def film(self) -> FilmCoefficients:
        """The film coefficients of this member."""
        return film(self.film_angle, self.stiffness_scale, self.damping_scale)

    def describe(self) -> str:
        """One line for reports."""
        return (f"film axes {np.degrees(self.film_angle):.1f} deg, k x{self.stiffness_scale[0]:.2f}/"
                f"{self.stiffness_scale[1]:.2f}, c x{self.damping_scale[0]:.2f}/{self.damping_scale[1]:.2f}, "
                f"valve gains x[{', '.join(f'{g:.2f}' for g in self.valve_gain_scale)}], valve poles x["
                + ", ".join(f"{a:.2f}/{b:.2f}" for a, b in self.valve_pole_scale)
                + f"], delay {self.delay}, supply x{self.supply_scale:.2f}")


NOMINAL = PlantVariation()
"""The model itself, with the rig's one sample of delay."""


def film(angle: float, stiffness_scale: tuple[float, float] = (1.0, 1.0),
         damping_scale: tuple[float, float] = (1.0, 1.0)) -> FilmCoefficients:
    """K = R diag(k_stiff, k_soft) R', C = R diag(c_stiff, c_soft) R', R the rotation by ``angle`` (rad).

    At ``NOMINAL_FILM_ANGLE`` and unit scales this is ``bearing.PAPER_FILM``; every angle
    has the paper's four open-loop poles.
    """
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    K = R @ np.diag([STIFF_MODE[0] * stiffness_scale[0], SOFT_MODE[0] * stiffness_scale[1]]) @ R.T
    C = R @ np.diag([STIFF_MODE[1] * damping_scale[0], SOFT_MODE[1] * damping_scale[1]]) @ R.T
    return FilmCoefficients(K_xx=K[0, 0], K_xy=K[0, 1], K_yx=K[1, 0], K_yy=K[1, 1],
                            C_xx=C[0, 0], C_xy=C[0, 1], C_yx=C[1, 0], C_yy=C[1, 1])


def isotropic_soft_film() -> FilmCoefficients:
    """The soft principal axis in every direction: K = k_soft I, C = c_soft I.

    Not a member of the set but its softest envelope: a gain designed on it acts the same in
    every direction, so it cannot depend on where the film's principal axes lie; the stiff
    axis of any member is only stiffer and better damped than this design film.
    """
    (k, c) = SOFT_MODE
    return FilmCoefficients(K_xx=k, K_xy=0.0, K_yx=0.0, K_yy=k, C_xx=c, C_xy=0.0, C_yx=0.0, C_yy=c)


DESIGN_FILMS = ("paper", "isotropic_soft")
"""Films a controller may be designed on: the derived film at 45 degrees, or ``isotropic_soft_film``."""


def design_film(name: str) -> FilmCoefficients:
    """The film ``name`` (one of DESIGN_FILMS).

    Raises:
        ParameterError: unknown name.
    """
    if name == "paper":
        return PAPER_FILM
    if name == "isotropic_soft":
        return isotropic_soft_film()
    raise ParameterError("design_film", name, f"one of {list(DESIGN_FILMS)}")


def sample(count: int, seed: int, bounds: UncertaintyBounds = BOUNDS) -> list[PlantVariation]:
    """``count`` members drawn uniformly from the set (angle uniform in [0, pi), delay uniform), seeded."""
    rng = np.random.default_rng(seed)

    def u(lo_hi: tuple[float, float], *shape: int) -> NDArray[np.float64]:
        return rng.uniform(lo_hi[0], lo_hi[1], size=shape)
    out = []
    for _ in range(count):
        out.append(PlantVariation(
            film_angle=float(rng.uniform(0.0, np.pi)),
            stiffness_scale=tuple(u(bounds.film_scale, 2)), damping_scale=tuple(u(bounds.film_scale, 2)),
            valve_gain_scale=tuple(u(bounds.valve_gain_scale, N_VALVES)),
            valve_pole_scale=tuple(tuple(r) for r in u(bounds.valve_pole_scale, N_VALVES, 2)),
            delay=int(rng.integers(bounds.delay[0], bounds.delay[1] + 1)),
            supply_scale=float(u(bounds.supply_scale, 1)[0])))
    return out


def film_grid(angles: int = 36, bounds: UncertaintyBounds = BOUNDS) -> list[PlantVariation]:
    """The film family on a grid: ``angles`` orientations in [0, 180) degrees x the corners of the
    stiffness and damping factors (both axes together) x every delay; valves and supply nominal."""
    out = []
    for phi in np.arange(angles) * np.pi / angles:
        for k in bounds.film_scale:
            for c in bounds.film_scale:
                for d in range(bounds.delay[0], bounds.delay[1] + 1):
                    out.append(PlantVariation(film_angle=float(phi), stiffness_scale=(k, k), damping_scale=(c, c),
                                              delay=d))
    return out


def with_delay(members: list[PlantVariation], delay: int) -> list[PlantVariation]:
    """The same members with the delay set to ``delay``."""
    return [replace(m, delay=delay) for m in members]


def plant_parameters(member: PlantVariation, supply_pressure: float = SUPPLY_PRESSURE) -> dict[str, Any]:
    """The sim plant's parameters (``hb_plant.config``) that make it this member (lockstep)."""
    f = member.film()
    return {"film_stiffness": [float(f.K_xx), float(f.K_xy), float(f.K_yx), float(f.K_yy)],
            "film_damping": [float(f.C_xx), float(f.C_xy), float(f.C_yx), float(f.C_yy)],
            "valve_gain_scale": [float(g) for g in member.valve_gain_scale],
            "valve_pole_scale": [float(s) for pair in member.valve_pole_scale for s in pair],
            "command_delay": int(member.delay),
            "supply_pressure": float(supply_pressure * member.supply_scale)}


__all__ = ["BOUNDS", "DESIGN_FILMS", "NOMINAL", "PlantVariation", "UncertaintyBounds", "design_film", "film",
           "film_grid", "isotropic_soft_film", "plant_parameters", "sample", "with_delay"]
