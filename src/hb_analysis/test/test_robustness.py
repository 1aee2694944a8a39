"""Robust by design (issue 13): the batch loop is the node loop, the default holds a seeded sample of the
uncertainty set, the paper's pole placement does not, re-arming is bumpless, the command's exit status."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
import yaml
from hb_core.param_files import node_parameters
from hb_analysis.batch_simulation import BatchLoop, PlantBatch
from hb_analysis.cases import DESIGNS
from hb_analysis.reference import run_in_process
from hb_analysis.robustness import (NO_MARGIN, REQUIREMENT, assess, cores_from_parameters, disk_margins_at_input,
                                       main)
from hb_model.bearing import load_components
from hb_model.uncertainty import NOMINAL, plant_parameters, sample
from hb_plant.config import PLANT_PARAMETERS, simulator_from_parameters

SAMPLES, GRID_ANGLES = 100, 6          # lean: the full study (1,000 + 432 per design) is docs/robustness.md
PAPER_PP = {"design_method": "pole_placement", "design_film": "paper"}


@pytest.fixture(scope="module")
def default_assessment():
    return assess([], samples=SAMPLES, grid_angles=GRID_ANGLES)


DRIVER_VALVES = {"valve_gain_scale": [1.2, 0.85, 1.0, 1.1],
                 "valve_pole_scale": [0.8, 1.3, 1.0, 1.0, 1.2, 0.7, 0.9, 1.1]}
"""The driver's models of the four valves, spread otherwise than the plant member's real valves."""


@pytest.mark.slow
@pytest.mark.parametrize("controller, driver, delay", [
    ({}, {}, 1),
    (PAPER_PP, {}, 0),
    ({"design_model": "bearing_valves", "state_source": "estimated", "design_delay": 2}, {"inverse_model": "static"},
     2),
    ({}, DRIVER_VALVES, 1),
    ({"design_model": "bearing_valves", "state_source": "estimated", "design_delay": 2},
     {"inverse_model": "static", **DRIVER_VALVES}, 2),
], ids=["default", "paper_pp_no_delay", "full_model_kalman_delay_2", "driver_valve_models",
        "driver_valve_models_static"])
def test_the_batch_loop_is_the_in_process_loop_of_the_node_cores(controller, driver, delay):
    """An off-model member of the set (film, valves, supply), the paper's step, to 1e-9; the driver inverting
    the shared valve model or four models of its own."""
    member = replace(sample(1, 3)[0], delay=delay)
    assert len(set(member.valve_gain_scale)) == 4                    # the plant's real valves: four different ones
    ref = run_in_process([], 800, controller=controller, valve_driver=driver, **plant_parameters(member, 3.0e6))
    loop = BatchLoop(PlantBatch.from_members([member], node_parameters([], "sim_plant", PLANT_PARAMETERS)),
                     cores_from_parameters([], controller, driver))
    w = np.array([load_components(*load) for load in ref.load])
    rec = loop.run(w)
    assert np.abs(rec.displacement[0] - ref.state[:, [0, 2]]).max() <= 1e-9 * np.abs(ref.state).max()
    assert np.abs(rec.voltage[0] - ref.voltage).max() <= 1e-9 * np.abs(ref.voltage).max()
    assert np.abs(ref.state[:, [0, 2]]).max() > 1e-8          # the load did move the shaft


def test_the_spectral_radius_says_whether_the_linear_loop_grows():
    cores = cores_from_parameters([], PAPER_PP)
    members = [NOMINAL, replace(NOMINAL, film_angle=np.radians(65.0))]       # the film turned by 20 degrees
    loop = BatchLoop(PlantBatch.from_members(members, node_parameters([], "sim_plant", PLANT_PARAMETERS)), cores)
    rho = loop.spectral_radius()
    assert rho[0] < 1.0 < rho[1]
    A = loop.closed_loop_matrices()
    s = np.random.default_rng(0).standard_normal((2, A.shape[1]))
    norms = []
    for _ in range(2):
        for _ in range(1000):
            s = np.einsum("nij,nj->ni", A, s)
        norms.append(np.linalg.norm(s, axis=1))
    growth = norms[1] / norms[0]                 # over the last 1000 steps, past the transient
    assert growth[0] < 1.0 and growth[1] > 1e6


@pytest.mark.slow
def test_the_default_holds_a_seeded_sample_of_the_set(default_assessment):
    a = default_assessment
    assert a.worst_spectral_radius < 1.0 and a.worst_spectral_radius_no_delay < 1.0
    assert a.disk_margin[1] >= REQUIREMENT.gain_margin_db and a.disk_margin[2] >= REQUIREMENT.phase_margin_deg
    assert a.spec_share >= REQUIREMENT.spec_share and a.worst_plants_meeting_spec == len(a.worst_members)
    assert a.spec_share_no_feedforward < a.spec_share        # the figure without feedforward is lower
    assert a.passes()


@pytest.mark.slow
def test_the_papers_pole_placement_does_not_hold_the_set():
    a = assess([], PAPER_PP, samples=SAMPLES, grid_angles=GRID_ANGLES)
    assert a.worst_spectral_radius > 1.0 and a.spec_share < 0.5 and not a.passes()


@pytest.mark.slow
def test_disk_margins_shrink_with_the_delay():
    cores = cores_from_parameters([])
    loop = BatchLoop(PlantBatch.from_members([NOMINAL, replace(NOMINAL, delay=2)],
                                             node_parameters([], "sim_plant", PLANT_PARAMETERS)), cores)
    one, two = disk_margins_at_input(loop, 0), disk_margins_at_input(loop, 1)
    assert two[1] < one[1] and two[2] < one[2]


@pytest.mark.slow
def test_a_loop_unstable_on_the_nominal_plant_has_no_disk_margin():
    """python-control's margins come from the frequency response alone; for the LQR with integrators (unstable
    on the nominal plant with the rig's delay) they read as generous. Reported: none."""
    lqr = next(d for d in DESIGNS if d.name == "lqr_integral")
    plant = node_parameters([], "sim_plant", PLANT_PARAMETERS)
    loop = BatchLoop(PlantBatch.from_members([NOMINAL], plant), cores_from_parameters([], lqr.controller))
    assert loop.spectral_radius()[0] > 1.05
    A, B, C = loop.loop_at_plant_input(0)
    omega = np.logspace(-2, np.log10(np.pi / loop.T), 600)[:-1]
    _, gain_db, phase_deg = control.disk_margins(-control.ss(A, B, C, np.zeros((4, 4)), loop.T), omega, skew=0.0)
    assert gain_db > REQUIREMENT.gain_margin_db and phase_deg > REQUIREMENT.phase_margin_deg   # what it would say
    assert disk_margins_at_input(loop, 0) == NO_MARGIN
    default = BatchLoop(PlantBatch.from_members([NOMINAL], plant), cores_from_parameters([]))
    assert disk_margins_at_input(default, 0)[1] > REQUIREMENT.gain_margin_db      # a stable loop keeps its margins


