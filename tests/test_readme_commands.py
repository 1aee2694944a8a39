"""The README's two commands, as written: `make demo` runs the simulated rig's experiment to a recorded bag,
a figure and metrics; `make test` is this suite's runner."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from mcap_reading import mcap_messages

pytestmark = pytest.mark.graph     # `make demo` starts node processes over DDS

ROOT = Path(__file__).resolve().parents[1]
STEPS = 1000
"""the demo's steps (1 ms each): every rig topic holds one message per step and the initial one"""
RIG = ("/bearing/state", "/bearing/load", "/bearing/recess_pressure", "/controller/pressure_command",
       "/valve/voltage_command", "/clock")


def readme_commands() -> list[str]:
    """The commands of the README's "Two commands" block, comments stripped."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Two commands", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block is not None, "no bash block under '## Two commands'"
    return [line.split("#", 1)[0].strip() for line in block.group(1).splitlines() if line.strip()]


def test_the_readme_names_exactly_the_two_commands():
    assert readme_commands() == ["make demo", "make test"]


def test_make_test_runs_this_suites_runner():
    """`make test` (dry run: it would run this suite again) sets up and then runs scripts/run_tests.sh."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MAKE")}     # as from a shell, not from make
    dry = subprocess.run(["make", "--no-print-directory", "-n", "test"], cwd=ROOT, env=env, capture_output=True,
                         text=True, check=True).stdout
    assert dry.splitlines() == ["bash scripts/setup.sh", "bash scripts/run_tests.sh"], dry


def test_make_demo_as_written_records_the_experiment_and_reports_it():
    command = readme_commands()[0].split()
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}     # a new shell: the demo leases one
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    # printed relative to the repository when under it (an absolute path stays absolute: ROOT / "/x" is "/x")
    found = {key: ROOT / value for key, value in re.findall(r"^(bag|plot|metrics): +(\S+)$", done.stdout, re.M)}
    assert set(found) == {"bag", "plot", "metrics"}, done.stdout
    run_folder = found["bag"].parent
    try:
        assert run_folder.parent == ROOT / "runs", run_folder
        assert found["plot"].stat().st_size > 0 and found["plot"].parent == run_folder
        metrics = json.loads(found["metrics"].read_text())
        assert 0.0 < metrics["peak_eccentricity_m"] < 50e-6, metrics     # the step held, not run away
        messages = mcap_messages(found["bag"])
        for topic in RIG:
            assert len(messages[topic]) == STEPS + 1, (topic, len(messages[topic]))
    finally:
        shutil.rmtree(run_folder, ignore_errors=True)     # the user's runs/ keeps only the user's runs
