"""The rig's topic names: the one place they are spelled (REP 144).

Rig topics are relative, so a launch file can push the whole graph into a namespace
(one per rig); in the root namespace they resolve to the absolute names below.
"""

STATE = "bearing/state"
"""hb_msgs/ShaftState, published by the plant each control period."""
RECESS_PRESSURE = "bearing/recess_pressure"
"""hb_msgs/RecessPressure, measured, published by the plant."""
LOAD = "bearing/load"
"""hb_msgs/BearingLoad, the applied (measured) load, published by the plant."""
PRESSURE_COMMAND = "controller/pressure_command"
"""hb_msgs/RecessPressure, commanded, published by the controller."""
VOLTAGE_COMMAND = "valve/voltage_command"
"""hb_msgs/ValveVoltage, published by the valve driver."""
CLOCK = "/clock"
"""rosgraph_msgs/Clock, owned by the plant in lockstep mode."""
DIAGNOSTICS = "/diagnostics"
"""diagnostic_msgs/DiagnosticArray, every node."""

RIG_TOPICS = (STATE, RECESS_PRESSURE, LOAD, PRESSURE_COMMAND, VOLTAGE_COMMAND)

HELD_VOLTAGE = "rig/held_voltage"
"""hb_msgs/HeldVoltage, stamped as the sample it belongs to, with the target's sample counter: the voltages the
valves hold from that sample on, as the hardware plant tells them (``hb_plant.sent_commands``); NaN while the
target applies its safe voltages. Published only with ``publish_held_voltage`` (identification)."""

OUTPUTS_APPLIED = "rig/outputs_applied"
"""std_msgs/Bool, latched: whether the rig applies the valve commands (the hardware plant's
armed state). Controller and valve driver hold their integrators and filters on the
applied (safe) output while it is false; with no publisher (the sim plant) outputs are applied."""

TOLERATED_DELAY = "controller/tolerated_delay"
"""std_msgs/UInt32, latched: the largest command delay (samples) at which the controller's active design
stays stable over the uncertainty set (its ``tolerated_delay``). The hardware plant's loop-health gate
compares the loop's measured delay with it (docs/hardware.md, "Loop health")."""
