"""The simulated plant's parameters, and the simulator they describe (no ROS import).

The node declares ``PLANT_PARAMETERS``; ``simulator_from_parameters`` turns the values
into a ``BearingSimulator``. Tests and benchmarks build the very same simulator from
the same values, which is what lets a lockstep run over DDS be compared with an
in-process one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Mapping

from hb_core.param_spec import (FILM_PARAMETERS, REALTIME_PARAMETERS, SHARED_PARAMETERS, VALVE_SPREAD_PARAMETERS,
                                   ParamSpec)
from hb_core.rig_parameters import (bearing_from_parameters, parameter_names, valve_from_parameters,
                                      valves_from_parameters)
from hb_model.load_profiles import LOAD_PROFILES, LoadProfile, LoadSettings, StepLoad, make_load_profile
from hb_model.units import deg_to_rad, rpm_to_rad_per_s

from hb_plant.command_delay import MAX_COMMAND_DELAY

if TYPE_CHECKING:   # the simulator (scipy) only for those who build one: not the hardware plant's start-up
    from hb_plant.simulator import BearingSimulator

TIMING_MODES = ("lockstep", "realtime")
_STEP = StepLoad()

PLANT_PARAMETERS = SHARED_PARAMETERS + FILM_PARAMETERS + (
    ParamSpec("timing_mode", "lockstep",
              "lockstep: own /clock and advance step k only when the voltage for step k has arrived; "
              "realtime: integrate on a steady 1/T loop holding the latest voltages", choices=TIMING_MODES),
    ParamSpec("realtime_loop", "thread",
              "realtime: where the 1/T cycle runs. thread: a loop thread of its own with absolute deadlines "
              "(time.sleep); composed, the whole chain (controller, driver, back to the plant) runs in it, handed "
              "over in process, and far fewer deadlines are missed than with 'executor' (docs/realtime.md); "
              "executor: a steady-clock timer of the executor", choices=("executor", "thread")),
    ParamSpec("duration", 0.0, "simulated time after which the plant stops stepping (0: run until stopped)",
              "s", low=0.0, high=1.0e6),
    ParamSpec("wait_for_start", False,
              "wait for a call of the ~/start service (std_srvs/Trigger) before step 0; the experiment "
              "runner uses it to start only once every link of the graph is matched"),
    ParamSpec("lockstep_retry_period", 0.5,
              "lockstep: wall time after which the current step's messages are sent again if no voltage "
              "came back (covers a link not yet matched at start-up; receivers answer repeats from cache)",
              "s", low=0.01, high=60.0),
    ParamSpec("lockstep_steps_per_task", 10,
              "lockstep, composed (the answer comes back inside the plant's publish): steps run back to back in one "
              "executor task before the executor's other work (diagnostics, services, the nodes' /clock "
              "subscriptions) gets its turn; 1 yields after every step. The other nodes' clocks then lag the "
              "plant's by up to this many periods between turns; with no /clock reader outside the process, "
              "/clock goes out once per batch", "steps", low=1, high=1000),
    ParamSpec("load_profile", "step", "external load profile", choices=tuple(LOAD_PROFILES)),
    ParamSpec("load_magnitude", _STEP.magnitude, "load magnitude W ('prbs': of each component)", "N",
              low=0.0, high=1.0e5),
    ParamSpec("load_angle_deg", 35.0, "load angle theta from +x (converted to rad at start-up)", "deg",
              low=-360.0, high=360.0),
    ParamSpec("load_start", _STEP.start, "time the load is applied", "s", low=0.0, high=1.0e6),
    ParamSpec("load_duration", _STEP.duration, "how long the load is applied", "s", low=0.0, high=1.0e6),
    ParamSpec("load_frequency", 10.0,
              "'rotating': rotation frequency of the load; 'milling': tooth-passing frequency (teeth x rev/s); "
              "'prbs': bit rate of the two PRBS force components (+-load_magnitude each)",
              "Hz", low=0.0, high=1.0e4),
    ParamSpec("load_duty_cycle", 0.3, "'milling': fraction of each tooth period during which the tooth cuts",
              low=0.01, high=1.0),
    ParamSpec("unbalance_mass_eccentricity", 1.0e-3,
              "'unbalance': m e of the rotating unbalance; the load is m e omega^2", "kg m", low=0.0, high=10.0),
    ParamSpec("shaft_speed_rpm", 3000.0, "'unbalance': shaft speed (converted to rad/s at start-up)", "rpm",
              low=0.0, high=1.0e5),
    ParamSpec("noise_displacement_std", 0.0, "displacement sensor noise, standard deviation", "m",
              low=0.0, high=1.0e-3),
    ParamSpec("noise_velocity_std", 0.0, "velocity sensor noise, standard deviation", "m/s", low=0.0, high=1.0),
    ParamSpec("noise_pressure_std", 0.0, "pressure sensor noise, standard deviation", "Pa", low=0.0, high=1.0e6),
    ParamSpec("noise_seed", 0, "seed of the sensor-noise generator", low=0, high=2_000_000_000),
    ParamSpec("publish_velocity", True,
              "publish the shaft velocity in /bearing/state; false leaves it empty, as on the real rig, "
              "whose sensors measure displacement only (the controller then needs state_source: estimated)"),
    ParamSpec("load_file", "", "load table of the 'recorded' profile: CSV t_s,W_N,theta_rad "
                               "(hb_bag export_load writes one from a bag)"),
    ParamSpec("command_delay", 1,
              "samples from the sample a command answers to the first step it acts on, in lockstep (sim_plant) "
              "and pacing answer (rig_emulator); 1 is the real rig's (the command arrives after its sample and "
              "acts from the next), 0 the idealised loop; in real time a command always acts from the first "
              "sample after it arrives", "samples", low=0, high=MAX_COMMAND_DELAY),
) + VALVE_SPREAD_PARAMETERS + REALTIME_PARAMETERS


def effective_command_delay(p: Mapping[str, Any]) -> int:
    """The plant's command delay (samples): ``command_delay`` when the plant waits for each command
    (lockstep, pacing answer); 1 in real time, where a command acts from the first sample after it arrives."""
    waits = p.get("timing_mode") == "lockstep" or p.get("pacing") == "answer"
    return int(p["command_delay"]) if waits else 1


def simulator_from_parameters(p: Mapping[str, Any], wrap_load: Callable[[LoadProfile], LoadProfile] | None = None,
                              command_delay: int | None = None) -> BearingSimulator:
    """Build the simulator the plant parameters ``p`` describe (``wrap_load`` wraps the load profile;
    ``command_delay`` overrides ``effective_command_delay(p)``).

    Raises:
        ParameterError: a value the model refuses (e.g. a bias outside [0, P_s]).
    """
    bearing = bearing_from_parameters(p)
    valve = valve_from_parameters(p)
    with parameter_names(p, {"speed": "shaft_speed_rpm"}):     # the core works in rad/s
        load = make_load_profile(p["load_profile"], LoadSettings(
            magnitude=p["load_magnitude"], angle=deg_to_rad(p["load_angle_deg"]), start=p["load_start"],
            duration=p["load_duration"], frequency=p["load_frequency"], duty_cycle=p["load_duty_cycle"],
            mass_eccentricity=p["unbalance_mass_eccentricity"], shaft_speed=rpm_to_rad_per_s(p["shaft_speed_rpm"]),
            load_file=p["load_file"]))
    if wrap_load is not None:
        load = wrap_load(load)
    from hb_plant.simulator import BearingSimulator, SensorNoise
    noise = SensorNoise(displacement=p["noise_displacement_std"], velocity=p["noise_velocity_std"],
                        pressure=p["noise_pressure_std"], seed=p["noise_seed"])
    return BearingSimulator(p["control_period"], p["bias_pressure"], bearing=bearing, valve=valve,
                            load=load, noise=noise, valves=valves_from_parameters(p),
                            command_delay=effective_command_delay(p) if command_delay is None else command_delay)


def step_count(p: Mapping[str, Any]) -> int:
    """Number of steps N in ``duration`` (0: unbounded)."""
    return round(p["duration"] / p["control_period"])
