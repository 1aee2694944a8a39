"""The test session's ROS domain: one of its own, before anything starts rclpy or a node process.

At the repository root so that every test path gets it (``tests/`` and ``src/*/test``).
Without ``ROS_DOMAIN_ID`` the session leases a free domain (``hb_experiments.graph_run.
private_domain``) and puts it in ``os.environ``, which every node process a test starts
inherits; with one, it is kept. When graph tests were collected, the domain is listened to
once for another graph first: the session stops with the message if one is there.
"""

from __future__ import annotations

import os
import sys

import pytest

from hb_experiments.graph_run import DOMAIN_VARIABLE, RunFailed, explicit_domain, private_domain, run_domain


_leased = False
"""Whether this session leased its domain (else ROS_DOMAIN_ID was set)."""


def pytest_configure(config: pytest.Config) -> None:
    global _leased
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        _leased = explicit_domain(os.environ) is None
        if _leased:
            os.environ[DOMAIN_VARIABLE] = str(private_domain(check=False))
    except (ValueError, RunFailed) as err:
        raise pytest.UsageError(str(err)) from None
    how = "leased for this session" if _leased else "set"
    print(f"conftest: {DOMAIN_VARIABLE}={os.environ[DOMAIN_VARIABLE]} ({how})", file=sys.__stderr__, flush=True)


def pytest_collection_finish(session: pytest.Session) -> None:
    if not any(item.get_closest_marker("graph") for item in session.items):
        return
    try:    # a leased domain found occupied is exchanged for another; on a set one the session stops
        domain_id = private_domain() if _leased else run_domain()[0]
    except RunFailed as err:
        pytest.exit(f"conftest: {err}", returncode=2)
    os.environ[DOMAIN_VARIABLE] = str(domain_id)
