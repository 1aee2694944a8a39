"""Starting rig nodes as separate processes, the way ``ros2 run`` does (no ROS import).

``ros2 run <pkg> <exe>`` runs ``<prefix of pkg>/lib/<pkg>/<exe>``, the prefix found
through the ament index; ``executable`` resolves the same path, so what the runner and
the tests start is what a user starts.
"""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Sequence

from ament_index_python.packages import get_package_prefix


def fifo_permitted() -> bool:
    """Whether this process may give itself SCHED_FIFO (root, CAP_SYS_NICE or an rtprio limit)."""
    try:
        before = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, before[0], before[1])
        return True
    except OSError:
        return False


def real_time_prefix() -> list[str]:
    """``chrt -f 50`` where SCHED_FIFO is permitted, else nothing: the deployment docs/realtime.md
    recommends (every thread of a node process, the middleware's too, at SCHED_FIFO 50)."""
    return ["chrt", "-f", "50"] if fifo_permitted() else []


class NodeFailed(RuntimeError):
    """A node process ended when it should not have, or would not stop."""


def executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>``, as ``ros2 run`` resolves it."""
    path = Path(get_package_prefix(package)) / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise NodeFailed(f"ros2 run {package} {name}: no executable at {path}")
    return path


def ros_args(params_files: Sequence[Path] = (), parameters: dict[str, object] | None = None) -> list[str]:
    """``--ros-args --params-file F ... -p name:=value ...``."""
    args = ["--ros-args"]
    for f in params_files:
        args += ["--params-file", str(f)]
    for name, value in (parameters or {}).items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ["-p", f"{name}:={text}"]
    return args


@dataclass
class NodeProcess:
    """One node in its own process; output goes to ``log_path`` (a temporary file by default).

    Args:
        package, name: what ``ros2 run`` would be given.
        args: the node's arguments (e.g. ``ros_args(...)``).
        log_path: file for stdout and stderr.
        env: environment (default: this process's).
        prefix: command put before the executable (launch_ros's ``prefix``: e.g. ``chrt -f 50``).
    """

    package: str
    name: str
    args: list[str] = field(default_factory=list)
    log_path: Path | None = None
    env: dict[str, str] | None = None
    prefix: list[str] = field(default_factory=list)
    process: subprocess.Popen | None = None
    _log: IO[bytes] | None = None

    def start(self) -> NodeProcess:
        if self.log_path is None:
            fd, path = tempfile.mkstemp(prefix=f"{self.name}-", suffix=".log")
            os.close(fd)
            self.log_path = Path(path)
        self._log = open(self.log_path, "wb")
        self.process = subprocess.Popen([*self.prefix, str(executable(self.package, self.name)), *self.args],
                                        stdout=self._log, stderr=subprocess.STDOUT, env=self.env,
                                        stdin=subprocess.DEVNULL)
        return self

    @property
    def label(self) -> str:
        return f"{self.package}/{self.name}"

    def poll(self) -> int | None:
        assert self.process is not None
        return self.process.poll()

    def output_tail(self, lines: int = 20) -> str:
        if self.log_path is None or not self.log_path.exists():
            return ""
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])

    def check_alive(self) -> None:
        """Raise NodeFailed, with the node's last output, if the process has ended."""
        code = self.poll()
        if code is not None:
            raise NodeFailed(f"node {self.label} exited with status {code}; its last output:\n{self.output_tail()}")

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT (a clean ROS shutdown; SIGKILL only if it does not end in ``timeout``)."""
        assert self.process is not None
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired as err:
                self.process.kill()
                self.process.wait()
                raise NodeFailed(f"node {self.label} did not stop within {timeout:g} s of SIGINT; killed") from err
        if self._log is not None:
            self._log.close()
        return self.process.returncode

    def __enter__(self) -> NodeProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.process is not None:
            try:
                self.stop()
            except NodeFailed:
                pass
