"""The uncertainty study's batch simulation: 1,000 plants x 1 s at 1 kHz, in process.

    python bench/batch_simulation.py [--plants 1000] [--repeats 3]     (after `source scripts/env.sh`)

Prints the wall time of building the plants (one exact ZOH step per member of the
uncertainty set), of simulating the paper's step on all of them with the default
controller and valve driver (``hb_analysis.batch_simulation``; target <= 10 s), of their
closed-loop spectral radii, and the same loop one plant at a time through the node cores
(``reference.run_in_process``, for 20 plants, scaled) for comparison, with the load average.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from hb_core.param_files import node_parameters
from hb_analysis.batch_simulation import BatchLoop, PlantBatch
from hb_analysis.reference import run_in_process
from hb_analysis.robustness import SPEC, cores_from_parameters
from hb_model.uncertainty import plant_parameters, sample
from hb_plant.config import PLANT_PARAMETERS

TARGET_S = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args, _ = parser.parse_known_args()
    plant = node_parameters([], "sim_plant", PLANT_PARAMETERS)
    members = sample(args.plants, 1)
    t0 = time.perf_counter()
    batch = PlantBatch.from_members(members, plant)
    build = time.perf_counter() - t0
    cores = cores_from_parameters([])
    load = SPEC.load_table(cores.law.gains.period)
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        rec = BatchLoop(batch, cores).run(load)
        runs.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    rho = BatchLoop(batch, cores).spectral_radius()
    radii = time.perf_counter() - t0
    one = 20
    t0 = time.perf_counter()
    for m in members[:one]:
        run_in_process([], load.shape[0] - 1, **plant_parameters(m, plant["supply_pressure"]))
    serial = (time.perf_counter() - t0) / one * args.plants
    load1, load5, _ = os.getloadavg()
    best = min(runs)
    print(f"load average {load1:.2f} (1 min), {load5:.2f} (5 min), {os.cpu_count()} cores")
    print(f"{args.plants} plants x {load.shape[0] - 1} steps (1 s at 1 kHz), default design:")
    print(f"  build the plants (ZOH of each):        {build:.2f} s")
    print(f"  batch simulation, best of {args.repeats}:         {best:.2f} s "
          f"({', '.join(f'{r:.2f}' for r in runs)}); target <= {TARGET_S:g} s: "
          f"{'met' if best + build <= TARGET_S else 'NOT met'} (with the build: {best + build:.2f} s)")
    print(f"  closed-loop spectral radii:            {radii:.2f} s (worst {rho.max():.6f})")
    print(f"  one plant at a time, node cores:       {serial:.1f} s (from {one} plants); "
          f"batch is {serial / best:.0f}x faster")
    print(f"  largest peak eccentricity: {np.hypot(*np.moveaxis(rec.displacement, -1, 0)).max() * 1e6:.3g} um")


if __name__ == "__main__":
    main()
