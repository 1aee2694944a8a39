"""The console's parameters (no ROS import)."""

from __future__ import annotations

from hb_core.param_spec import ParamSpec
from hb_common.topics import DIAGNOSTICS, OUTPUTS_APPLIED

CONSOLE_PARAMETERS = (
    ParamSpec("host", "127.0.0.1", "address the Foxglove WebSocket server listens on (0.0.0.0: every interface)"),
    ParamSpec("port", 8765, "TCP port of the Foxglove WebSocket server (0: any free port, reported on /diagnostics)",
              low=0, high=65535),
    ParamSpec("rate_limit", 100.0, "most messages a second sent per topic (1 kHz topics are decimated to this); "
              "0: every message", "Hz", low=0.0, high=1.0e5),
    ParamSpec("topic_rate_limits", (f"{DIAGNOSTICS}:0", f"/{OUTPUTS_APPLIED}:0"),
              "per-topic exceptions to rate_limit, 'topic:Hz' (0: every message); diagnostics come one node at a "
              "time and are never decimated"),
    ParamSpec("queue_capacity", 1000, "messages waiting for the sending thread; when full, the oldest is dropped "
              "and counted (a slow client never slows the graph)", "messages", low=1, high=1000000),
    ParamSpec("parameter_nodes", ("/sfc_controller", "/valve_driver", "/sim_plant", "/hardware_plant",
                                  "/rig_emulator"),
              "nodes whose parameters the console shows and sets (through their own parameter services); "
              "absent ones are skipped"),
    ParamSpec("start_service", "/sim_plant/start",
              "the driver's ~/start (std_srvs/Trigger) the start_run action calls (/rig_emulator/start with "
              "plant:=hardware)"),
    ParamSpec("hardware_plant", "/hardware_plant", "the lifecycle node the configure/activate/deactivate/stop "
              "actions address"),
    ParamSpec("commission_params_file", "",
              "the rig's parameter file the commission button runs the commissioning with (after the shipped "
              "rig.yaml and hardware.yaml; empty: those alone)"),
    ParamSpec("commission_runs_dir", "runs", "folder the commission button's run folders and logs go in"),
    ParamSpec("service_timeout", 5.0, "how long an action or a parameter request waits for the rig node's answer",
              "s", low=0.1, high=120.0),
)
