"""hb_controller: its public modules, named in ``__all__``.

None is imported here, so importing one loads only what it needs.
"""

__all__ = ["allocation", "config", "control_law", "design", "design_models", "design_tool", "estimator",
           "pairing", "sfc_controller_node"]
