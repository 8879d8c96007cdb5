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
