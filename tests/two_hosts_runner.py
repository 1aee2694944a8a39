"""The control host's side of tests/test_two_hosts.py: run inside the control computer's network namespace.

    python tests/two_hosts_runner.py lockstep|link OUT_DIR PLANT_NAMESPACE PLANT_INTERFACE

Starts the rig with RigGraph from here (controller, valve driver and the runner's recorder on this
host); the plant's nodes get ``ip netns exec PLANT_NAMESPACE`` before their command: the plant
computer. ``lockstep``: the step experiment, sim_plant on the plant host; ``link``: the hardware
path in real time (rig_emulator and hardware_plant on the plant host, controller and valve driver
composed on this one) with the link between the hosts (PLANT_INTERFACE) down for 300 ms.
Prints one JSON line: what the test checks.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

from hb_bringup.config_files import step_load_files
from hb_experiments.fault_run import LINK_PULLED, run_fault
from hb_experiments.graph_run import RigGraph

STEPS = 1000


def main() -> None:
    mode, out, plant_ns, plant_if = sys.argv[1], Path(sys.argv[2]), sys.argv[3], sys.argv[4]
    on_plant_host = ["ip", "netns", "exec", plant_ns]
    if mode == "lockstep":
        with RigGraph(out, step_load_files(), node_prefix={"sim_plant": on_plant_host}, timeout=240.0) as graph:
            graph.start()
            result = graph.wait_complete(STEPS)
        print(json.dumps({"bag": str(result.bag), "counts": result.counts}))
        return

    def set_link(up: bool) -> None:
        subprocess.run(["ip", "-n", plant_ns, "link", "set", plant_if, "up" if up else "down"], check=True)
    # the control host runs controller and valve driver composed (the recommended deployment: one
    # process closes 1 kHz, four separate ones on two cores do not, docs/realtime.md)
    r = run_fault(out, LINK_PULLED, composed=True,
                  node_prefix={"rig_emulator": on_plant_host, "hardware_plant": on_plant_host}, set_link=set_link)
    fields = dataclasses.asdict(r)
    fields["case"] = r.case.name
    print(json.dumps(fields))


if __name__ == "__main__":
    main()
