"""The rig graph: plant, controller and valve driver, with rig.yaml.

    ros2 launch hb_bringup rig.launch.py                       # simulated rig, lockstep
    ros2 launch hb_bringup rig.launch.py timing_mode:=realtime
    ros2 launch hb_bringup rig.launch.py params_file:=/path/to/my_rig.yaml

In lockstep the plant owns /clock and the other nodes run on simulated time.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    params_file = LaunchConfiguration("params_file").perform(context)
    mode = LaunchConfiguration("timing_mode").perform(context)
    sim_time = {"use_sim_time": mode == "lockstep"}
    return [
        Node(package="hb_plant", executable="sim_plant", name="sim_plant", output="screen",
             parameters=[params_file, {"timing_mode": mode}]),
        Node(package="hb_controller", executable="sfc_controller", name="sfc_controller", output="screen",
             parameters=[params_file, sim_time]),
        Node(package="hb_valve_driver", executable="valve_driver", name="valve_driver", output="screen",
             parameters=[params_file, sim_time]),
    ]


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("hb_bringup"), "config", "rig.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params, description="rig parameter YAML"),
        DeclareLaunchArgument("timing_mode", default_value="lockstep", description="lockstep | realtime"),
        OpaqueFunction(function=_nodes),
    ])
