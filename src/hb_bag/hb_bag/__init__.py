"""hb_bag: the rig's rosbag2 bags (MCAP, metadata v9), without ROS in the core.

Public API: write and read bags (``BagWriter``, ``read_series``), replay grouping
(``load_recording``), recovery of a cut-off bag (``recover_bag``), the recorder's QoS
choice (``matching_qos``). The recorder and replay nodes live in ``recorder_node`` and
``replay_node`` and are not imported here (they need rclpy).
"""

from __future__ import annotations

from hb_bag.bag import (COMMAND, LOAD, PRESSURE, STATE, VOLTAGE, BagError, BagWriter, Series, read_series,
                        rig_typestore, unique_by_stamp)
from hb_bag.recording import OfferedQos, matching_qos
from hb_bag.recovery import Recovery, recover_bag
from hb_bag.replay import Recording, ReplayStep, load_recording

__all__ = ["COMMAND", "LOAD", "PRESSURE", "STATE", "VOLTAGE", "BagError", "BagWriter", "OfferedQos", "Recording",
           "Recovery", "ReplayStep", "Series", "load_recording", "matching_qos", "read_series", "recover_bag",
           "rig_typestore", "unique_by_stamp"]
