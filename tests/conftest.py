"""Shared fixtures of the cross-package tests: one recorded lockstep run of the step-load experiment."""

from __future__ import annotations

import pytest
from hb_experiments.graph_run import run_graph
from hb_experiments.step_load import config_files

STEPS = 1000
"""The paper's 1 s step-load experiment at 1 kHz."""


@pytest.fixture(scope="session")
def step_run(tmp_path_factory):
    """The three rig nodes as processes in lockstep over DDS, recorded to an MCAP bag."""
    out = tmp_path_factory.mktemp("step_run")
    return run_graph(out, config_files(), STEPS, timeout=240.0)
