"""Faults in real time, repeated: signal -> safe valves, min / median / max, and what was said.

    python bench/fault_bounds.py [--runs 5] [--real-time]    (after `source scripts/env.sh`)

Each case of ``hb_experiments.fault_run.FAULT_CASES`` (controller killed and restarted, valve
driver killed and restarted, controller frozen 200 ms, hardware plant killed) runs ``--runs``
times on the hardware path in real time (free-running emulated target, one process per node).
Printed: the bound and its reason, the time from the signal to the target's first cycle of
safe voltages, the first /diagnostics report of each observer, the time until the host has
the valves again, the voltage step at the hand-over, stale commands applied, and the shaft's
peak eccentricity before and after the fault. ``--real-time``: every node under
``chrt -f 50`` and the runner at FIFO 40 (on a 2-core machine that can starve the runner).
The load average is printed at the start and the end: figures are for a quiet machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from hb_experiments.fault_run import FAULT_CASES, run_fault, summarise
from hb_experiments.processes import real_time_prefix


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--real-time", action="store_true", help="nodes under chrt -f 50 where permitted")
    args = parser.parse_args()
    prefix = real_time_prefix() if args.real_time else []
    print(f"faults in real time, {args.runs} runs per case, prefix {prefix or 'none'}; load average at start "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores", flush=True)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in FAULT_CASES:
            for run in range(args.runs):
                r = run_fault(Path(tmp) / f"{case.victim}-{case.signum}-{run}", case, prefix=prefix)
                results.append(r)
                print(f"  {case.name} #{run + 1}: to safe {1e3 * r.to_safe_s:.1f} ms; eccentricity before / after "
                      f"{r.peak_before_m * 1e6:.3f} / {r.peak_after_m * 1e6:.3f} um", flush=True)
    print()
    print("\n".join(summarise(results)))
    print()
    for case in FAULT_CASES:
        print(f"- {case.name}: bound {1e3 * case.bound_s:.0f} ms = {case.why_bound}")
    print(f"load average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
