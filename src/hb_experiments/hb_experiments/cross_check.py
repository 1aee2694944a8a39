"""A comparison case run through the DDS graph in lockstep, checked against the core loop.

The comparison (``comparison``) runs in process; this runs one of its (design, case)
pairs through the three node processes over DDS, recorded, and returns how far the
bag is from the in-process loop on the same parameters. The plant publishes no
velocity when asked, as the real rig.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from hb_bag.bag import COMMAND, STATE, VOLTAGE, Series, read_series, unique_by_stamp
from hb_analysis.cases import CASES, DESIGNS, Case, Design
from hb_experiments.graph_run import RunFailed, run_graph
from hb_experiments.run_folder import start_run
from hb_analysis.reference import LoopRecord, run_in_process


@dataclass
class CrossCheck:
    """The DDS run's bag, the in-process record, and their largest relative difference per topic."""

    bag: Path
    series: dict[str, Series]
    reference: LoopRecord
    relative_difference: dict[str, float]

    @property
    def worst(self) -> float:
        return max(self.relative_difference.values())


def cross_check(out_dir: Path, files: Sequence[Path], design: Design, case: Case, steps: int, *,
                publish_velocity: bool = True, timeout: float = 240.0) -> CrossCheck:
    """Run ``design`` on ``case`` for ``steps`` steps over DDS and in process, and compare.

    Raises:
        RunFailed: the graph run failed.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    plant = {**case.plant, "publish_velocity": publish_velocity, "duration": steps * 1e-3}
    overrides = out_dir / "cross_check.yaml"
    overrides.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": plant},
                                         "sfc_controller": {"ros__parameters": dict(design.controller)},
                                         "valve_driver": {"ros__parameters": dict(design.valve_driver)}}))
    all_files = [*files, overrides]
    result = run_graph(out_dir / "run", all_files, steps, timeout=timeout)
    series = read_series(result.bag)
    ref = run_in_process(all_files, steps, controller=design.controller, valve_driver=design.valve_driver, **plant)
    diff = {}
    for topic, want in ((STATE, ref.state[:, [0, 2]]), (COMMAND, ref.pressure_command), (VOLTAGE, ref.voltage)):
        got = unique_by_stamp(series[topic]).values     # a step resent after a stall is recorded twice
        got = got[:, [0, 2]] if topic == STATE else got
        diff[topic] = (float(np.abs(got - want).max() / np.abs(want).max()) if got.shape == want.shape
                       else float("inf"))
    return CrossCheck(result.bag, series, ref, diff)


def main(argv: Sequence[str] | None = None) -> int:
    """``ros2 run hb_experiments dds_cross_check DESIGN:CASE``: one comparison pair over DDS vs in process."""
    import argparse

    from hb_analysis.comparison import select

    parser = argparse.ArgumentParser(prog="dds_cross_check", description=__doc__.split("\n\n")[0])
    parser.add_argument("pair", metavar="DESIGN:CASE", help="a design and a case of the comparison, "
                        "e.g. lqr_kalman:step_noisy")
    parser.add_argument("--out", type=Path, default=Path("dds_check"), help="output folder (default: dds_check)")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="parameter YAML the nodes would get (default: the nodes' defaults)")
    args = parser.parse_args(argv)
    name, _, case_name = args.pair.partition(":")
    design, case = select(DESIGNS, [name], "design")[0], select(CASES, [case_name], "case")[0]
    out = start_run("dds_cross_check", args.out.parent, out=args.out)
    try:
        check = cross_check(out, args.params_file, design, case, case.steps,
                            publish_velocity=design.controller.get("state_source") != "estimated")
    except RunFailed as err:
        print(f"dds_cross_check: FAILED: {err}", file=sys.stderr)
        return 1
    print(f"DDS cross-check {design.name} on {case.name}: bag {check.bag}; largest relative difference "
          + ", ".join(f"{t} {d:.3g}" for t, d in check.relative_difference.items()))
    return 0 if check.worst <= 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
