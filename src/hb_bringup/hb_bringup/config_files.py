"""The installed parameter files of the rig, as the nodes, runners and tests load them."""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import get_package_share_directory

__all__ = ["config_dir", "step_load_files"]


def config_dir() -> Path:
    """``share/hb_bringup/config`` of the installed workspace: rig.yaml, hardware.yaml, step_load.yaml."""
    return Path(get_package_share_directory("hb_bringup")) / "config"


def step_load_files() -> list[Path]:
    """rig.yaml, then step_load.yaml: the paper's step-load experiment (Figure 7), as installed."""
    return [config_dir() / "rig.yaml", config_dir() / "step_load.yaml"]
