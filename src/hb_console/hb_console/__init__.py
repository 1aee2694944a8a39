"""hb_console: the rig live in the Foxglove app, without ROS in the core.

Public API: the ros2msg schema text of a message type (``schema_text``), the console's rate
limits and send queue (``parse_rate_limits``, ``RateLimiter``, ``SendQueue``), the mapping of
ROS parameters (``to_ros``, ``from_ros``, ``split_name``), the operator actions
(``CONSOLE_SERVICES``, ``ACTIONS``) and the console's parameters (``CONSOLE_PARAMETERS``). The
layout lives in ``hb_console.layout`` and the node in ``console_node`` (foxglove-sdk, rclpy);
neither is imported here.
"""

from __future__ import annotations

from hb_console.config import CONSOLE_PARAMETERS
from hb_console.parameters import ConversionError, foxglove_name, from_ros, split_name, to_ros
from hb_console.rate import RateLimiter, SendQueue, parse_rate_limits
from hb_console.schema import SchemaError, installed_schema_text, schema_text
from hb_console.services import ACTIONS, CONSOLE_NODE, CONSOLE_SERVICES

__all__ = ["ACTIONS", "CONSOLE_NODE", "CONSOLE_PARAMETERS", "CONSOLE_SERVICES", "ConversionError", "RateLimiter",
           "SchemaError", "SendQueue", "foxglove_name", "from_ros", "installed_schema_text", "parse_rate_limits",
           "schema_text", "split_name", "to_ros"]
