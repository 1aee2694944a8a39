"""hbrig's physics: the bearing of paper Eq. 1-8 / Table 1 and the valve of Eq. 12.

Pure Python (numpy, scipy, python-control); no ROS imports, so it runs in tests,
benchmarks and notebooks unchanged.
"""

# the public modules; none is imported here, so importing one loads only what it needs
__all__ = ["bearing", "errors", "limits", "load_profiles", "prbs", "sampling", "shaft_and_valves", "uncertainty",
           "units", "valve"]
