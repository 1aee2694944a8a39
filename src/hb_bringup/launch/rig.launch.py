"""The rig graph: plant, controller and valve driver, with rig.yaml.

    ros2 launch hb_bringup rig.launch.py                       # simulated rig, lockstep
    ros2 launch hb_bringup rig.launch.py timing_mode:=realtime
    ros2 launch hb_bringup rig.launch.py params_file:=/path/to/my_rig.yaml
    ros2 launch hb_bringup rig.launch.py plant:=hardware                  # I/O target driver + rig emulator
    ros2 launch hb_bringup rig.launch.py plant:=hardware emulator:=false   # the real rig
    ros2 launch hb_bringup rig.launch.py composed:=true timing_mode:=realtime   # one process, one executor
    ros2 launch hb_bringup rig.launch.py plant:=hardware composed:=false       # one process per node
    ros2 launch hb_bringup rig.launch.py console:=true     # plus the Foxglove console on ws://localhost:8765
    ros2 launch hb_bringup rig.launch.py plant:=hardware commissioned:=runs/<run>/commissioned.yaml

commissioned:= is the file ``ros2 run hb_experiments commission`` wrote for this rig (the valve
driver's model of each valve, the controller's design): given to the controller and the valve driver
after the other parameter files (docs/commissioning.md).

In lockstep the plant owns /clock and the other nodes run on simulated time.
With plant:=hardware everything runs on wall time (real time); the hardware plant is
configured at start (link open, sensors published, outputs safe) and drives the valves
only after an explicit `ros2 lifecycle set /hardware_plant activate`.
With composed:=true the rig nodes (not the emulator, which plays the other machine) run
in one process with one executor (`ros2 run hb_bringup rig_container --nodes ...`):
same node names, parameters, services and topics, without the hops between processes.

plant:=hardware defaults to the deployment that holds the shaft against a target that never
waits (docs/realtime.md): composed, and the nodes' real-time threads at SCHED_FIFO
``thread_priority`` 50 (also with composed:=false). Without the privilege the nodes run at
normal priority, say so in the log and on /diagnostics, and the hardware plant's loop-health
gate refuses to arm if the loop is then too late for the design (docs/hardware.md).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node


def _container(rig, parameters):
    """composed:=true: the rig nodes ``rig`` (executable names) as one rig_container process."""
    # no name=: launch_ros would remap every node of the process to it
    return Node(package="hb_bringup", executable="rig_container", output="screen",
                arguments=["--nodes", ",".join(rig)], parameters=parameters)


HARDWARE_PRIORITY = 50
"""SCHED_FIFO priority of the rig nodes' real-time threads with plant:=hardware (thread_priority:=auto)."""


def _composed(context):
    """composed:=auto is true for the hardware plant (the deployment that holds), false for the simulated one."""
    value = LaunchConfiguration("composed").perform(context)
    return value == "true" or (value == "auto" and LaunchConfiguration("plant").perform(context) == "hardware")


def _timing(context):
    """The rig nodes' real-time settings: thread_priority:=auto is HARDWARE_PRIORITY with plant:=hardware."""
    value = LaunchConfiguration("thread_priority").perform(context)
    hardware = LaunchConfiguration("plant").perform(context) == "hardware"
    priority = (HARDWARE_PRIORITY if hardware else 0) if value == "auto" else int(value)
    return {"thread_priority": priority} if priority else {}


def _commissioned(context):
    """commissioned:=<file>: [that file] (after the other parameter files), else []."""
    path = LaunchConfiguration("commissioned").perform(context)
    return [path] if path else []


