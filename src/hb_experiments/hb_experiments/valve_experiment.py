"""``ros2 run hb_experiments valve_identification_experiment``: identify the valve on the rig.

Runs the open-loop valve experiment in lockstep (sim_plant and valve_excitation as
processes, every topic recorded to ``runs/<timestamp>/bag`` with the experiment's
parameters in the bag's metadata), then fits G(s) to it as ``identify_valve`` does
(same options, same exit status) and writes figure11.png, bode.png, residuals.png,
identification.json and, for an accepted model, identified_valve.yaml beside the bag.
The plant keeps its command delay (the rig's one sample: a voltage answering the sample of
t_k acts from t_k+1), so the bag holds the delay the rig would show and the fit estimates
it (``delay``: samples beyond the hold; ``--command-delay`` sets the plant's).
``--signal sine`` is the paper's experiment (0.25 Hz, 1 V); ``chirp`` (two sweeps of
half the duration: the second validates) and ``prbs`` are the broadband ones.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml
from hb_common import topics

from hb_bag.bag import BagError
from hb_sysid.excitation import EXCITATIONS
from hb_experiments.graph_run import RigGraph, RunFailed, RunResult
from hb_experiments.run_folder import start_run
from hb_sysid.valve_fit import IdentificationError
from hb_sysid.identify_valve_cli import add_channel_arguments, describe, identify_bag, verdict
from hb_bringup.config_files import step_load_files

ID_NODES = (("hb_sysid", "valve_excitation"), ("hb_plant", "sim_plant"))
ID_TOPICS = (topics.STATE, topics.RECESS_PRESSURE, topics.LOAD, topics.VOLTAGE_COMMAND, topics.CLOCK,
             topics.DIAGNOSTICS)
DEFAULT_PRESSURE_NOISE = 2000.0
"""Pa (0.02 bar): pressure sensor noise of the identification runs, so the fit faces noise as on the rig."""


def run_identification(out: Path, excitation: dict[str, object], duration: float, *,
                       pressure_noise: float = DEFAULT_PRESSURE_NOISE, extra_files: list[Path] | None = None,
                       command_delay: int | None = None, timeout: float = 600.0) -> RunResult:
    """Record one open-loop run of ``duration`` s with the ``valve_excitation`` parameters ``excitation``.

    ``command_delay``: the plant's (samples); None keeps the parameter files' (the rig's 1), which the
    fit then finds as a delay of that many samples beyond the hold.
    """
    out.mkdir(parents=True, exist_ok=True)
    files = step_load_files() + list(extra_files or [])
    plant: dict[str, object] = {"duration": duration, "load_profile": "none", "noise_pressure_std": pressure_noise}
    if command_delay is not None:
        plant["command_delay"] = command_delay
    exc_file = out / "excitation.yaml"
    exc_file.write_text(yaml.safe_dump({"valve_excitation": {"ros__parameters": excitation}}))
    steps = round(duration / 1e-3)
    experiment = {"kind": "valve_identification", "excitation": excitation, "plant": plant,
                  "parameter_files": [str(f) for f in [*files, exc_file]]}
    with RigGraph(out, [*files, exc_file], plant_parameters=plant, nodes=ID_NODES, record_topics=ID_TOPICS,
                  experiment=experiment, timeout=timeout) as graph:
        graph.start()
        return graph.wait_complete(steps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--signal", choices=sorted(EXCITATIONS), default="sine")
    parser.add_argument("--duration", type=float, default=60.0, help="experiment length (s, default 60)")
    parser.add_argument("--offset", type=float, default=3.0, help="voltage offset (V)")
    parser.add_argument("--amplitude", type=float, default=1.0, help="amplitude (V)")
    parser.add_argument("--pressure-noise", type=float, default=DEFAULT_PRESSURE_NOISE,
                        help="simulated pressure sensor noise, standard deviation (Pa)")
    parser.add_argument("--command-delay", type=int,
                        help="the sim plant's command delay (samples, default: the parameter files', the rig's 1)")
    parser.add_argument("--runs-dir", type=Path, default=Path("runs"))
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="extra parameter file(s) after the defaults (e.g. another valve model)")
    add_channel_arguments(parser)
    args = parser.parse_args(argv)
    excitation: dict[str, object] = {"signal": args.signal, "offset": args.offset, "amplitude": args.amplitude}
    if args.signal == "chirp":      # two sweeps: the first estimates, the second validates
        excitation["sweep_duration"] = args.duration / 2
        args.validation_fraction = 0.5
    out = start_run("valve identification", args.runs_dir)
    print(f"valve identification: {args.signal}, {args.duration:g} s, output in {out}", flush=True)
    try:
        result = run_identification(out, excitation, args.duration, pressure_noise=args.pressure_noise,
                                    extra_files=args.params_file, command_delay=args.command_delay)
        ident = identify_bag(result.bag, out, args, title=args.signal)
    except (RunFailed, BagError, IdentificationError) as err:
        print(f"valve identification: FAILED: {err}", file=sys.stderr)
        return 1
    print(describe(ident))
    print(f"bag: {result.bag}\nfigures: {out / 'figure11.png'}, {out / 'bode.png'}, {out / 'residuals.png'}\n"
          f"metrics: {out / 'identification.json'}")
    return verdict(ident, args.accept, out)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
