"""hb_common: its public modules, named in ``__all__``.

None is imported here, so importing one loads only what it needs.
"""

__all__ = ["applied_output_subscription", "clock", "diagnostics", "entry", "in_process", "messages",
           "node_main", "params", "qos", "readiness", "testing", "topics"]
