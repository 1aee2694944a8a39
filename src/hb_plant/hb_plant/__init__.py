"""hb_plant: its public modules, named in ``__all__``.

None is imported here, so importing one loads only what it needs.
"""

__all__ = ["calibration", "command_delay", "config", "hardware_config", "hardware_plant_node", "io_layout",
           "io_link", "link_key", "loop_health", "rig_emulator", "rig_emulator_node", "sim_plant_node",
           "simulator", "target_session", "timing", "velocity_estimate"]
