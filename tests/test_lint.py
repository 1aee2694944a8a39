"""The project's static checks: ruff on every Python file (ruff.toml), mypy on the pure cores (mypy.ini)."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ROS_MODULES = ("rclpy", "launch", "launch_ros", "hb_msgs", "rcl_interfaces", "diagnostic_msgs", "lifecycle_msgs",
               "std_srvs", "rosgraph_msgs", "builtin_interfaces")
"""Modules only a node needs; a core imports none of them."""
RUNNER_PACKAGES = ("hb_experiments", "hb_bringup")


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def pure_cores() -> list[Path]:
    """Every module that imports no ROS runtime module, outside the runner packages (which start processes)."""
    return [p for p in sorted(ROOT.glob("src/hb_*/hb_*/*.py"))
            if p.name != "__init__.py" and p.parts[-3] not in RUNNER_PACKAGES and not _imports(p) & set(ROS_MODULES)]


def test_the_pure_cores_type_check():
    cores = pure_cores()
    assert len(cores) > 40 and not any(p.name.endswith("_node.py") for p in cores), [p.name for p in cores]
    out = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "mypy.ini"), *map(str, cores)],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
