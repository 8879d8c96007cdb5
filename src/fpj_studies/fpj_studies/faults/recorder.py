"""The ``weld_recorder`` as a process of its own (for the SIGKILL cases)."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from fpj_studies.faults.errors import FaultCaseError


def read_text(path: Path) -> str:
    """The text of ``path`` ("" if it cannot be read)."""
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""


def recorder_executable() -> Path:
    """The installed ``weld_recorder`` executable (``ros2 run fpj_recording weld_recorder``)."""
    from ament_index_python.packages import get_package_prefix

    try:
        exe = Path(get_package_prefix("fpj_recording")) / "lib" / "fpj_recording" / "weld_recorder"
    except (LookupError, ValueError) as exc:
        msg = f"fpj_recording is not installed (source scripts/env.sh): {exc}"
        raise FaultCaseError(msg) from None
    if not exe.is_file():
        msg = f"{exe} not found: build the workspace (colcon)"
        raise FaultCaseError(msg)
    return exe


class RecorderProcess:
    """Starts, SIGKILLs and stops ``weld_recorder`` processes that write to ``bags_dir``.

    Attributes:
        logs: the output file of every process started (``recorder-<k>.log``), appended to.
    """

    def __init__(
        self, bags_dir: Path, log_dir: Path, logs: list[Path], *, domain_id: int | None = None
    ) -> None:
        """Prepare (nothing starts until :meth:`start`).

        Args:
            bags_dir: the recorder's ``output_dir``.
            log_dir: folder of the processes' output files.
            logs: list the output files are appended to.
            domain_id: ROS domain of the processes (``None``: ``ROS_DOMAIN_ID``).
        """
        self.bags_dir, self.log_dir, self.logs = bags_dir, log_dir, logs
        self.domain_id = domain_id
        self._proc: subprocess.Popen[bytes] | None = None

    @property
    def active(self) -> bool:
        """Whether a process was started and not killed / stopped since."""
        return self._proc is not None

    def start(self) -> None:
        """Start a new recorder process (sim time, short close delay and discovery period)."""
        exe = recorder_executable()
        log = self.log_dir / f"recorder-{len(self.logs) + 1}.log"
        self.logs.append(log)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        if self.domain_id is not None:
            env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        with log.open("wb") as out:
            self._proc = subprocess.Popen(
                [
                    str(exe),
                    "--ros-args",
                    "-p",
                    "use_sim_time:=true",
                    "-p",
                    f"output_dir:={self.bags_dir}",
                    "-p",
                    "close_delay_s:=0.3",
                    "-p",
                    "discovery_period_s:=0.2",
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )

    def kill(self) -> bool:
        """SIGKILL the process; ``False`` if it was not running."""
        proc = self._proc
        if proc is None or proc.poll() is not None:
            return False
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        self._proc = None
        return True

    def stop(self) -> None:
        """SIGINT the process (if any) and wait for it; kill it after 10 s."""
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._proc = None
