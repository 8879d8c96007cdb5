"""The entry-point idiom: a shutdown that races the executor is a clean exit, a crash is not."""

from __future__ import annotations

from typing import Any

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")

from fpj_common import node_main  # noqa: E402

#: what rclpy raises when the context is shut down under an executor building its wait set
RACE = (
    "failed to initialize wait set: the given context is not valid, either rcl_init() was "
    "not called or rcl_shutdown() was called., at /project/src/rcl/wait.c:130"
)


def _node() -> Any:
    return rclpy.create_node("node_main_test")


def test_a_shutdown_that_races_the_wait_set_is_a_clean_exit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def spin(node: Any) -> None:
        rclpy.shutdown()  # what the SIGINT handler does, from its own thread
        raise RuntimeError(RACE)

    monkeypatch.setattr(node_main.rclpy, "spin", spin)
    node_main.run_node(_node, ["--ros-args"])  # returns: exit code 0
    assert not rclpy.ok()


def test_the_same_error_while_the_context_is_valid_is_a_crash(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def spin(node: Any) -> None:
        raise RuntimeError(RACE)

    monkeypatch.setattr(node_main.rclpy, "spin", spin)
    with pytest.raises(RuntimeError, match="context is not valid"):
        node_main.run_node(_node, ["--ros-args"])
    assert not rclpy.ok()  # cleaned up all the same


def test_sigusr1_prints_the_stacks_of_a_running_node_and_sigint_still_stops_it(
    tmp_path: Any,
) -> None:
    """``kill -USR1``: where a node is (every thread's stack on stderr); it runs on."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import rclpy\n"
        "from fpj_common.node_main import run_node\n"
        "def factory():\n"
        "    node = rclpy.create_node('usr1_test')\n"
        "    print('ready', flush=True)  # after run_node registered SIGUSR1\n"
        "    return node\n"
        "run_node(factory, ['--ros-args'])\n"
    )
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = tmp_path / "node.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-c", script], stdout=out, stderr=subprocess.STDOUT, env=env
        )
        try:
            deadline = time.monotonic() + 60.0
            while "ready" not in log.read_text() and time.monotonic() < deadline:
                assert proc.poll() is None, log.read_text()
                time.sleep(0.1)
            time.sleep(0.5)  # spinning
            proc.send_signal(signal.SIGUSR1)
            time.sleep(1.0)
            assert proc.poll() is None  # still running
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=15) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
    text = log.read_text()
    assert "Current thread" in text or "Thread 0x" in text
    assert "node_main.py" in text  # the main thread spins inside run_node
