"""``ros2 run hb_experiments film_identification_experiment``: identify the bearing's film K, C on the rig.

Runs the closed loop (sim_plant, sfc_controller, valve_driver as processes, lockstep,
every topic recorded to ``runs/<timestamp>/bag``) with a PRBS load on both axes
(``load_profile: prbs``: +-``--load`` N per axis, ``--bit-rate`` bits/s) and sensor noise
(``--seed``: the noise generator's seed, default a fresh one per run, printed and kept in the
run's metadata), then fits K and C as ``identify_film`` does and writes ``identified_film.yaml``
and ``film_identification.json`` beside the bag. ``--params-file`` adds parameter files after
the defaults (e.g. a plant film to identify: ``film_stiffness``/``film_damping`` under
``sim_plant``). The controller keeps its own design film: the experiment identifies the
plant, whatever the design model believes. What a record of this length and load determines
(the soft axis, the unstable pole): docs/film_identification.md.
"""

from __future__ import annotations

import argparse
import secrets
import sys
from pathlib import Path

from hb_bag.bag import BagError, read_series
from hb_bringup.config_files import step_load_files
from hb_sysid.film_report import RUN_NOISE, film_data, identify_film
from hb_sysid.identify_film_cli import write_outputs
from hb_sysid.valve_fit import IdentificationError

from hb_experiments.graph_run import RunFailed, RunResult, run_graph
from hb_experiments.run_folder import start_run

DEFAULT_NOISE = RUN_NOISE
"""m, m/s, Pa: sensor noise of the film runs (the fit faces noise as on the rig)"""
MAX_SEED = 2_000_000_000
"""the plant's ``noise_seed`` range is [0, MAX_SEED]"""


def fresh_seed() -> int:
    """A noise seed of its own for a run (two runs with one seed see the same noise, and so the same error)."""
    return secrets.randbelow(MAX_SEED + 1)


def run_film_experiment(out: Path, duration: float, *, load: float = 200.0, bit_rate: float = 200.0,
                        noise: dict[str, float] | None = None, extra_files: list[Path] | None = None,
                        timeout: float = 600.0, seed: int | None = None) -> RunResult:
    """Record one closed-loop run of ``duration`` s under a PRBS load of +-``load`` N per axis.

    ``seed``: the sensor noise's seed (``noise_seed``); None leaves the parameter files' (rig.yaml: 0).
    """
    plant = {"duration": duration, "load_profile": "prbs", "load_magnitude": load, "load_frequency": bit_rate,
             "load_start": 0.0, "load_duration": 1.0e6, **(DEFAULT_NOISE if noise is None else noise),
             **({} if seed is None else {"noise_seed": seed})}
    files = step_load_files() + list(extra_files or [])
    experiment = {"kind": "film_identification", "plant": plant, "parameter_files": [str(f) for f in files]}
    return run_graph(out, files, round(duration / 1e-3), plant_parameters=plant, timeout=timeout,
                     experiment=experiment)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="experiment length (s, default 20)")
    parser.add_argument("--load", type=float, default=200.0, help="PRBS load per axis (N, default 200)")
    parser.add_argument("--bit-rate", type=float, default=200.0, help="PRBS bits per second (default 200)")
    parser.add_argument("--runs-dir", type=Path, default=Path("runs"))
    parser.add_argument("--params-file", type=Path, action="append", default=[],
                        help="extra parameter file(s) after the defaults (e.g. the plant's film)")
    parser.add_argument("--seed", type=int, help=f"sensor-noise seed, 0..{MAX_SEED} (default: a fresh one)")
    args = parser.parse_args(argv)
    seed = fresh_seed() if args.seed is None else args.seed
    if not 0 <= seed <= MAX_SEED:
        parser.error(f"--seed must be in [0, {MAX_SEED}], got {seed}")
    out = start_run("film identification", args.runs_dir)
    print(f"film identification: {args.duration:g} s, PRBS load +-{args.load:g} N, noise seed {seed}, "
          f"output in {out}", flush=True)
    try:
        result = run_film_experiment(out, args.duration, load=args.load, bit_rate=args.bit_rate,
                                     extra_files=args.params_file, seed=seed)
        assert result.bag is not None
        ident = identify_film(film_data(read_series(result.bag)))
    except (RunFailed, BagError, IdentificationError) as err:
        print(f"film identification: FAILED: {err}", file=sys.stderr)
        return 1
    write_outputs(ident, out)
    print(f"bag: {result.bag}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
