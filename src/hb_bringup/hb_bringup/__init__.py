"""hb_bringup: its public modules, named in ``__all__``.

None is imported here, so importing one loads only what it needs.
"""

__all__ = ["config_files", "rig_container"]