def _stable_under(A, B, C, gains) -> bool:
    """Whether the loop u = g v (every input the same complex gain g) is stable for each g of ``gains``."""
    return all(np.abs(np.linalg.eigvals(A + g * B @ C)).max() < 1.0 + 1e-9 for g in gains)


@pytest.mark.parametrize("name", ["robust", "pp_integral", "lqr_kalman", "lqr_full_model"])
def test_a_disk_margin_holds_for_every_common_gain_and_phase_inside_it(name):
    """The disk margin is for independent perturbations of the four inputs; the same gain or phase on all
    four is one of them, so every common gain and phase inside the margin must keep the loop stable (and
    python-control's margins of the broken loop's own response claimed 10.8 dB for ``lqr_kalman``, whose
    loop goes unstable at a common gain of +0.9 dB)."""
    d = next(d for d in DESIGNS if d.name == name)
    plant = node_parameters([], "sim_plant", PLANT_PARAMETERS)
    loop = BatchLoop(PlantBatch.from_members([NOMINAL], plant), cores_from_parameters([], d.controller,
                                                                                       d.valve_driver))
    alpha, gain_db, phase_deg = disk_margins_at_input(loop, 0)
    assert 0.0 < alpha < 2.0
    A, B, C = loop.loop_at_plant_input(0)
    high = 10.0 ** (gain_db / 20.0)
    assert _stable_under(A, B, C, np.geomspace(1.0 / high, high, 200))
    assert _stable_under(A, B, C, np.exp(1j * np.radians(np.linspace(-phase_deg, phase_deg, 200))))
    assert not _stable_under(A, B, C, [3.0 * high])          # nor a figure far below what the loop takes


@pytest.mark.slow
def test_robustness_command_exit_status_and_worst_plant_yaml(tmp_path, capsys):
    worst = tmp_path / "worst.yaml"
    small = ["--samples", "30", "--grid-angles", "4"]
    assert main(small + ["--set", "design_method=pole_placement", "--set", "design_film=paper",
                         "--worst-plant", str(worst)]) == 1
    out = capsys.readouterr().out
    assert "FAILS: unstable on part of the set" in out
    params = yaml.safe_load(worst.read_text())["sim_plant"]["ros__parameters"]
    p = node_parameters([worst], "sim_plant", PLANT_PARAMETERS)          # the sim plant accepts it
    assert p["film_stiffness"] == params["film_stiffness"]
    sim = simulator_from_parameters(p)
    assert sim.command_delay == params["command_delay"]
    assert main(small) == 0 and "verdict: holds the set" in capsys.readouterr().out
    assert main(small + ["--set", "design_delay=9"]) == 2


def test_rearming_is_bumpless():
    """Disarm for 1 s under load, re-arm: back within 1 um within 0.1 s; without telling the controller
    and the driver (what they did before), the wound-up integrators take far longer.

    The load (300 N) lies along the film's stiff axis, where the disarmed, passive bearing holds the shaft
    (about 2 um off centre); along the soft axis the open-loop film is unstable (+0.3 rad/s) and a rig
    left without control drifts by centimetres in a second, which no controller undoes in 0.1 s."""
    off, on = 0.5, 1.5

    def run(bumpless):
        r = run_in_process([], 2500, outputs_applied=lambda t: not off <= t < on - 1e-9, bumpless=bumpless,
                           load_start=0.2, load_duration=10.0, load_angle_deg=45.0, load_magnitude=300.0)
        e = np.hypot(r.state[:, 0], r.state[:, 2])
        return r, e, r.time
    r, e, t = run(True)
    assert e[(t >= on - 0.01) & (t < on)].min() > 1.5e-6                 # the shaft had left the band
    assert e[t >= on + 0.1 - 1e-9].max() < 1e-6
    held = (t >= off + 0.01) & (t < on - 1e-9)
    assert np.all(r.pressure_command[held] == 1.5e6)                     # the safe output, not a wound-up one
    _, e_wound, _ = run(False)
    assert e_wound[(t >= on + 0.1 - 1e-9) & (t < on + 0.3)].max() > 1e-6
