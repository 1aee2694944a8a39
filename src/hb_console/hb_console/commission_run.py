"""The commissioning command as the console's button starts and stops it (no ROS).

The console starts ``hb_experiments.commission`` (docs/commissioning.md) in a process of its own, one at a
time, with the rig's parameter file, and follows its progress lines. The command's output goes to a log file
in the runs folder, not to a pipe: a console that stops or dies takes nothing of the run with it (a command
writing into a pipe nobody reads would block, or die of SIGPIPE mid-stage). Stop sends SIGTERM, which the
command takes as Ctrl-C: the stage's graph ends at safe voltages, the stage is recorded interrupted and the
report written; running the command again with ``--folder`` resumes it.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Callable, Mapping, Sequence

__all__ = ["CommissioningRun", "commission_command"]

FOLDER_LINE = "commission: "
"""the command's line naming its run folder: ``commission: <folder>`` (after its domain line)"""
TAIL_PERIOD = 0.1
"""s between two reads of the log for new lines"""


def commission_command(params_files: Sequence[str], runs_dir: Path) -> list[str]:
    """The command line the button runs: ``python -m hb_experiments.commission`` (what ``ros2 run hb_experiments
    commission`` executes) in this interpreter, beside the console, with the rig's files."""
    files = [a for f in params_files if f for a in ("--params-file", f)]
    return [sys.executable, "-m", "hb_experiments.commission", "--runs-dir", str(runs_dir), "--beside-console",
            *(["--ros-args", *files] if files else [])]


class CommissioningRun:
    """At most one commissioning command at a time: ``start``, ``stop``, and what it says (``state``,
    ``last_line``, ``folder``). ``on_line`` gets each of its output lines, in the thread that follows its log.

    ``command``: the argv to run (``commission_command``; a test may give another)."""

    def __init__(self, on_line: Callable[[str], None]) -> None:
        self._on_line = on_line
        self._process: subprocess.Popen[bytes] | None = None
        self._follower: threading.Thread | None = None
        self.log: Path | None = None
        self.last_line = "-"
        self.folder = "-"
        self.started = 0
        self.exit_code: int | None = None
        self._stop_sent = False

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    @property
    def state(self) -> str:
        """"idle" (none started), "running", "commissioned", "failed" (a stage failed or bad arguments),
        "interrupted" (stopped; resumable) or "ended with status N"."""
        if self._process is None:
            return "idle"
        code = self._process.poll()
        if code is None:
            return "running"
        return {0: "commissioned", 1: "failed", 2: "failed", 130: "interrupted"}.get(code, f"ended with status {code}")

    def start(self, command: Sequence[str], runs_dir: Path, env: Mapping[str, str] | None = None) -> tuple[bool, str]:
        """Start ``command`` (in ``env``; default this process's), its output into
        ``runs_dir/commission_<time>_<k>.log``; refused while one runs."""
        if self.running:
            return False, f"a commissioning is running already (pid {self._process.pid}, {self.folder})"
        if self._follower is not None:      # the last run's lines all read before this one's
            self._follower.join()
        runs_dir.mkdir(parents=True, exist_ok=True)
        self.log = runs_dir / f"commission_{datetime.now():%Y%m%d-%H%M%S}_{self.started + 1}.log"
        with self.log.open("wb") as out:
            # no new session: a Ctrl-C in the console's terminal reaches the command too, which then stops at
            # safe voltages as its own Ctrl-C does
            self._process = subprocess.Popen(list(command), stdout=out, stderr=subprocess.STDOUT,
                                             stdin=subprocess.DEVNULL, env=None if env is None else dict(env))
        self.started += 1
        self.last_line, self.folder, self.exit_code, self._stop_sent = "-", "-", None, False
        self._follower = threading.Thread(target=self._follow, args=(self._process, self.log),
                                          name="commission-log", daemon=True)
        self._follower.start()
        return True, f"commissioning started (pid {self._process.pid}); its output: {self.log}"

    def stop(self) -> tuple[bool, str]:
        """SIGTERM to the running command (it stops at safe voltages, as on Ctrl-C); nothing to do if none."""
        if not self.running:
            return True, f"no commissioning running ({self.state})"
        if self._stop_sent:     # once: a second SIGTERM is ignored by the command, which is stopping
            return True, f"commissioning stopping already (pid {self._process.pid})"
        self._process.send_signal(signal.SIGTERM)
        self._stop_sent = True
        return True, (f"commissioning asked to stop (pid {self._process.pid}): safe voltages, the stage recorded "
                      f"interrupted; resume with --folder {self.folder}")

    def wait(self, timeout: float) -> int | None:
        """The command's exit status once it ended within ``timeout`` s and its output was read, else None."""
        if self._process is None:
            return None
        try:
            code = self._process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        if self._follower is not None:
            self._follower.join(timeout=timeout)
            if self._follower.is_alive():
                return None
        return code

    @property
    def pid(self) -> int | None:
        """the command's process id while it runs"""
        return self._process.pid if self.running and self._process is not None else None

    def _follow(self, process: subprocess.Popen[bytes], log: Path) -> None:
        """Read the log's new lines until the command has ended and all it wrote is read."""
        with log.open("rb") as f:
            pending = b""
            while True:
                ended = process.poll() is not None
                chunk = f.read()
                pending += chunk
                *lines, pending = pending.split(b"\n")
                for raw in lines:
                    self._line(raw.decode(errors="replace").rstrip())
                if ended and not chunk:
                    break
                if not chunk:
                    time.sleep(TAIL_PERIOD)
            if pending:
                self._line(pending.decode(errors="replace").rstrip())
        self.exit_code = process.returncode

    def _line(self, line: str) -> None:
        if not line:
            return
        if self.folder == "-" and line.startswith(FOLDER_LINE):
            named = line[len(FOLDER_LINE):].split(", resuming")[0]
            if Path(named).is_dir():        # the command's folder line (the folder exists once it is printed)
                self.folder = named
        self.last_line = line
        self._on_line(line)
