"""Zombie Fast DDS shared-memory files: found by their unheld locks, removed with their data; live and young
files kept. The last test runs a real participant, so the lock convention is the middleware's, not ours."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time

import pytest

from hb_core.fastdds_shm import SHM_DIR, remove_zombies

OLD = time.time() - 3600


def _files(d, *names: str, old: bool = True) -> None:
    for name in names:
        (d / name).write_bytes(b"x")
        if old:
            os.utime(d / name, (OLD, OLD))


def test_unheld_old_locks_go_with_their_segment_port_and_mutex_the_rest_stays(tmp_path):
    _files(tmp_path, "fastdds_0123456789abcdef", "fastdds_0123456789abcdef_el",          # a zombie segment
           "fastdds_port7411", "fastdds_port7411_el", "sem.fastdds_port7411_mutex",      # a zombie port
           "fastdds_fedcba9876543210", "fastdds_fedcba9876543210_el",                    # held below
           "unrelated_el", "fastdds_short_el")
    _files(tmp_path, "fastdds_aaaaaaaaaaaaaaaa", "fastdds_aaaaaaaaaaaaaaaa_sl", old=False)     # young: starting
    with open(tmp_path / "fastdds_fedcba9876543210_el", "ab") as held:
        fcntl.flock(held, fcntl.LOCK_SH)      # as a live participant holds it
        cleaning = remove_zombies(tmp_path)
    assert (cleaning.zombie_segments, cleaning.zombie_ports, cleaning.kept) == (1, 1, 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fastdds_aaaaaaaaaaaaaaaa", "fastdds_aaaaaaaaaaaaaaaa_sl", "fastdds_fedcba9876543210",
        "fastdds_fedcba9876543210_el", "fastdds_short_el", "unrelated_el"]
    assert remove_zombies(tmp_path, min_age_s=0.0).zombie_segments == 2       # no longer held, nor young


@pytest.mark.graph
def test_a_live_participants_files_are_kept_and_removed_once_it_was_killed():
    before = set(os.listdir(SHM_DIR))
    child = subprocess.Popen([sys.executable, "-c", (
        "import rclpy, sys, time\n"
        "from std_msgs.msg import Float64MultiArray\n"
        "rclpy.init()\n"
        "n = rclpy.create_node('shm_probe')\n"
        "n.create_publisher(Float64MultiArray, 'shm_probe', 10)\n"
        "n.create_subscription(Float64MultiArray, 'shm_probe', lambda m: None, 10)\n"
        "print('up', flush=True)\n"
        "sys.stdin.read()\n")], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline() == "up\n"
        mine = {n for n in set(os.listdir(SHM_DIR)) - before if n.startswith("fastdds_") and n[-3:] in ("_el", "_sl")}
        assert mine, "the participant made no shared-memory files"
        remove_zombies(min_age_s=0.0)
        assert mine <= set(os.listdir(SHM_DIR))        # held: kept
    finally:
        child.kill()
        child.wait()
    cleaning = remove_zombies(min_age_s=0.0)
    assert cleaning.zombie_segments >= 1
    assert not mine & set(os.listdir(SHM_DIR))
