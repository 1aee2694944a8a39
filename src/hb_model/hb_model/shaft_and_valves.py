"""The shaft (Eq. 1-8) fed by four valves (Eq. 12) as one continuous-time linear system (no ROS import).

States xi = [x (4), each valve's states in turn]; inputs the valve voltages v (4), the load w = W [cos, sin]
(2) and pressures added at the recesses (4: a valve's clipped-off excess or its offset). The simulated rig
steps it (``hb_plant.simulator``) and the output-error film fit fits it (``hb_sysid.film_output_error``): one
home, so the fit's model is the plant's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import block_diag

from hb_model.bearing import N_RECESSES, BearingParameters, bearing_model
from hb_model.errors import ParameterError
from hb_model.valve import ValveModel

__all__ = ["ShaftAndValves", "shaft_and_valves"]


@dataclass(frozen=True)
class ShaftAndValves:
    """d xi/dt = A xi + B_v v + B_w w + B_e p_added; the recess pressures (linear, unclipped) C_v xi[4:]."""

    A: NDArray[np.float64]
    B_v: NDArray[np.float64]
    B_w: NDArray[np.float64]
    B_e: NDArray[np.float64]
    C_v: NDArray[np.float64]
    """valve states -> recess pressures (Pa)"""

    @property
    def valve_states(self) -> int:
        """states of each valve"""
        return int(self.C_v.shape[1]) // N_RECESSES


def shaft_and_valves(bearing: BearingParameters, valves: Sequence[ValveModel]) -> ShaftAndValves:
    """The system of ``bearing`` with one valve per recess.

    Raises:
        ParameterError: not four valves, or valves of different orders.
    """
    if len(valves) != N_RECESSES or len({len(v.denominator) for v in valves}) != 1:
        raise ParameterError("valves", len(valves), f"{N_RECESSES} valve models of the same order")
    model = bearing_model(bearing)
    vss = [v.state_space() for v in valves]
    Av, Bv, Cv = (block_diag(*[np.asarray(getattr(v, m), float) for v in vss]) for m in ("A", "B", "C"))
    nv = Av.shape[0]
    A = np.zeros((4 + nv, 4 + nv))
    A[:4, :4], A[:4, 4:], A[4:, 4:] = model.A, model.B @ Cv, Av
    return ShaftAndValves(A=A, B_v=np.vstack([np.zeros((4, N_RECESSES)), Bv]),
                          B_w=np.vstack([model.E, np.zeros((nv, 2))]),
                          B_e=np.vstack([model.B, np.zeros((nv, N_RECESSES))]), C_v=Cv)
