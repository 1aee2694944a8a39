"""``ros2 run hb_experiments commission``: commission a rig, from a lifted shaft to a verified design for it.

Runs the stages of docs/commissioning.md against the hardware plant (``plant:=hardware``'s deployment: the
I/O target of the parameter files; the emulated one, ``rig_emulator``, on this machine), each judged
against its criterion before the next runs, into a run folder (``runs/<timestamp>_commission`` or
``--folder``): every stage's bag, figures and verdict, ``commissioning.json`` (the record),
``commissioning.html`` (the report, rewritten after every stage) and, once every stage has passed,
``commissioned.yaml``, which the launch file takes next time (``commissioned:=<folder>/commissioned.yaml``).

A stage that fails stops the run (the rig at safe voltages: each stage's graph ends with the hardware
plant's shutdown) with the reason in the report; Ctrl-C (or SIGTERM, e.g. the console's stop button) does the
same and marks the stage interrupted. ``--folder`` on an earlier run's folder resumes it at the first stage
that has not passed. ``--beside-console``: the console (``/hb_console``) on the run's domain is the one that
started it, not another graph. One run per link: the run holds the hardware plant's link port
(``local_port``) for its whole length (``hb_core.domain_lease.try_lease_link``), so a second run on it, which
would take the link between two of the first one's stages, is refused at once, naming the first.

Parameter files: ``--params-file`` (or ``--ros-args --params-file``, as for a node), after the shipped
rig.yaml and hardware.yaml: the link, the calibration, the rig's own values.

Exit status: 0 commissioned, 1 a stage failed (or another run holds the link), 2 bad arguments, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import yaml
from ament_index_python.packages import get_package_share_directory
from hb_core.domain_lease import holder, link_lock_path, try_lease_link
from hb_core.param_files import node_parameters
from hb_plant.hardware_config import HARDWARE_PLANT_PARAMETERS

from hb_experiments.commission_loop import film_stage, sensor_noise, switch_stage
from hb_experiments.commission_redesign import COMMISSIONED_FILE, redesign_stage
from hb_experiments.commission_stages import acceptance_stage, arm_stage, sensor_stage
from hb_experiments.commission_valves import valve_stage
from hb_experiments.commissioning import STAGES, CommissioningRecord, Figure, StageOutcome, run_stages
from hb_experiments.commissioning_report import write_report
from hb_experiments.run_folder import start_run

__all__ = ["INTERRUPTED", "commission", "main", "shipped_files", "stage_runs"]

INTERRUPTED = 130
"""exit status after Ctrl-C or SIGTERM (128 + SIGINT, as a shell reports a Ctrl-C)"""
CONSOLE_NODE = "/hb_console"
"""the console's node (``hb_console``): with ``--beside-console`` not another graph on the domain"""


def _interrupted(signum: int, frame: object) -> None:
    """Ctrl-C and SIGTERM: the stage's graph ends (safe voltages), the stage is recorded interrupted. Once: a
    second one (an impatient Ctrl-C) would interrupt the graph's own shutdown, and leave nodes not yet stopped
    running; the nodes' own stops are bounded (``processes``), so the shutdown ends anyway."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    print("commission: stopping: safe voltages, then the stage's nodes; a second Ctrl-C or SIGTERM is ignored "
          "until they have stopped", file=sys.stderr, flush=True)
    raise KeyboardInterrupt


def shipped_files() -> list[Path]:
    """rig.yaml and hardware.yaml, as ``plant:=hardware`` launches with them."""
    share = Path(get_package_share_directory("hb_bringup")) / "config"
    return [share / "rig.yaml", share / "hardware.yaml"]


def stage_runs(folder: Path, files: Sequence[Path]) -> dict[str, Callable[[CommissioningRecord], StageOutcome]]:
    """Each stage's run on ``folder`` with the rig's parameter ``files``; later stages take the files the
    earlier ones wrote (the valve models, the identified film, the new design) from the record's folder."""
    valves = folder / "2_valves" / "valves.yaml"
    commissioned = folder / COMMISSIONED_FILE
    return {
        "sensors": lambda record: sensor_stage(folder, files),
        "valves": lambda record: valve_stage(folder, files),
        "arm_default": lambda record: arm_stage(folder, [*files, valves]),
        "film": lambda record: film_stage(folder, [*files, valves], noise=sensor_noise(record)),
        "redesign": lambda record: redesign_stage(folder, files, record),
        "switch": lambda record: switch_stage(folder, [*files, valves], _controller(commissioned)),
        "acceptance": lambda record: _acceptance(folder, files, valves, commissioned),
    }


