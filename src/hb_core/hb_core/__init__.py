"""The rig's logic that needs no ROS: imported by nodes and tools alike, it imports no rclpy and no message package."""

# the public modules; none is imported here, so importing one loads only what it needs
__all__ = ["applied_output", "cpu_steal", "domain_lease", "freshness", "latency", "output_gate",
           "param_files", "param_spec", "realtime", "replies", "rig_parameters", "run_span"]
