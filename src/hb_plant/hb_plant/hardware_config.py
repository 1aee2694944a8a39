"""Parameters of the hardware plant and of the rig emulator, and what they build (no ROS import).

The link and calibration rows are shared: the hardware plant and the emulator (which
plays the I/O target) read the same values from the same YAML, so the two ends agree.
"""

from __future__ import annotations


from hb_core.param_spec import (REALTIME_PARAMETERS, SHARED_PARAMETERS, STALE_PARAMETER, VOLTAGE_LIMIT_PARAMETERS,
                                  ParamSpec)

from hb_plant.config import PLANT_PARAMETERS

HOST_PORT, TARGET_PORT = 50102, 50101

CALIBRATION_PARAMETERS = (
    ParamSpec("displacement_gain", (1.0e-4, 1.0e-4),
              "calibration of the displacement sensors x, y: SI = gain * raw + offset (default: 10 V per mm)",
              "m/raw", low=-1.0e3, high=1.0e3, length=2),
    ParamSpec("displacement_offset", (0.0, 0.0), "offset of the displacement sensors x, y", "m",
              low=-1.0, high=1.0, length=2),
    ParamSpec("pressure_gain", (5.0e5,) * 4,
              "calibration of the recess pressure sensors 1..4 (default: 0..10 V for 0..50 bar)", "Pa/raw",
              low=-1.0e9, high=1.0e9, length=4),
    ParamSpec("pressure_offset", (0.0,) * 4, "offset of the recess pressure sensors 1..4", "Pa",
              low=-1.0e8, high=1.0e8, length=4),
    ParamSpec("load_gain", (100.0, 100.0), "calibration of the load cell channels F_x, F_y", "N/raw",
              low=-1.0e7, high=1.0e7, length=2),
    ParamSpec("load_offset", (0.0, 0.0), "offset of the load cell channels F_x, F_y", "N",
              low=-1.0e6, high=1.0e6, length=2),
)

LINK_PARAMETERS = (
    ParamSpec("link_layout_version", 1,
              "datagram layout of the I/O target link: 1 (CRC-32 only) or 2 (HMAC-SHA256 with the rig's key and "
              "per-connection nonces: what a real rig should use, docs/io_target_protocol.md)", low=1, high=2),
    ParamSpec("link_key_file", "",
              "layout 2: file with the rig's key (hex; only its owner may access it; make_link_key writes one)"),
)
"""The link's layout and key: the same on the hardware plant and the target (the emulator)."""

HARDWARE_PLANT_PARAMETERS = SHARED_PARAMETERS + (
    ParamSpec("target_address", "127.0.0.1",
              "IPv4 address of the I/O target: commands go there, and only datagrams from it are accepted"),
    ParamSpec("target_port", TARGET_PORT, "UDP port on the target that receives the command datagrams",
              low=1, high=65535),
    ParamSpec("target_source_port", TARGET_PORT,
              "UDP source port the target's measurement datagrams must come from (0: any, which activation "
              "refuses unless allow_unpinned_target)", low=0, high=65535),
    ParamSpec("allow_unpinned_target", False,
              "UNSAFE: allow activation with target_source_port 0, so that any process on the target's address "
              "can send measurements"),
    ParamSpec("local_address", "0.0.0.0", "local IPv4 address to receive the measurement datagrams on"),
    ParamSpec("local_port", HOST_PORT, "local UDP port that receives the measurement datagrams", low=1,
              high=65535),
    ParamSpec("link_timeout", 0.02,
              "no accepted datagram for this long (steady clock) = link lost: safe voltages at once, "
              "diagnostics ERROR, node deactivates itself", "s", low=1.0e-3, high=10.0),
    ParamSpec("command_timeout", 0.05,
              "while active, a valve command older than this (steady clock) is stale: safe voltages until a "
              "fresh one arrives", "s", low=1.0e-3, high=10.0),
    STALE_PARAMETER,
    ParamSpec("configure_on_start", False,
              "configure (link open, sensors published, safe voltages out) as soon as the node is up, as "
              "`ros2 lifecycle set /hardware_plant configure` would; arming still takes an explicit activate"),
    ParamSpec("loop_health_gate", True,
              "refuse activation, and trip while active, when the loop is later than the design tolerates; false "
              "is UNSAFE, only for testing the link against a target with no controller behind the host"),
    ParamSpec("loop_health_window", 0.05,
              "while active, more than loop_health_excess_share of the samples of this span with a loop delay "
              "beyond the design's tolerated delay is a late loop: safe voltages, diagnostics ERROR, deactivate "
              "(docs/hardware.md, \"Loop health\")", "s", low=0.005, high=1.0),
    ParamSpec("loop_health_excess_share", 0.5,
              "share of a loop_health_window's samples beyond the tolerated delay that trips the plant", "",
              low=0.01, high=1.0),
    ParamSpec("loop_health_history", 2.0,
              "activation looks back this long: refused unless 99 % of these samples had a tolerated delay "
              "and no window was late", "s", low=0.1, high=60.0),
    *VOLTAGE_LIMIT_PARAMETERS,
    ParamSpec("load_cell", True, "the rig has a load cell: publish /bearing/load from its channels"),
    ParamSpec("publish_velocity", True,
              "publish the estimated velocity in /bearing/state; false leaves it empty (the rig measures "
              "displacement only; the controller then needs state_source: estimated)"),
    ParamSpec("publish_held_voltage", False,
              "publish /rig/held_voltage: for each sample, the voltages the valves hold from it on as the host "
              "tells them (the newest command sent before the sample arrived; NaN while the target holds its own safe "
              "voltages: the host sent safe ones, or the sample's flag bit 1 is clear). For identification "
              "on a loop whose delay varies (commissioning's valve stage); off, the I/O thread does no more work"),
    ParamSpec("velocity_filter_corner", 2000.0,
              "corner of the low-pass on the displacement difference that gives /bearing/state velocity",
              "rad/s", low=1.0, high=1.0e6),
) + LINK_PARAMETERS + CALIBRATION_PARAMETERS + REALTIME_PARAMETERS

