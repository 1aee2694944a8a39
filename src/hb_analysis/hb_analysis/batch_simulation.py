"""Many plants, one controller: the rig loop vectorised over a batch of plants (no ROS import).

The uncertainty study (``robustness``) runs the same controller and valve driver against
a thousand members of the uncertainty set. Stepping them one by one through the node
cores is far slower (docs/benchmarks.md, "Batch simulation"); here all plants advance
together, one numpy operation per stage and step. The loop is the one ``reference.run_in_process`` runs
(plant with its command delay and pressure limits, control law with its integrators,
anti-windup, estimator and allocation, inverse valve with its voltage clamp); a test
holds the two equal for the nominal plant. Everything is in deviations from the
operating point (shaft centred, every recess at P_0, every valve at its safe voltage),
so with ``linear=True`` (no limits) each stage is linear and ``closed_loop_matrices`` /
``loop_at_plant_input`` read the exact linear loop off it.

Shapes: N plants, n plant states (12: bearing + four second-order valves), D the
largest delay of the batch, n_c the controller's model states, n_h the inverse valves'
filter order (each valve's filter its own, from the driver's model of that valve).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np
from hb_controller.allocation import ALLOCATION_MATRIX
from hb_controller.control_law import StateFeedbackController
from hb_model.uncertainty import PlantVariation, plant_parameters
from hb_plant.config import simulator_from_parameters
from hb_valve_driver.inverse_valve import InverseValveBank
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlantBatch:
    """N plants' exact steps (from ``BearingSimulator.matrices``), their delays and supply pressures.

    Shapes: Phi (N, n, n); Gamma_v (N, n, 4) per V; Gamma_w (N, n, 2) per N; Gamma_e (N, n, 4)
    per Pa; C_p (N, 4, n - 4) valve states to recess pressures (Pa); delay (N,) samples;
    supply (N,) Pa; bias_pressure P_0 (Pa).
    """

    Phi: Array
    Gamma_v: Array
    Gamma_w: Array
    Gamma_e: Array
    C_p: Array
    delay: NDArray[np.int64]
    supply: Array
    bias_pressure: float

    @property
    def size(self) -> int:
        return self.Phi.shape[0]

    @property
    def max_delay(self) -> int:
        return int(self.delay.max(initial=0))

    @classmethod
    def from_members(cls, members: Sequence[PlantVariation], plant: Mapping[str, Any]) -> PlantBatch:
        """The plants of ``members``, on top of the sim plant parameters ``plant`` (its supply pressure nominal)."""
        return cls.from_parameters([plant_parameters(m, plant["supply_pressure"]) for m in members], plant)

    @classmethod
    def from_parameters(cls, members: Sequence[Mapping[str, Any]], plant: Mapping[str, Any]) -> PlantBatch:
        """The plants whose sim plant parameters are ``plant`` with each of ``members`` on top (lockstep, so
        ``command_delay`` is each plant's delay; e.g. film_stiffness, film_damping, valve_gain_scale,
        valve_pole_scale, command_delay, supply_pressure (Pa)).

        Raises:
            ParameterError: a member the plant model refuses.
        """
        mats, delays, supplies = [], [], []
        for m in members:
            p = {**plant, **m, "timing_mode": "lockstep", "load_profile": "none"}
            sim = simulator_from_parameters(p)
            mats.append(sim.matrices()[:5])
            delays.append(sim.command_delay)
            supplies.append(float(p["supply_pressure"]))
        Phi, Gv, Gw, Ge, Cp = (np.stack(x) for x in zip(*mats, strict=True))
        return cls(Phi=Phi, Gamma_v=Gv, Gamma_w=Gw, Gamma_e=Ge, C_p=Cp, delay=np.array(delays, dtype=np.int64),
                   supply=np.array(supplies), bias_pressure=float(plant["bias_pressure"]))


@dataclass(frozen=True)
class LoopCores:
    """The controller and valve driver shared by every plant (taken from the node cores)."""

    law: StateFeedbackController
    bank: InverseValveBank

    @property
    def safe_voltage(self) -> Array:
        """(4,) V: the voltage of each valve at the operating point (the bank's steady state at the bias)."""
        return self.bank.voltage_for_pressure(self.law.bias_pressure)


@dataclass
class BatchState:
    """Deviation state of the batch: plant xi (N, n), voltages on their way (N, D, 4; newest first),
    controller prior (N, n_c), integrals (N, 2), inverse-valve filters (N, 4, n_h)."""

    xi: Array
    on_way: Array
    x_prior: Array
    z: Array
    filt: Array

    def flat(self) -> Array:
        n = self.xi.shape[0]
        return np.hstack([a.reshape(n, -1) for a in (self.xi, self.on_way, self.x_prior, self.z, self.filt)])

    @classmethod
    def unflat(cls, s: Array, like: BatchState) -> BatchState:
        parts, i = [], 0
        for a in (like.xi, like.on_way, like.x_prior, like.z, like.filt):
            size = int(np.prod(a.shape[1:]))
            parts.append(s[:, i:i + size].reshape((s.shape[0],) + a.shape[1:]))
            i += size
        return cls(*parts)


@dataclass
class BatchRecord:
    """What the study needs of each run: measured displacements (N, K + 1, 2) (m), and per plant
    whether the pressure command saturated, the voltages clamped, the recess pressures hit [0, P_s]."""

    time: Array
    displacement: Array
    pressure_command: Array
    """(N, K + 1, 4) Pa, absolute"""
    voltage: Array
    """(N, K + 1, 4) V, absolute"""
    command_saturated: NDArray[np.bool_]
    voltage_clamped: NDArray[np.bool_]
    pressure_limited: NDArray[np.bool_]


class BatchLoop:
    """The rig loop over a batch of plants.

    Args:
        plants: the plants.
        cores: controller and valve driver (their present gains; their running state is not used).
    """

    def __init__(self, plants: PlantBatch, cores: LoopCores) -> None:
        self.plants, self.cores = plants, cores
        g = cores.law.gains
        self.K_x, self.K_z, self.K_w = g.K_x, g.K_z, g.K_w
        self.model = g.model
        self.M = cores.law.estimator.gain
        self.T = g.period
        P0, Ps = cores.law.bias_pressure, cores.law.supply_pressure
        self.command_range = (-P0, Ps - P0)
        v0 = cores.safe_voltage
        self.voltage_range = (cores.bank.voltage_limits[0] - v0, cores.bank.voltage_limits[1] - v0)
        self.n_h = cores.bank.filter_matrices[0].shape[1]
        self.H_T = cores.bank.step_matrix.T.copy()
        """the driver's four filters, each valve's own (``InverseValveBank.step_matrix``), transposed:
        [v_raw, X_next] = [X, p] @ H_T for row vectors X (4 n_h) and p (4)"""
        self.feedforward = cores.law.load_feedforward
        self.predicts = cores.law.estimator.predicts

    def initial(self, count: int | None = None) -> BatchState:
        n = count or self.plants.size
        return BatchState(xi=np.zeros((n, self.plants.Phi.shape[1])),
                          on_way=np.zeros((n, max(self.plants.max_delay, 1), 4)),
                          x_prior=np.zeros((n, self.model.n)), z=np.zeros((n, 2)),
                          filt=np.zeros((n, 4, self.n_h)))

    # -- the stages ------------------------------------------------------------------
    def control(self, s: BatchState, w: Array, linear: bool) -> tuple[Array, Array, NDArray[np.bool_],
                                                                      NDArray[np.bool_]]:
        """Controller and valve driver on the sample of ``s``: (voltage deviations (N, 4),
        pressure command deviations (N, 4), saturated (N,), clamped (N,)); updates the controller state."""
        x = s.xi[:, :4]
        if self.M is not None:              # Kalman filter on the displacements
            x_hat = s.x_prior + (x[:, [0, 2]] - s.x_prior @ self.model.C.T) @ self.M.T
        else:
            x_hat = s.x_prior.copy()
            x_hat[:, :4] = x
        ww = w if self.feedforward else np.zeros_like(w)
        dp = -x_hat @ self.K_x.T - s.z @ self.K_z.T + ww @ self.K_w.T
        p_raw = dp @ ALLOCATION_MATRIX.T
        p = p_raw if linear else np.clip(p_raw, *self.command_range)
        saturated = np.any(p != p_raw, axis=1)
        integrate = ~saturated
        s.z = np.where(integrate[:, None], s.z + self.T * x[:, [0, 2]], s.z)
        dp_applied = np.stack([p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]], axis=1)
        if self.predicts:
            m = self.model
            s.x_prior = x_hat @ m.Phi.T + dp_applied @ m.Gamma_u.T + ww @ m.Gamma_w.T
        out = np.hstack([s.filt.reshape(p.shape[0], -1), p]) @ self.H_T
        v_raw = out[:, :4]
        s.filt = out[:, 4:].reshape(s.filt.shape)
        v = v_raw if linear else np.clip(v_raw, *self.voltage_range)
        return v, p, saturated, np.any(v != v_raw, axis=1)

    def plant_step(self, s: BatchState, v: Array, w: Array, linear: bool) -> NDArray[np.bool_]:
        """Advance every plant one period with the voltage deviations ``v`` (N, 4) just computed (one row per
        plant of the batch); returns which plants' recess pressures were at a limit."""
        pl = self.plants
        n = v.shape[0]
        d = pl.delay
        applied = np.where((d == 0)[:, None], v, s.on_way[np.arange(n), np.maximum(d - 1, 0)])
        s.on_way = np.concatenate([v[:, None, :], s.on_way[:, :-1]], axis=1)
        p_lin = np.einsum("nij,nj->ni", pl.C_p, s.xi[:, 4:])
        if linear:
            excess = np.zeros_like(p_lin)
        else:
            excess = np.clip(p_lin, -pl.bias_pressure, (pl.supply - pl.bias_pressure)[:, None]) - p_lin
        s.xi = (np.einsum("nij,nj->ni", pl.Phi, s.xi) + np.einsum("nij,nj->ni", pl.Gamma_v, applied)
                + np.einsum("nij,nj->ni", pl.Gamma_w, np.broadcast_to(w, (n, 2)))
                + np.einsum("nij,nj->ni", pl.Gamma_e, excess))
        return np.any(excess != 0.0, axis=1)

    # -- runs ----------------------------------------------------------------------------
    def run(self, load: Array) -> BatchRecord:
        """Run every plant for K = len(load) - 1 steps under the load w_k (K + 1, 2) (N), from the operating point."""
        K = load.shape[0] - 1
        N = self.plants.size
        s = self.initial()
        disp = np.empty((N, K + 1, 2))
        pc, vo = np.empty((N, K + 1, 4)), np.empty((N, K + 1, 4))
        sat = np.zeros(N, bool)
        clamp = np.zeros(N, bool)
        lim = np.zeros(N, bool)
        for k in range(K + 1):
            disp[:, k] = s.xi[:, [0, 2]]
            v, p, sa, cl = self.control(s, np.broadcast_to(load[k], (N, 2)), linear=False)
            pc[:, k], vo[:, k] = p, v
            sat |= sa
            clamp |= cl
            if k < K:
                lim |= self.plant_step(s, v, load[k], linear=False)
        P0, v0 = self.cores.law.bias_pressure, self.cores.safe_voltage
        return BatchRecord(time=np.arange(K + 1) * self.T, displacement=disp, pressure_command=pc + P0,
                           voltage=vo + v0, command_saturated=sat, voltage_clamped=clamp, pressure_limited=lim)

    def _linear_map(self, s_flat: Array, u: Array | None) -> tuple[Array, Array]:
        """One linear step of the loop from flat states (N, n_s): (next flat state, controller voltage)
        with the plant fed ``u`` (N, 4) instead of the controller's voltage when given (loop broken)."""
        s = BatchState.unflat(s_flat, self.initial(s_flat.shape[0]))
        w = np.zeros((s_flat.shape[0], 2))
        v, *_ = self.control(s, w, linear=True)
        self.plant_step(s, v if u is None else u, np.zeros(2), linear=True)
        return s.flat(), v

    def closed_loop_matrices(self) -> Array:
        """(N, n_s, n_s): the exact linear closed loop of every plant (no limits), read off by probing."""
        N = self.plants.size
        n_s = self.initial(1).flat().shape[1]
        A = np.empty((N, n_s, n_s))
        for i in range(n_s):
            e = np.zeros((N, n_s))
            e[:, i] = 1.0
            A[:, :, i] = self._linear_map(e, None)[0]
        return A

    def spectral_radius(self) -> Array:
        """(N,): max |eig| of each plant's closed loop."""
        return np.max(np.abs(np.linalg.eigvals(self.closed_loop_matrices())), axis=-1)

    def loop_at_plant_input(self, plant: int = 0) -> tuple[Array, Array, Array]:
        """(A, B, C) of the loop broken at the plant input (the four voltages into the delay line) for plant
        ``plant``: u -> plant, controller, driver -> v; the closed loop is u = v, so L = -C (zI - A)^-1 B."""
        one = replace(self.plants, **{f: getattr(self.plants, f)[plant:plant + 1]
                                      for f in ("Phi", "Gamma_v", "Gamma_w", "Gamma_e", "C_p", "delay", "supply")})
        loop = BatchLoop(one, self.cores)
        n_s = loop.initial(1).flat().shape[1]
        A, B, C = np.empty((n_s, n_s)), np.empty((n_s, 4)), np.empty((4, n_s))
        for i in range(n_s):
            e = np.zeros((1, n_s))
            e[0, i] = 1.0
            nxt, v = loop._linear_map(e, np.zeros((1, 4)))
            A[:, i], C[:, i] = nxt[0], v[0]
        for j in range(4):
            u = np.zeros((1, 4))
            u[0, j] = 1.0
            B[:, j] = loop._linear_map(np.zeros((1, n_s)), u)[0][0]
        return A, B, C
