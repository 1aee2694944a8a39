"""``ros2 run hb_experiments controller_replay <bag>``: controller-in-the-loop on recorded data.

Replays the recorded plant outputs (/clock, /bearing/load, /bearing/recess_pressure,
/bearing/state) of a closed-loop bag into a fresh controller and valve driver, in
lockstep (``bag_replay`` as a process, the same parameter files as the recorded run),
records their outputs to ``<out>/bag`` and compares the replayed pressure commands and
voltages with the recorded ones, sample by sample (``replay_comparison.json``).
A changed controller parameter file (``--params-file``) shows how another design would
have answered the same measurements.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hb_common import topics

from hb_bag.bag import COMMAND, VOLTAGE, BagError, Series, read_series, unique_by_stamp
from hb_experiments.graph_run import RigGraph, RunFailed
from hb_experiments.run_folder import start_run
from hb_bag.replay import load_recording
from hb_bringup.config_files import step_load_files

REPLAY_NODES = (("hb_controller", "sfc_controller"), ("hb_valve_driver", "valve_driver"),
                ("hb_bag", "bag_replay"))
REPLAY_RECORD = (topics.PRESSURE_COMMAND, topics.VOLTAGE_COMMAND, topics.CLOCK, topics.DIAGNOSTICS)


def compare_series(recorded: Series, replayed: Series) -> dict[str, Any]:
    """Sample-by-sample comparison on the common stamps: max |difference| and relative to max |recorded|."""
    a, b = unique_by_stamp(recorded), unique_by_stamp(replayed)
    stamps, ia, ib = np.intersect1d(a.stamp, b.stamp, return_indices=True)
    diff = np.abs(a.values[ia] - b.values[ib])
    scale = float(np.abs(a.values).max()) or 1.0
    return {"recorded_samples": int(a.stamp.size), "replayed_samples": int(b.stamp.size),
            "common_samples": int(stamps.size), "max_abs_difference": float(diff.max()) if diff.size else None,
            "max_relative_difference": float(diff.max() / scale) if diff.size else None}


def replay_controller(bag: Path, out: Path, params_files: list[Path], timeout: float = 600.0) -> dict[str, Any]:
    """Run the replay and return the comparison (also written to ``out/replay_comparison.json``).

    Raises:
        BagError: the bag lacks the plant's outputs or the recorded commands.
        RunFailed: a node failed.
    """
    steps = len(load_recording(bag, [topics.CLOCK]).steps)
    out.mkdir(parents=True, exist_ok=True)
    replay_file = out / "replay.yaml"
    replay_file.write_text(yaml.safe_dump({"bag_replay": {"ros__parameters": {"bag": str(Path(bag).resolve())}}}))
    experiment = {"kind": "controller_replay", "source_bag": str(bag), "parameter_files": list(map(str, params_files))}
    with RigGraph(out, [*params_files, replay_file], nodes=REPLAY_NODES, record_topics=REPLAY_RECORD,
                  experiment=experiment, driver="bag_replay", timeout=timeout) as graph:
        graph.start()
        result = graph.wait_complete(steps - 1)
    recorded, replayed = read_series(bag), read_series(result.bag)
    comparison: dict[str, Any] = {"source_bag": str(bag), "replay_bag": str(result.bag), "steps": steps}
    for topic in (COMMAND, VOLTAGE):
        if topic not in recorded:
            raise BagError(f"{bag}: no recorded {topic} to compare with")
        comparison[topic] = compare_series(recorded[topic], replayed[topic])
    (out / "replay_comparison.json").write_text(json.dumps(comparison, indent=2) + "\n")
    return comparison


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path, help="a closed-loop bag (e.g. make demo's runs/<timestamp>/bag)")
    parser.add_argument("--out", type=Path, help="output directory (default runs/<timestamp>-replay)")
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="parameter file(s) after rig.yaml and step_load.yaml (e.g. another controller)")
    args = parser.parse_args(argv)
    out = start_run("controller_replay", Path("runs"), "-replay", out=args.out)
    try:
        comparison = replay_controller(args.bag, out, step_load_files() + args.params_file)
    except (BagError, RunFailed) as err:
        print(f"controller_replay: FAILED: {err}", file=sys.stderr)
        return 1
    for topic in (COMMAND, VOLTAGE):
        c = comparison[topic]
        print(f"{topic}: {c['common_samples']} samples compared, max |difference| {c['max_abs_difference']:.3g} "
              f"({c['max_relative_difference']:.3g} of the largest value)")
    print(f"replay bag: {comparison['replay_bag']}\ncomparison: {out / 'replay_comparison.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