FAULTS = ("none", "drop", "delay", "duplicate", "corrupt", "stop", "stuck")
"""Faults the emulator injects on its measurement datagrams (see ``rig_emulator.FaultInjector``)."""

_EMULATOR_PLANT_ROWS = tuple(s for s in PLANT_PARAMETERS if s.name not in
                             {"timing_mode", "lockstep_retry_period", "publish_velocity",
                              *(r.name for r in SHARED_PARAMETERS), *(r.name for r in REALTIME_PARAMETERS)})

RIG_EMULATOR_PARAMETERS = SHARED_PARAMETERS + _EMULATOR_PLANT_ROWS + (
    ParamSpec("host_address", "127.0.0.1", "IPv4 address of the host (the hardware plant)"),
    ParamSpec("host_port", HOST_PORT, "UDP port of the host that receives the measurement datagrams",
              low=1, high=65535),
    ParamSpec("local_address", "127.0.0.1", "local IPv4 address of the emulated target"),
    ParamSpec("local_port", TARGET_PORT, "UDP port of the emulated target that receives the commands",
              low=1, high=65535),
    ParamSpec("command_timeout", 0.02,
              "target watchdog: with no accepted command for this long the target applies its safe voltages",
              "s", low=1.0e-3, high=10.0),
    ParamSpec("load_cell", True, "emulate a load cell (flag and channels in the measurement datagram)"),
    ParamSpec("pacing", "realtime",
              "realtime: steady 1/T loop (a real target); answer: each step waits for the host's command for the "
              "last sample (at most command_timeout), so a host slower than 1/T slows the emulated rig down "
              "instead of seeing it run away", choices=("realtime", "answer")),
    ParamSpec("fault", "none", "fault injected on the measurement datagrams, selectable at run time",
              choices=FAULTS, read_only=False),
    ParamSpec("fault_probability", 1.0, "share of datagrams a drop/duplicate/corrupt fault hits", "",
              low=0.0, high=1.0, read_only=False),
    ParamSpec("fault_delay", 0.005, "extra delay of every datagram under the 'delay' fault", "s",
              low=0.0, high=1.0, read_only=False),
    ParamSpec("fault_channel", 0,
              "raw channel frozen by the 'stuck' fault: 0, 1 displacement x, y; 2..5 pressure 1..4; 6, 7 load",
              low=0, high=7, read_only=False),
    ParamSpec("fault_seed", 0, "seed of the fault generator", low=0, high=2_000_000_000),
) + LINK_PARAMETERS + CALIBRATION_PARAMETERS + REALTIME_PARAMETERS