def _acceptance(folder: Path, files: Sequence[Path], valves: Path, commissioned: Path) -> StageOutcome:
    """Stage 7: the paper's step with the default design (on the identified valves) and with the commissioned
    one, beside what stage 5 predicted for the commissioned design on the identified plant; the steps drawn
    in ``7_acceptance_step.png``."""
    predicted = json.loads((folder / "5_redesign" / "redesign.json").read_text())["predicted"]
    outcome = acceptance_stage(folder, files, {"default": [valves], "commissioned": [commissioned]},
                               predicted_peak=predicted.get("peak_eccentricity_m"))
    for name, value in predicted.items():
        key = name.removesuffix("_m").removesuffix("_s")
        outcome.figures[f"predicted.{key}"] = Figure(np.inf if value is None else float(value),
                                                     "m" if name.endswith("_m") else "s")
    return outcome


def _controller(commissioned: Path) -> dict[str, object]:
    """The sfc_controller parameters of commissioned.yaml (the design to switch to)."""
    return dict(yaml.safe_load(commissioned.read_text())["sfc_controller"]["ros__parameters"])


def commission(folder: Path, files: Sequence[Path], progress: Callable[[str], None] = print) -> StageOutcome | None:
    """Run (or resume) the stages on ``folder``; the outcome of the stage that stopped it, None when every
    stage passed. Raises KeyboardInterrupt after Ctrl-C, the record and the report written."""
    record = CommissioningRecord.load(folder)
    return run_stages(record, stage_runs(folder, files), make_safe=lambda: None, progress=progress,
                      after_stage=write_report)


def _arguments(argv: Sequence[str]) -> list[str]:
    """``argv`` without ``--ros-args`` (so that ``--ros-args --params-file f`` reads as ``--params-file f``)."""
    return [a for a in argv if a not in ("--ros-args", "--")]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="the rig's parameter file(s), after the shipped rig.yaml and hardware.yaml")
    parser.add_argument("--folder", type=Path, help="run folder: a new one is made if it does not exist; an "
                                                     "earlier run's is resumed at its first stage not passed")
    parser.add_argument("--runs-dir", type=Path, default=Path("runs"), help="where a new run folder goes")
    parser.add_argument("--beside-console", action="store_true",
                        help=f"started by the console: its node {CONSOLE_NODE} on the domain is not another graph")
    args = parser.parse_args(_arguments(sys.argv[1:] if argv is None else argv))
    for f in args.params_file:
        if not f.is_file():
            parser.error(f"--params-file {f}: no such file")
    files = [*shipped_files(), *args.params_file]
    port = int(node_parameters(files, "hardware_plant", HARDWARE_PLANT_PARAMETERS)["local_port"])
    link = try_lease_link(port)     # held until this process ends
    if link is None:
        print(f"commission: FAILED: another commissioning run ({holder(link_lock_path(port))}) holds the link on "
              f"port {port} (hardware_plant.local_port; lock {link_lock_path(port)}): one run per link; wait for "
              f"it to end, or stop it", file=sys.stderr)
        return 1
    signal.signal(signal.SIGTERM, _interrupted)
    signal.signal(signal.SIGINT, _interrupted)
    folder = start_run("commission", args.runs_dir, "_commission", out=args.folder,
                       beside=frozenset({CONSOLE_NODE}) if args.beside_console else frozenset())
    done = CommissioningRecord.load(folder)
    first = done.next_stage()
    print(f"commission: {folder}" + (f", resuming at stage {first.key}" if done.outcomes and first else ""),
          flush=True)
    try:
        stopped = commission(folder, files, lambda line: print(line, flush=True))
    except KeyboardInterrupt:
        print(f"commission: interrupted; safe voltages; report {folder / 'commissioning.html'}; run again with "
              f"--folder {folder} to resume", file=sys.stderr)
        return INTERRUPTED
    if stopped is not None:
        print(f"commission: FAILED at stage {stopped.stage}: {stopped.reason}\nreport: {folder / 'commissioning.html'}",
              file=sys.stderr)
        return 1
    print(f"commission: commissioned. {folder / COMMISSIONED_FILE} (launch with commissioned:=that file); "
          f"report {folder / 'commissioning.html'}; stages {', '.join(s.key for s in STAGES)} passed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
