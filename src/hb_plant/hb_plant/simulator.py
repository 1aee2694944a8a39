"""The simulated rig: bearing (Eq. 1-8) fed by four valves (Eq. 12), stepped exactly.

The bearing and the four valves form one linear system with 12 states
xi = [x (4), valve states (4 x n_v)] driven by the valve voltages v (4) and the load
w = W [cos, sin] (2). Its zero-order-hold discretisation is exact for voltages and
load held over each period. The recess pressures are physically limited to
[0, P_s]; when a valve's linear output leaves that range, the clipped-off excess is
fed back to the bearing as a held pressure input for that period.

The four valves may differ from each other and from the model the valve driver inverts
(the uncertainty study, ``hb_model.uncertainty``). Each real valve is calibrated at the
operating point: the safe voltage (the one the nominal model gives for the bias
pressure) holds the bias pressure on every recess, so a valve's gain and poles change
how it answers a voltage change, not where it rests (an output offset
P_0 - G_i(0) v_bias per valve; zero for the nominal valve).

Voltages pass through a ``CommandDelay`` of ``command_delay`` samples before they act:
the voltage given to ``step`` at t_k answers the sample of t_k and acts over
[t_{k+d}, t_{k+d+1}).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from hb_model.bearing import N_RECESSES, BearingParameters, load_components
from hb_model.errors import ParameterError, require_range
from hb_model.load_profiles import LoadProfile, NoLoad
from hb_model.sampling import zoh
from hb_model.shaft_and_valves import shaft_and_valves
from hb_model.valve import ValveModel, safe_point_offsets, steady_state

from hb_plant.command_delay import CommandDelay



@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of white Gaussian sensor noise (0 = noiseless)."""

    displacement: float = 0.0
    """m"""
    velocity: float = 0.0
    """m/s"""
    pressure: float = 0.0
    """Pa"""
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("displacement", "velocity", "pressure"):
            require_range(f"noise_{name}_std", getattr(self, name), 0.0, np.inf, high_open=True)


@dataclass(frozen=True)
class Measurement:
    """What the sensors report at t_k."""

    time: float
    """t_k (s)"""
    state: NDArray[np.float64]
    """x = [delta_x, v_x, delta_y, v_y] (m, m/s)"""
    pressure: NDArray[np.float64]
    """P_s1..P_s4 (Pa)"""
    load: tuple[float, float]
    """(W (N), theta (rad))"""


class BearingSimulator:
    """Steps the rig by one control period per call of ``step``.

    Args:
        period: T, control period (s).
        bias_pressure: operating-point pressure of every recess (Pa); the valves start
            settled at the voltage that holds it and the shaft at rest at the centre.
        bearing: bearing parameters (Table 1 by default).
        valve: the valve model (Eq. 12 by default); its bias voltage is the rig's safe voltage.
        load: load profile.
        noise: sensor noise.
        initial_displacement: [delta_x, delta_y] at t = 0 (m).
        valves: the four real valves, recess 1..4, all of the same order (default: ``valve``).
        command_delay: d, samples from the sample a voltage answers to the first step it acts on.
    """

    def __init__(self, period: float, bias_pressure: float, *,
                 bearing: BearingParameters = BearingParameters(),
                 valve: ValveModel = ValveModel(),
                 load: LoadProfile = NoLoad(),
                 noise: SensorNoise = SensorNoise(),
                 initial_displacement: tuple[float, float] = (0.0, 0.0),
                 valves: Sequence[ValveModel] | None = None,
                 command_delay: int = 0) -> None:
        require_range("bias_pressure", bias_pressure, 0.0, bearing.supply_pressure)
        self.period = require_range("control_period", period, 0.0, np.inf, low_open=True, high_open=True)
        self.supply_pressure = bearing.supply_pressure
        self._load = load
        self._noise = noise
        self._rng = np.random.default_rng(noise.seed)

        real = list(valves) if valves is not None else [valve] * N_RECESSES
        system = shaft_and_valves(bearing, real)
        self._Phi, Gamma = zoh(system.A, np.hstack([system.B_v, system.B_w, system.B_e]), self.period)
        self._Gamma_v, self._Gamma_w, self._Gamma_e = np.split(Gamma, [N_RECESSES, N_RECESSES + 2], axis=1)
        self._C_pressure = system.C_v  # valve states -> linear (unclipped) pressures, Pa
        vss = [v.state_space() for v in real]

        self._xi = np.zeros(system.A.shape[0])
        self._xi[[0, 2]] = initial_displacement
        self.bias_voltage = valve.voltage_for_pressure(bias_pressure)
        """Voltage that holds the bias pressure (V)."""
        self._xi[4:] = np.concatenate([steady_state(v, self.bias_voltage) for v in vss])
        self._pressure_offset = safe_point_offsets(real, valve, bias_pressure)
        self._n_valve_states = system.valve_states
        self._delay = CommandDelay(command_delay, np.full(N_RECESSES, self.bias_voltage))
        self.step_index = 0

    @property
    def time(self) -> float:
        """t_k = k T (s)."""
        return self.step_index * self.period

    @property
    def state(self) -> NDArray[np.float64]:
        """True bearing state x (m, m/s), a copy."""
        return self._xi[:4].copy()

    @property
    def command_delay(self) -> int:
        """d (samples)."""
        return self._delay.delay

    def matrices(self) -> tuple[NDArray[np.float64], ...]:
        """(Phi, Gamma_v, Gamma_w, Gamma_e, C_pressure, pressure_offset) of the exact step (shapes in the class doc).

        xi_{k+1} = Phi xi_k + Gamma_v v + Gamma_w w + Gamma_e (excess + offset);
        linear pressures C_pressure xi[4:] + offset (Pa). For batch simulation of many plants.
        """
        return (self._Phi, self._Gamma_v, self._Gamma_w, self._Gamma_e, self._C_pressure,
                self._pressure_offset.copy())

    def _linear_pressure(self) -> NDArray[np.float64]:
        return self._C_pressure @ self._xi[4:] + self._pressure_offset

    @property
    def pressure(self) -> NDArray[np.float64]:
        """True recess pressures, clipped to [0, P_s] (Pa)."""
        return self._linear_pressure().clip(0.0, self.supply_pressure)

    def measure(self) -> Measurement:
        """The sensors' reading at t_k (noise added when configured)."""
        x, p = self.state, self.pressure
        if self._noise.displacement or self._noise.velocity or self._noise.pressure:
            std = np.array([self._noise.displacement, self._noise.velocity] * 2)
            x = x + std * self._rng.standard_normal(4)
            p = p + self._noise.pressure * self._rng.standard_normal(N_RECESSES)
        return Measurement(time=self.time, state=x, pressure=p, load=self._load.at(self.time))

    def step(self, voltage: NDArray[np.float64]) -> None:
        """Hold ``voltage`` (V, 4 valves) over [t_k, t_k+1) and advance to k+1.

        Raises:
            ParameterError: voltage not a finite 4-vector (the state is left unchanged).
        """
        v = np.asarray(voltage, dtype=float)
        if v.shape != (N_RECESSES,) or not np.isfinite(v).all():
            raise ParameterError("voltage", voltage, "a finite 4-vector (V)")
        W, theta = self._load.at(self.time)
        p_lin = self._linear_pressure()
        excess = p_lin.clip(0.0, self.supply_pressure) - p_lin
        self._xi = (self._Phi @ self._xi + self._Gamma_v @ self._delay.push(v)
                    + self._Gamma_w @ load_components(W, theta) + self._Gamma_e @ (excess + self._pressure_offset))
        self.step_index += 1
