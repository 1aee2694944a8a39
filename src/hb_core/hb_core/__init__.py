"""The rig's logic that needs no ROS: imported by nodes and tools alike, it imports no rclpy and no message package."""
