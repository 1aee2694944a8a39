"""What a late, irregular loop does to the designs: the paper's step with skipped and late answers.

    python bench/irregular_delay.py [--seeds 3]      (after `source scripts/env.sh`)

The in-process rig loop (the cores the nodes build, ``hb_analysis.reference``'s set-up, the
shipped rig.yaml, the paper's 100 N step) with the real-time path's misbehaviour drawn at
random, seeded: each sample goes unanswered with probability ``skip`` (superseded or stale
on the way); an answered one arrives 0 to ``extra`` samples later than the rig's one sample
of delay (uniform), and the target applies the newest command it holds, never an older one
after a newer (as the plants and the I/O target do). The controller and the valve driver
step once per sample they answer, as the nodes do. Printed: the worst peak eccentricity over
the seeds (um) for each design, skip and extra delay; the specification's peak is 10 um.
docs/robustness.md covers constant delays of 0 to 2 samples; this covers what a loaded host
does (docs/faults.md, "Why that loop is lost"). Pure computation: the figures are the same on
any machine.
"""

from __future__ import annotations

import argparse

import numpy as np
from hb_analysis.reference import rig_cores
from hb_bringup.config_files import step_load_files

DESIGNS = {
    "shipped default (LQR, isotropic soft film, design_delay 1)": {},
    "paper's pole placement, design_delay 1 (fault and swap tests)":
        {"design_method": "pole_placement", "design_film": "paper", "design_delay": 1},
}
SKIPS = (0.0, 0.3, 0.6)
EXTRAS = (0, 1, 2, 4)
STEPS = 1000
RUNAWAY_M = 1e-3


def peak_eccentricity(controller: dict[str, object], skip: float, extra: int, seed: int) -> float:
    """Peak eccentricity (m) of the paper's step run with answers skipped and late (inf: ran away)."""
    rng = np.random.default_rng(seed)
    sim, law, bank = rig_cores(step_load_files(), controller=controller, command_delay=1)
    applied, applied_sample = np.full(4, sim.bias_voltage), -1
    in_flight: list[tuple[int, int, np.ndarray]] = []     # (arrives at step, answers sample, voltage)
    peak = 0.0
    for k in range(STEPS + 1):
        m = sim.measure()
        peak = max(peak, float(np.hypot(m.state[0], m.state[2])))
        if not np.isfinite(peak) or peak > RUNAWAY_M:
            return float("inf")
        if rng.random() >= skip:
            command = law.update(m.state, m.load)
            voltage, _ = bank.update(command.pressure)
            in_flight.append((k + int(rng.integers(0, extra + 1)), k, voltage))
        arrived = [c for c in in_flight if c[0] <= k]
        in_flight = [c for c in in_flight if c[0] > k]
        for _, sample, voltage in arrived:
            if sample > applied_sample:     # newest wins; an older one arriving after a newer is dropped
                applied, applied_sample = voltage, sample
        sim.step(applied)
    return peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    print(f"worst peak eccentricity (um) over {args.seeds} seeds, the paper's 100 N step, 1 s; "
          f"'ran away': above {RUNAWAY_M * 1e3:g} mm; specification: 10 um")
    header = " | ".join(f"extra 0..{e}" for e in EXTRAS)
    for name, controller in DESIGNS.items():
        print(f"\n{name}\n\n| answers skipped | {header} |\n|---|{'---|' * len(EXTRAS)}")
        for skip in SKIPS:
            cells = []
            for extra in EXTRAS:
                worst = max(peak_eccentricity(controller, skip, extra, seed) for seed in range(args.seeds))
                cells.append("ran away" if not np.isfinite(worst) else f"{worst * 1e6:.2f}")
            print(f"| {100 * skip:.0f} % | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
