"""Stage 6 of commissioning alone, repeated: what the switch of design costs the running loop.

    python bench/commissioning_switch.py [--runs 5] [--angle 80]    (after `source scripts/env.sh`)

Each round runs the stage twice on the emulated target (free-running, the rig's noise): once as shipped
(the controller designs in its worker process, ``hb_controller.design_worker``) and once as the previous
version did (the baseline, ``redesign_in_worker: false``: in the composed process, the interpreter handed to
the loop's thread every 0.1 ms), alternating. The switch is to the running design's own
``tolerated_delay`` (what stage 6 does when the default is kept: one redesign, the same gains). Prints per
run the samples the loop skipped at the switch's sample and the most in a row while switching, the change
of the valve voltages there and the largest while holding, then the means and their ratio, and the load
average before and after.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml
from hb_bringup.config_files import hardware_files
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_core.param_files import node_parameters
from hb_experiments.commission_loop import switch_stage
from hb_model.uncertainty import film

NOISE = {"noise_displacement_std": 5e-9, "noise_pressure_std": 2000.0}


def one_run(out: Path, angle: float, in_worker: bool) -> dict[str, float]:
    files = hardware_files(out)
    f = film(np.radians(angle), (0.8, 1.2), (0.8, 1.2))
    target = {**NOISE, "film_stiffness": [float(v) for v in (f.K_xx, f.K_xy, f.K_yx, f.K_yy)],
              "film_damping": [float(v) for v in (f.C_xx, f.C_xy, f.C_yx, f.C_yy)]}
    rig = out / "rig.yaml"
    rig.write_text(yaml.safe_dump({"rig_emulator": {"ros__parameters": target}}))
    controller = {"tolerated_delay": node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS)["tolerated_delay"]}
    where = out / "redesign.yaml"
    where.write_text(yaml.safe_dump({"sfc_controller": {"ros__parameters": {"redesign_in_worker": in_worker}}}))
    outcome = switch_stage(out / "run", [*files, rig, where], controller, target_parameters=target)
    f = outcome.figures
    if "samples_skipped_at_switch" not in f:
        raise SystemExit(f"the stage did not run: {outcome.reason}")
    return {"passed": float(outcome.verdict == "passed"), "skipped": f["samples_skipped_at_switch"].value,
            "while": f["most_samples_skipped_while_switching"].value,
            "answered": f["request_answered_after"].value,
            "step": f["voltage_step_at_switch"].value, "holding": f["largest_step_holding"].value}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--angle", type=float, default=80.0)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    results: dict[str, list[dict[str, float]]] = {"shipped": [], "baseline": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for name, in_worker in (("shipped", True), ("baseline", False)):
                r = one_run(Path(tmp) / f"{name}{k}", args.angle, in_worker)
                results[name].append(r)
                print(f"{name:8s} run {k}: skipped {r['skipped']:.0f} samples at the switch, at most {r['while']:.0f} "
                      f"in a row while switching ({r['answered'] * 1e3:.0f} ms from request to answer), "
                      f"step {r['step']:.4f} V "
                      f"(largest holding {r['holding']:.4f} V), {'passed' if r['passed'] else 'FAILED'}", flush=True)
    mean = {n: {key: float(np.mean([r[key] for r in rs])) for key in ("skipped", "while", "answered", "step")}
            for n, rs in results.items()}
    for n, m in mean.items():
        print(f"{n:8s} mean: skipped {m['skipped']:.2f} samples at the switch, {m['while']:.2f} at most while "
              f"switching, {m['answered'] * 1e3:.0f} ms from request to answer, step {m['step']:.4f} V")
    s, b = mean["shipped"], mean["baseline"]
    print(f"ratio shipped/baseline: skipped {s['skipped'] / max(b['skipped'], 1e-9):.2f}, "
          f"while switching {s['while'] / max(b['while'], 1e-9):.2f}, "
          f"step {s['step'] / b['step']:.2f}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
