"""Time from exec to a rig node's first /diagnostics report, this build against a baseline in the same run.

    python bench/startup_time.py [--runs N] [--baseline SRC]

A probe node in this process subscribes to /diagnostics; each run starts one node
(``--ros-args --params-file rig.yaml``) and measures the wall time from just before the
exec to the probe receiving that node's first report, then stops it with SIGINT. This
build runs its installed executable (``hb_common.entry``); ``--baseline SRC`` (a source
tree of another version, e.g. ``git worktree add /tmp/base bd6fac0``) runs the same
node's ``main`` from SRC's Python packages (``python -c``, PYTHONPATH first), with this
build's interfaces and config, so only the Python code differs. Runs alternate between
the two versions. Prints, per node and version, the median and the maximum (s), and the
load average before and after.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hb_bringup.config_files import step_load_files
from hb_common import qos, topics
from hb_experiments.processes import executable, ros_args

NODES = {"sim_plant": ("hb_plant", "hb_plant.sim_plant_node"),
         "hardware_plant": ("hb_plant", "hb_plant.hardware_plant_node"),
         "sfc_controller": ("hb_controller", "hb_controller.sfc_controller_node"),
         "valve_driver": ("hb_valve_driver", "hb_valve_driver.valve_driver_node")}
TIMEOUT = 60.0


def command(name: str, baseline: Path | None) -> tuple[list[str], dict[str, str]]:
    """The command line and environment that start ``name`` in this build or from ``baseline``'s sources."""
    package, module = NODES[name]
    args = ros_args(step_load_files()[:1])
    env = dict(os.environ)
    if baseline is None:
        return [str(executable(package, name)), *args], env
    paths = [str(p) for p in sorted((baseline / "src").iterdir()) if (p / p.name / "__init__.py").exists()]
    env["PYTHONPATH"] = os.pathsep.join([*paths, env.get("PYTHONPATH", "")])
    return [sys.executable, "-c", f"import sys; from {module} import main; sys.exit(main())", *args], env


def time_to_first_report(node: rclpy.node.Node, executor, seen: set[str], name: str,
                         baseline: Path | None) -> float:
    """Seconds from exec to the probe receiving ``name``'s first /diagnostics report."""
    cmd, env = command(name, baseline)
    seen.discard(f"/{name}")
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        while f"/{name}" not in seen:
            executor.spin_once(timeout_sec=0.005)
            if proc.poll() is not None:
                raise RuntimeError(f"{name} ended with status {proc.returncode}")
            if time.monotonic() - t0 > TIMEOUT:
                raise RuntimeError(f"{name}: no report within {TIMEOUT} s")
        return time.monotonic() - t0
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="starts per node and version")
    parser.add_argument("--baseline", type=Path, help="source tree of the version to compare with")
    parser.add_argument("--nodes", default=",".join(NODES), help="comma-separated nodes")
    options = parser.parse_args()
    versions: list[tuple[str, Path | None]] = [("this build", None)]
    if options.baseline is not None:
        versions.append((f"baseline {options.baseline}", options.baseline))
    rclpy.init()
    node = rclpy.create_node("startup_probe")
    seen: set[str] = set()
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: seen.update(s.name for s in m.status),
                             qos.DIAGNOSTICS)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores")
    try:
        for name in options.nodes.split(","):
            times: dict[str, list[float]] = {label: [] for label, _ in versions}
            for _ in range(options.runs):
                for label, base in versions:
                    times[label].append(time_to_first_report(node, executor, seen, name, base))
            for label, t in times.items():
                print(f"{name:15s} {label:40s} exec -> first /diagnostics: median {statistics.median(t):.3f} s, "
                      f"max {max(t):.3f} s ({len(t)} runs)", flush=True)
    finally:
        node.destroy_node()
        executor.shutdown()
        rclpy.shutdown()
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
