"""``ros2 run hb_controller design_tool``: inspect a controller design before running it.

    design_tool --params-file rig.yaml --set design_method=lqr --output my_controller.yaml

Reads the controller's parameters from the YAML files (as the node would get them) and
``--set`` overrides, then prints the design model's open-loop poles, its controllability
from the pressures and observability from the displacements, the gains, the closed-loop
poles (continuous and discrete) and the estimator's poles, and writes the controller's
parameter YAML (the design parameters: the node recomputes the same gain from them).
No ROS import: it runs anywhere the cores do.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from hb_core.param_files import node_parameters
from hb_core.param_spec import SHARED_PARAMETERS
from hb_model.errors import ParameterError
from numpy.typing import NDArray

from hb_controller.config import CONTROLLER_PARAMETERS, ControllerDesign, design_from_parameters
from hb_controller.design import augmented
from hb_controller.design_models import uncontrollable_modes, unobservable_modes

NODE = "sfc_controller"


def _parse_value(text: str) -> Any:
    """A --set value as YAML reads it (numbers, lists, true/false, text)."""
    return yaml.safe_load(text)


def _poles(values: Sequence[complex] | NDArray[np.complex128]) -> str:
    return ", ".join(f"{v.real:.6g}" + (f"{v.imag:+.4g}j" if abs(v.imag) > 1e-9 else "") for v in values)


def report(p: dict[str, Any], d: ControllerDesign) -> str:
    """The design report as text."""
    g, m = d.gains, d.gains.model
    T = m.period
    u = m.undelayed()
    stuck, hidden = uncontrollable_modes(*augmented(u, p["integral_action"])), unobservable_modes(u.Phi, u.C)
    np.set_printoptions(precision=5, linewidth=110)
    lines = [
        f"design: {p['design_method']} on '{m.name}' ({m.n} states), T = {T:g} s, "
        f"integral action {'on' if p['integral_action'] else 'off'}, state {p['state_source']}, "
        f"command delay {m.delay} sample(s) in the model",
        f"open-loop poles, continuous (rad/s): {_poles(np.sort_complex(np.linalg.eigvals(m.A).astype(complex)))}",
        "open-loop poles, discrete (z), delay included: "
        f"{_poles(np.sort_complex(np.linalg.eigvals(m.Phi).astype(complex)))}",
        "controllable from dp (with integrators): " + ("yes" if not stuck else f"no, modes z = {_poles(stuck)}"),
        "observable from the displacements:       " + ("yes" if not hidden else f"no, modes z = {_poles(hidden)}"),
        f"K_x (Pa per state unit, 2 x {m.n}):", str(g.K_x),
        "K_z (Pa/(m s)):", str(g.K_z),
        "K_w (Pa/N, load feedforward):", str(g.K_w),
        "paper's K (Eq. 11 form, 4 x 4, Pa per bearing-state unit):", str(g.K),
        f"closed-loop poles with the delay, continuous (rad/s): {_poles(g.closed_loop_poles_continuous)}",
        f"closed-loop poles with the delay, discrete (z):       {_poles(np.sort_complex(g.closed_loop_poles))}",
        f"largest |z|: {np.max(np.abs(g.closed_loop_poles)):.6f}",
    ]
    if d.estimator_poles is not None:
        est = np.sort_complex(d.estimator_poles)
        with np.errstate(divide="ignore", invalid="ignore"):      # z = 0 (the delay states): -inf rad/s
            continuous = np.sort_complex(np.log(est) / T)
        lines += [f"Kalman filter poles, discrete (z): {_poles(est)}",
                  f"Kalman filter poles, continuous (rad/s): {_poles(continuous)}"]
    return "\n".join(lines)


def controller_yaml(p: dict[str, Any]) -> str:
    """The controller node's own parameters (not the shared ones) as ROS 2 parameter YAML."""
    shared = {s.name for s in SHARED_PARAMETERS}
    own = {s.name: p[s.name] for s in CONTROLLER_PARAMETERS if s.name not in shared}
    return yaml.safe_dump({NODE: {"ros__parameters": own}}, sort_keys=False)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="design_tool", description=__doc__.split("\n\n")[0])
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="ROS 2 parameter YAML (repeatable; later files win); default: the node's defaults")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one controller parameter (YAML value), e.g. design_method=lqr")
    parser.add_argument("--output", type=Path, help="write the controller parameter YAML here")
    args = parser.parse_args(argv)
    overrides = {}
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            parser.error(f"--set {item!r}: expected NAME=VALUE")
        overrides[name] = _parse_value(value)
    try:
        p = node_parameters(args.params_file, NODE, CONTROLLER_PARAMETERS, **overrides)
        d = design_from_parameters(p)
    except ParameterError as err:
        print(f"design_tool: {err}", file=sys.stderr)
        return 2
    print(report(p, d))
    if args.output:
        args.output.write_text(controller_yaml(p))
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
