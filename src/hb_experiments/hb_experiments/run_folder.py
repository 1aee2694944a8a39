"""A runner's start: the run's ROS domain chosen and printed, and a run folder of its own.

Run folders are ``<runs_dir>/<YYYYmmdd-HHMMSS><suffix>``, created exclusively: a second
run started in the same second gets ``-2`` after the time (then ``-3``, ...), never the
first run's folder.
"""

from __future__ import annotations

import sys
from datetime import datetime
from pathlib import Path

from hb_experiments.graph_run import DOMAIN_VARIABLE, RunFailed, run_domain

MAX_SAME_SECOND = 1000
"""Runs started within one second in one runs folder, at most."""


def new_run_folder(runs_dir: Path, suffix: str = "", now: datetime | None = None) -> Path:
    """Create and return ``runs_dir/<timestamp><suffix>`` (``-2``, ``-3``, ... after the timestamp when taken).

    Args:
        runs_dir: the parent folder (created if missing).
        suffix: put after the timestamp (e.g. ``"-replay"``).
        now: the time to name it by (default: now, local time).

    Raises:
        FileExistsError: ``MAX_SAME_SECOND`` folders of that second exist already.
    """
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    runs_dir.mkdir(parents=True, exist_ok=True)
    for n in range(1, MAX_SAME_SECOND + 1):
        folder = runs_dir / f"{stamp}{'' if n == 1 else f'-{n}'}{suffix}"
        try:
            folder.mkdir()          # exclusive: of two runs, one gets it and the other tries the next
            return folder
        except FileExistsError:
            continue
    raise FileExistsError(f"{runs_dir}: {MAX_SAME_SECOND} run folders of {stamp} exist already")


def start_run(prog: str, runs_dir: Path, suffix: str = "", out: Path | None = None,
              beside: frozenset[str] = frozenset()) -> Path:
    """For a runner's ``main``: choose the run's ROS domain (``graph_run.run_domain``; the nodes ``beside`` are
    not another graph) and print it, so a user can watch the run (``ROS_DOMAIN_ID=N ros2 topic echo ...``), then
    create the run folder: ``out`` if given (the user's choice, which may exist), else a new one in ``runs_dir``
    (``new_run_folder``).

    Returns:
        The run folder.

    Raises:
        SystemExit: 2 with a message when ``ROS_DOMAIN_ID`` is invalid; 1 when another graph is on the domain
            it sets or no domain could be leased.
    """
    try:
        domain_id, leased = run_domain(beside=beside)
    except ValueError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    except RunFailed as err:
        print(f"{prog}: FAILED: {err}", file=sys.stderr)
        raise SystemExit(1) from None
    how = "leased for this run" if leased else f"from {DOMAIN_VARIABLE}"
    print(f"{prog}: ROS domain {domain_id} ({how}; {DOMAIN_VARIABLE}={domain_id} to watch it)", flush=True)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        return out
    return new_run_folder(runs_dir, suffix)
