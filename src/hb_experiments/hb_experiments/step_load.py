"""The main job: the paper's step-load experiment on the simulated rig, recorded and reported.

``python -m hb_experiments.step_load`` (or ``ros2 run hb_experiments step_load_experiment``)
starts plant, controller and valve driver as separate processes in lockstep, records
every topic to ``runs/<timestamp>/bag`` (MCAP, rosbag2 metadata v9; on a ROS domain of its
own unless ``ROS_DOMAIN_ID`` is set, ``run_folder.start_run``), then writes
``figure7.png`` and ``metrics.json`` beside it and prints where they are. ``--realtime``
runs it on the steady clock instead (metrics.json then holds the plant's real-time
figures under ``realtime``), ``--composed`` with the rig nodes in one process.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from hb_bringup.config_files import step_load_files
from hb_core.param_files import node_parameters
from hb_plant.config import PLANT_PARAMETERS

from hb_analysis.step_metrics import plot_step_run, step_metrics, write_metrics
from hb_bag.bag import read_series
from hb_experiments.graph_run import RunFailed, run_graph
from hb_experiments.run_folder import start_run


REALTIME_FIGURES = ("cycles", "missed_deadlines", "answered", "late_answers", "latency_p50_us", "latency_p99_us",
                    "latency_max_us", "on_time_share", "stale_voltages")
"""The plant's real-time figures that go into metrics.json."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where runs/<timestamp>/ goes")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="extra parameter file(s) given to every node after the defaults")
    parser.add_argument("--timeout", type=float, default=300.0, help="wall-time limit of the run (s)")
    parser.add_argument("--realtime", action="store_true",
                        help="real time on the steady clock (default: lockstep); metrics.json gets the plant's "
                             "real-time figures")
    parser.add_argument("--composed", action="store_true", help="the rig nodes in one process (rig_container)")
    args = parser.parse_args(argv)

    files = step_load_files() + args.params_file
    settings = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
    steps = round(settings["duration"] / settings["control_period"])
    out = start_run("step_load", args.runs_dir)
    mode = "realtime" if args.realtime else "lockstep"
    print(f"step_load: {steps} {mode} steps{', composed' if args.composed else ''}, output in {out}", flush=True)
    try:
        experiment = {"kind": "step_load", "parameter_files": [str(f) for f in files],
                      "plant": {k: settings[k] for k in ("duration", "load_profile", "load_magnitude",
                                                         "load_angle_deg", "load_start", "load_duration")}}
        result = run_graph(out, files, steps, timeout=args.timeout, experiment=experiment, timing_mode=mode,
                           composed=args.composed)
    except RunFailed as err:
        print(f"step_load: FAILED: {err}", file=sys.stderr)
        print(f"step_load: node logs are in {out / 'logs'}", file=sys.stderr)
        return 1
    series = read_series(result.bag)
    if args.realtime:       # wall-clock stamps: count from the plant's first sample, as lockstep's t_k = k T do
        t0 = float(series["/bearing/state"].stamp[0])
        series = {topic: replace(s, stamp=s.stamp - t0) for topic, s in series.items()}
    metrics = step_metrics(series, load_start=settings["load_start"], load_duration=settings["load_duration"],
                           supply_pressure=settings["supply_pressure"])
    metrics["loop_steps_per_second"] = steps / result.wall_time if result.wall_time else None
    metrics["plant_retransmissions"] = int(result.plant_status.get("retransmissions", 0))
    if args.realtime:       # the plant's real-time summary (its /diagnostics at completion)
        metrics["realtime"] = {k: float(v) for k, v in result.plant_status.items()
                               if k in REALTIME_FIGURES}
    write_metrics(metrics, out / "metrics.json")
    plot_step_run(series, out / "figure7.png", title=f"{settings['load_magnitude']:g} N step")
    print(f"bag:     {result.bag}")
    print(f"plot:    {out / 'figure7.png'}")
    print(f"metrics: {out / 'metrics.json'}")
    um = 1e6
    t_on, t_off = metrics["settling_time_load_on_s"], metrics["settling_time_load_off_s"]
    p_lo, p_hi = metrics["pressure_command_min_pa"] / 1e5, metrics["pressure_command_max_pa"] / 1e5
    print(f"peak eccentricity {metrics['peak_eccentricity_m'] * um:.3f} um at "
          f"{metrics['peak_eccentricity_time_s']:.3f} s; settling into 1 um: load on {t_on} s, load off {t_off} s; "
          f"pressure commands {p_lo:.3f}..{p_hi:.3f} bar; "
          f"voltages {metrics['voltage_min_v']:.3f}..{metrics['voltage_max_v']:.3f} V; "
          f"{metrics['loop_steps_per_second']:.0f} steps/s through the graph")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
