"""The project's static checks: ruff on every Python file (ruff.toml), mypy on the declared pure modules (mypy.ini)."""

import pytest
import subprocess
import sys
from pathlib import Path

from test_layers import declared_pure, scan

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def pure_cores() -> list[Path]:
    """The files of the pure modules tests/test_layers.py declares (and checks load no ROS)."""
    modules = scan(ROOT / "src")
    return [modules[name].path for name in declared_pure(modules)]


@pytest.mark.slow
def test_the_pure_cores_type_check():
    cores = pure_cores()
    assert ROOT / "src/hb_controller/hb_controller/control_law.py" in cores
    out = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "mypy.ini"), *map(str, cores)],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
