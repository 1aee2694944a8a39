"""The installed parameter files of the rig, as the nodes, runners and tests load them."""

from __future__ import annotations

from pathlib import Path

import yaml
from hb_core.param_files import config_dir, step_load_files
from hb_plant.io_link import free_udp_ports

__all__ = ["config_dir", "hardware_files", "step_load_files"]


def hardware_files(out_dir: Path, plant: dict[str, object] | None = None,
                   emulator: dict[str, object] | None = None) -> list[Path]:
    """rig.yaml, hardware.yaml and a last file (``out_dir/ports.yaml``) giving the hardware plant and the
    rig emulator a pair of free UDP ports of their own (another run's target may hold the shipped ones),
    plus ``plant`` / ``emulator`` parameter overrides."""
    host_port, target_port = free_udp_ports(2)
    out_dir.mkdir(parents=True, exist_ok=True)
    ports = out_dir / "ports.yaml"
    ports.write_text(yaml.safe_dump({
        "hardware_plant": {"ros__parameters": {"local_port": host_port, "target_port": target_port,
                                               "target_source_port": target_port, **(plant or {})}},
        "rig_emulator": {"ros__parameters": {"host_port": host_port, "local_port": target_port,
                                             **(emulator or {})}}}))
    return [config_dir() / "rig.yaml", config_dir() / "hardware.yaml", ports]
