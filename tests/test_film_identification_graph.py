"""Film identification over DDS: a sim_plant process with a non-default film, identified from its recorded run.

The plant's film is not symmetric, physically valid and has an unstable open-loop pole; the
controller keeps the default design. The closed loop runs in lockstep with a PRBS load on both
axes and sensor noise on every channel, recorded by the runner; ``identify_film`` reads the bag
(rosbags' reader via hb_bag; the counts are checked with mcap-ros2-support) and must give
every coefficient within 2 %, and a YAML the plant and the controller accept.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import yaml
from hb_core.param_spec import FILM_PARAMETERS, check_all, defaults
from hb_controller.config import CONTROLLER_PARAMETERS, design_from_parameters
from hb_experiments.film_experiment import run_film_experiment
from hb_experiments.processes import executable
from hb_model.bearing import FilmCoefficients
from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters
from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph

TRUE = FilmCoefficients.of([77.499e6, 77.601e6, 77.401e6, 77.499e6], [525.4e3, 524.6e3, 524.6e3, 525.4e3])


def test_film_identified_from_a_recorded_closed_loop_run_within_2_percent(tmp_path):
    plant_film = tmp_path / "plant_film.yaml"
    plant_film.write_text(yaml.safe_dump({"sim_plant": {"ros__parameters": TRUE.as_lists()}}))
    result = run_film_experiment(tmp_path / "run", 8.0, extra_files=[plant_film], timeout=400.0)
    # a step the plant resent after a machine stall is recorded twice: count stamps, not messages
    assert result.counts["/bearing/state"] >= 8001 and result.counts["/bearing/load"] >= 8001

    loads = mcap_messages(result.bag)["/bearing/load"]                # read back independently of hb_bag
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in loads}
    assert len(stamps) == 8001 and len({round(m.angle, 6) for m in loads}) == 4    # the PRBS: four directions

    cli = subprocess.run([str(executable("hb_sysid", "identify_film")), str(result.bag), "--out", str(tmp_path / "id")],
                         capture_output=True, text=True, timeout=300)
    assert cli.returncode == 0, cli.stderr
    assert "soft principal axis" in cli.stdout and "open-loop poles" in cli.stdout
    metrics = json.loads((tmp_path / "id" / "film_identification.json").read_text())
    got = np.array(list(metrics["fit"]["coefficients"].values()))
    std = np.array(list(metrics["fit"]["standard_errors"].values()))
    truth = np.concatenate([TRUE.stiffness.ravel(), TRUE.damping.ravel()])
    assert np.all(np.abs(got - truth) / truth < 0.02), (got - truth) / truth
    assert np.all(np.abs(got - truth) < 4 * std)
    assert min(metrics["validation"]["fit_percent_x_row"], metrics["validation"]["fit_percent_y_row"]) > 80.0

    film = yaml.safe_load((tmp_path / "id" / "identified_film.yaml").read_text())["/**"]["ros__parameters"]
    check_all(FILM_PARAMETERS, film)
    assert np.allclose(simulator_from_parameters(defaults(PLANT_PARAMETERS, **film)).period, 1e-3)
    design = design_from_parameters(defaults(CONTROLLER_PARAMETERS, **film))
    assert np.all(np.real(design.gains.closed_loop_poles_continuous) < 0.0)
