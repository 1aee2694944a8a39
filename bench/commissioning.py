"""The whole commissioning against the emulated target: rig time and wall time of every stage.

    python bench/commissioning.py [--angle 80] [--scale 0.8 1.2]    (after `source scripts/env.sh`)

Runs ``ros2 run hb_experiments commission`` (as a process, as a user starts it) on an emulated rig the
project does not know: the film's principal axes at ``--angle`` deg with stiffness and damping scales
``--scale``, four valves off the model differently within the documented set, the rig's pressure noise.
Prints, per stage: its rig time (the time the shaft is lifted or armed for it, from the stage's bag) and its
wall time (from the record), then the totals, the load average before and after, and whether the rig time
met the target (under 3 minutes; exit status 1 when not). No baseline: there is no other commissioning to
set it beside; the stages' rig times are the figures, and their sum against 180 s the target.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from hb_bag.bag import STATE, read_series
from hb_bringup.config_files import hardware_files
from hb_experiments.commissioning import STAGES, CommissioningRecord
from hb_model.uncertainty import film

TARGET_RIG_TIME = 180.0
"""s: the issue's target for the whole commissioning's rig time"""
VALVES = {"valve_gain_scale": [1.15, 0.9, 0.8, 1.05], "valve_pole_scale": [0.8, 1.2, 1.1, 0.9, 1.3, 1.2, 0.9, 0.75]}
STAGE_FOLDERS = {"sensors": ["1_sensors"], "valves": ["2_valves"], "arm_default": ["3_arm"], "film": ["4_film"],
                 "redesign": [], "switch": ["6_switch"],
                 "acceptance": ["7_acceptance_default", "7_acceptance_commissioned"]}


def rig_time(folder: Path) -> float:
    """s of samples the stage's bag holds (the shaft lifted or armed under its graph)."""
    stamps = read_series(folder / "bag")[STATE].stamp
    return float(stamps[-1] - stamps[0]) if stamps.size > 1 else 0.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angle", type=float, default=80.0)
    parser.add_argument("--scale", type=float, nargs=2, default=(0.8, 1.2))
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        files = hardware_files(out)
        f = film(np.radians(args.angle), tuple(args.scale), tuple(args.scale))
        rig = out / "rig.yaml"
        rig.write_text(yaml.safe_dump({"rig_emulator": {"ros__parameters": {
            "noise_displacement_std": 5e-9, "noise_pressure_std": 2000.0,
            "film_stiffness": [float(v) for v in (f.K_xx, f.K_xy, f.K_yx, f.K_yy)],
            "film_damping": [float(v) for v in (f.C_xx, f.C_xy, f.C_yx, f.C_yy)], **VALVES}}}))
        folder = out / "run"
        began = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "hb_experiments.commission", "--folder", str(folder),
                               "--ros-args", "--params-file", str(files[-1]), "--params-file", str(rig)],
                              capture_output=True, text=True, start_new_session=True)
        wall = time.monotonic() - began
        if proc.returncode != 0:
            print(proc.stdout[-3000:], proc.stderr[-3000:])
            return 2
        record = CommissioningRecord.load(folder)
        total_rig = 0.0
        print(f"{'stage':12s} {'rig time (s)':>12s} {'wall time (s)':>13s}")
        for stage in STAGES:
            outcome = record.latest(stage.key)
            rt = sum(rig_time(folder / name) for name in STAGE_FOLDERS[stage.key])
            total_rig += rt
            print(f"{stage.key:12s} {rt:12.1f} {outcome.wall_time:13.1f}")
        print(f"{'total':12s} {total_rig:12.1f} {wall:13.1f}  (wall: the command, start-up included)")
    print(f"load average after: {os.getloadavg()}")
    met = total_rig < TARGET_RIG_TIME
    print(f"rig time {total_rig:.0f} s against the target {TARGET_RIG_TIME:.0f} s: {'met' if met else 'MISSED'}")
    return 0 if met else 1


if __name__ == "__main__":
    raise SystemExit(main())