def _hardware_nodes(context, params_file):
    hardware_file = LaunchConfiguration("hardware_params_file").perform(context)
    files = [params_file, hardware_file]
    rig = [*files, *_commissioned(context)]
    timing = _timing(context)
    emulator = ([Node(package="hb_plant", executable="rig_emulator", name="rig_emulator", output="screen",
                      parameters=[*files, timing])] if LaunchConfiguration("emulator").perform(context) == "true"
                else [])
    # configured at start (link open, sensors published, outputs safe); activate by hand
    start = {"configure_on_start": True}
    if _composed(context):
        return emulator + [_container(("hardware_plant", "sfc_controller", "valve_driver"),
                                      [*rig, {"use_sim_time": False}, timing, start])]
    plant = LifecycleNode(package="hb_plant", executable="hardware_plant", name="hardware_plant", namespace="",
                          output="screen", parameters=[*files, timing, start])
    return [
        plant, *emulator,
        Node(package="hb_controller", executable="sfc_controller", name="sfc_controller", output="screen",
             parameters=[params_file, *_commissioned(context), {"use_sim_time": False}, timing]),
        Node(package="hb_valve_driver", executable="valve_driver", name="valve_driver", output="screen",
             parameters=[params_file, *_commissioned(context), {"use_sim_time": False}, timing]),
    ]


def _console(context, params_file):
    """console:=true: the Foxglove console (docs/console.md) beside the graph, in its own process."""
    if LaunchConfiguration("console").perform(context) != "true":
        return []
    hardware = LaunchConfiguration("plant").perform(context) == "hardware"
    lockstep = not hardware and LaunchConfiguration("timing_mode").perform(context) == "lockstep"
    start = "/rig_emulator/start" if hardware else "/sim_plant/start"
    return [Node(package="hb_console", executable="foxglove_server", name="hb_console", output="screen",
                 parameters=[params_file, {"use_sim_time": lockstep, "start_service": start,
                                           "port": int(LaunchConfiguration("console_port").perform(context))}])]


def _nodes(context):
    params_file = LaunchConfiguration("params_file").perform(context)
    return _rig_nodes(context, params_file) + _console(context, params_file)


def _rig_nodes(context, params_file):
    if LaunchConfiguration("plant").perform(context) == "hardware":
        return _hardware_nodes(context, params_file)
    mode = LaunchConfiguration("timing_mode").perform(context)
    sim_time = {"use_sim_time": mode == "lockstep"}
    if _composed(context):
        # one parameter set for the three: use_sim_time is for controller and driver; the plant
        # owns /clock and reads no time from it (its node section in a YAML file may still set it)
        return [_container(("sim_plant", "sfc_controller", "valve_driver"),
                           [params_file, {"timing_mode": mode}, sim_time])]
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
    hardware_params = os.path.join(get_package_share_directory("hb_bringup"), "config", "hardware.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params, description="rig parameter YAML"),
        DeclareLaunchArgument("timing_mode", default_value="lockstep", description="lockstep | realtime"),
        DeclareLaunchArgument("plant", default_value="sim", choices=["sim", "hardware"],
                              description="sim: sim_plant; hardware: hardware_plant (I/O target over UDP), real time"),
        DeclareLaunchArgument("emulator", default_value="true", choices=["true", "false"],
                              description="plant:=hardware: also start rig_emulator as the I/O target on loopback"),
        DeclareLaunchArgument("composed", default_value="auto", choices=["auto", "true", "false"],
                              description="true: the rig nodes in one process, one executor (rig_container); "
                                          "auto: true with plant:=hardware, false with plant:=sim"),
        DeclareLaunchArgument("thread_priority", default_value="auto",
                              description="SCHED_FIFO priority of the rig nodes' real-time threads (0: normal "
                                          f"scheduling); auto: {HARDWARE_PRIORITY} with plant:=hardware, 0 with sim"),
        DeclareLaunchArgument("hardware_params_file", default_value=hardware_params,
                              description="plant:=hardware: link and calibration YAML (after params_file)"),
        DeclareLaunchArgument("commissioned", default_value="",
                              description="plant:=hardware: commissioned.yaml of `ros2 run hb_experiments commission` "
                                          "(the valve models and the design for this rig), after the other files"),
        DeclareLaunchArgument("console", default_value="false", choices=["true", "false"],
                              description="true: also start the Foxglove console (hb_console foxglove_server)"),
        DeclareLaunchArgument("console_port", default_value="8765", description="console:=true: its TCP port"),
        OpaqueFunction(function=_nodes),
    ])
