"""A rig process starting on a machine with zombie Fast DDS shared-memory files (left by processes that died)
removes them before its own participant exists, and says so; files a live process holds stay.

Zombies slowed the three-process rig from 98.6 % of its cycles within the period to 77 % (docs/realtime.md,
"Zombie shared-memory files"). Real files in /dev/shm, a real node process.
"""

from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import time

import pytest
from hb_bringup.config_files import step_load_files
from hb_core.fastdds_shm import SHM_DIR
from hb_experiments.processes import executable, ros_args

OLD = time.time() - 3600
ZOMBIE = ("fastdds_hbtestzombie0001", "fastdds_hbtestzombie0001_el",
          "fastdds_port65011", "fastdds_port65011_el", "sem.fastdds_port65011_mutex")
HELD = ("fastdds_hbtestheldfile01", "fastdds_hbtestheldfile01_el")


@pytest.mark.graph
def test_a_starting_rig_process_removes_zombie_shared_memory_files_and_says_so(tmp_path):
    for name in ZOMBIE + HELD:
        (SHM_DIR / name).write_bytes(b"x")
        os.utime(SHM_DIR / name, (OLD, OLD))
    held = open(SHM_DIR / HELD[1], "ab")
    fcntl.flock(held, fcntl.LOCK_SH)
    node = subprocess.Popen([str(executable("hb_valve_driver", "valve_driver")), *ros_args(step_load_files()[:1])],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=tmp_path)
    try:
        said = next(line for line in node.stderr if "zombie Fast DDS shared-memory" in line or "[FATAL]" in line)
        counts = re.search(r"removed (\d+) zombie Fast DDS shared-memory segments and (\d+) ports", said)
        assert counts and min(int(n) for n in counts.groups()) >= 1, said     # ours, and any a test before left
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
        held.close()
        names = set(os.listdir(SHM_DIR))
        for name in HELD:
            (SHM_DIR / name).unlink(missing_ok=True)
    assert not names & set(ZOMBIE)
    assert set(HELD) <= names
