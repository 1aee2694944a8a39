"""hb_valve_driver: its public modules, named in ``__all__``.

None is imported here, so importing one loads only what it needs.
"""

__all__ = ["command_excitation", "config", "inverse_valve", "valve_driver_node"]
