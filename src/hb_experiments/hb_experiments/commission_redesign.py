"""Stage 5 of commissioning on the record of stages 1 to 4, and the file the run leaves for the launch file.

What stages 1 to 4 measured becomes ``hb_analysis.redesign.IdentifiedPlant``: the film of stage 4 with its
covariance, the four valves of stage 2 with their standard errors, the loop delay of stage 1 (its median, in
whole samples: the margins are judged there, and the set takes one sample more and less). ``redesign`` then
checks each candidate design over the set around that plant and chooses (docs/commissioning.md, "Stage 5").
A film stage 4 did not trust for a design leaves one candidate, the robust default, checked with the
identified valves and delay on the rig's nominal film. No rig time: the rig holds its safe voltages meanwhile.

``commissioned.yaml`` (in the run folder) holds the valve driver's models of stage 2 and the chosen design's
controller parameters; ``ros2 launch hb_bringup rig.launch.py plant:=hardware commissioned:=<it>`` takes it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from hb_analysis.redesign import DEFAULT, Candidate, IdentifiedPlant, redesign
from hb_controller.config import CONTROLLER_PARAMETERS
from hb_core.param_files import node_parameters
from hb_plant.config import PLANT_PARAMETERS

from hb_experiments.commission_figures import plot_margins
from hb_experiments.commission_stages import fresh_folder
from hb_experiments.commissioning import CommissioningRecord, Figure, StageOutcome, Verdict

__all__ = ["COMMISSIONED_FILE", "FILM_FIT_FILE", "identified_plant", "redesign_stage"]

COMMISSIONED_FILE = "commissioned.yaml"
FILM_FIT_FILE = "4_film/film_fit.json"
"""the film of stage 4 as the redesign needs it: {"theta": [8], "covariance": [[8] x 8]}"""
VALVES_FILE = "2_valves/valves.yaml"


def identified_plant(folder: Path, files: Sequence[Path], record: CommissioningRecord,
                     film_trusted: bool = True) -> IdentifiedPlant:
    """What stages 1, 2 and 4 of ``record`` measured (their files in ``folder``); with ``film_trusted``
    False the rig's nominal film (of ``files``) with no covariance instead of stage 4's.

    Raises:
        ValueError: an earlier stage's result is missing (it did not pass).
    """
    sensors, valves = record.latest("sensors"), record.latest("valves")
    if sensors is None or valves is None or not (folder / FILM_FIT_FILE).exists():
        raise ValueError("stages 1, 2 and 4 must have passed before the redesign")
    if film_trusted:
        film = json.loads((folder / FILM_FIT_FILE).read_text())
    else:   # an untrusted fit's covariance is no input either (it may not even be well-conditioned)
        nominal = node_parameters(files, "sim_plant", PLANT_PARAMETERS)
        film = {"theta": [*nominal["film_stiffness"], *nominal["film_damping"]], "covariance": np.zeros((8, 8))}
    f = valves.figures
    gains = [f[f"valve_{k}.gain_factor"] for k in range(1, 5)]
    poles = [f[f"valve_{k}.pole_{i}_factor"] for k in range(1, 5) for i in (1, 2)]
    delay = min(2, max(0, round(sensors.figures["loop_delay_p50"].value)))
    return IdentifiedPlant(theta=np.array(film["theta"]), covariance=np.array(film["covariance"]),
                           valve_gain_scale=np.array([g.value for g in gains]),
                           valve_gain_std=np.array([g.uncertainty or 0.0 for g in gains]),
                           valve_pole_scale=np.array([p.value for p in poles]),
                           valve_pole_std=np.array([p.uncertainty or 0.0 for p in poles]), delay=delay,
                           supply_pressure=float(node_parameters(files, "sim_plant", PLANT_PARAMETERS)
                                                 ["supply_pressure"]))


def redesign_stage(folder: Path, files: Sequence[Path], record: CommissioningRecord) -> StageOutcome:
    """Stage 5: choose the design (module docstring); writes ``5_redesign/redesign.json``, ``margins.png`` and,
    when a design holds the set (the default kept included), ``commissioned.yaml``. Figures: the chosen
    design's and, per candidate, its score (median peak over the set) with whether it met every criterion."""
    out = fresh_folder(folder / "5_redesign")
    film = record.latest("film")
    trusted = film is not None and film.figures.get("film_trusted_for_design", Figure(0.0, "")).value == 1.0
    try:
        # untrusted: only the robust default, checked with the identified valves and delay on the rig's nominal
        # film (its robustness over the film family is docs/robustness.md's): an untrusted film is no plant
        plant = identified_plant(folder, files, record, film_trusted=trusted)
    except ValueError as err:
        return StageOutcome("redesign", Verdict.ERROR, str(err))
    valves = yaml.safe_load((folder / VALVES_FILE).read_text())
    overrides: dict[str, Any] = valves["valve_driver"]["ros__parameters"]
    result = redesign([*files, folder / VALVES_FILE], plant, overrides,
                      designs=None if trusted else [Candidate(DEFAULT, {}, False)])
    (out / "redesign.json").write_text(json.dumps(result.as_dict(), indent=1, default=float))
    plot_margins(out / "margins.png", result.candidates, result.chosen)
    chosen = result.figures(result.chosen)
    figures = {"chosen_is_default": Figure(float(result.chosen == DEFAULT), ""),
               "chosen.peak_median": Figure(chosen.peak_median_um * 1e-6, "m"),
               "chosen.disk_gain_margin": Figure(chosen.disk_margin[1], "dB"),
               "chosen.disk_phase_margin": Figure(chosen.disk_margin[2], "deg"),
               "chosen.spec_share": Figure(chosen.spec_share, ""),
               "chosen.holds_the_set": Figure(float(result.passed), "", None, "every criterion met", result.passed),
               "tolerated_delay": Figure(float(result.tolerated_delay), "samples"),
               "measured_delay": Figure(float(plant.delay), "samples"),
               "predicted.peak_eccentricity": Figure(float(result.predicted["peak_eccentricity_m"] or np.nan), "m"),
               "set_members": Figure(float(result.members), ""),
               "set_sign_agreement": Figure(result.sign_agreement, "")}
    for c in result.candidates:
        figures[f"{c.name}.peak_median"] = Figure(c.peak_median_um * 1e-6, "m")
        figures[f"{c.name}.holds_the_set"] = Figure(float(c.passes), "", None, "; ".join(c.failures) or "", None)
    outcome = StageOutcome.judged("redesign", figures, ["5_redesign/margins.png", "5_redesign/redesign.json"])
    outcome.reason = outcome.reason or (f"chosen: {result.chosen} ({result.reason})" if trusted else
                                        "the film of stage 4 is not trusted for a design: the robust default "
                                        "kept, checked with the identified valves and delay on the rig's nominal "
                                        f"film ({result.reason})")
    if outcome.passed:
        controller = yaml.safe_load(result.controller_yaml())
        if not trusted:     # the delay held on the nominal film alone says nothing of the film family's
            declared = node_parameters(files, "sfc_controller", CONTROLLER_PARAMETERS)["tolerated_delay"]
            section = controller["sfc_controller"]["ros__parameters"]
            section["tolerated_delay"] = min(int(section["tolerated_delay"]), int(declared))
        (folder / COMMISSIONED_FILE).write_text(
            f"# commissioned by `ros2 run hb_experiments commission` in {folder}: the valve driver's models of\n"
            f"# each valve (stage 2) and the design chosen for this rig (stage 5: {result.chosen}); give it to\n"
            "# the launch file: ros2 launch hb_bringup rig.launch.py plant:=hardware commissioned:=<this file>\n"
            + yaml.safe_dump({**valves, **controller}, sort_keys=False))
        outcome.files.append(COMMISSIONED_FILE)
    return outcome
