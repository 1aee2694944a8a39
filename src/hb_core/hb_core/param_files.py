"""Reading a node's parameter values from ROS 2 parameter YAML files (no ROS import).

The same files the nodes get with ``--params-file`` configure the in-process loop, the
comparison and the design tool, so every side is configured from one source.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import yaml
from ament_index_python.packages import get_package_share_directory

from hb_core.param_spec import ParamSpec, defaults


def node_parameters(files: Sequence[Path], node: str, specs: Sequence[ParamSpec],
                    **overrides: Any) -> dict[str, Any]:
    """The values ``node`` gets from ``files`` (``/**`` then its own section, later files winning).

    Raises:
        ParameterError: a value the table refuses, or an override it does not know.
    """
    known = {s.name for s in specs}
    values: dict[str, Any] = {}
    for f in files:
        doc = yaml.safe_load(Path(f).read_text()) or {}
        for section in ("/**", node, f"/{node}"):
            params = (doc.get(section) or {}).get("ros__parameters", {})
            values.update({k: v for k, v in params.items() if k in known})
    values.update(overrides)
    return defaults(specs, **values)


def config_dir() -> Path:
    """``share/hb_bringup/config`` of the installed workspace: rig.yaml, hardware.yaml, step_load.yaml.

    Raises:
        PackageNotFoundError: hb_bringup is not installed (ament index).
    """
    return Path(get_package_share_directory("hb_bringup")) / "config"


def step_load_files() -> list[Path]:
    """rig.yaml, then step_load.yaml: the paper's step-load experiment (Figure 7), as installed."""
    return [config_dir() / "rig.yaml", config_dir() / "step_load.yaml"]
