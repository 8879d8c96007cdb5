"""Shared test fixtures: DDS kept on this machine, private rclpy contexts, spinning helpers.

The environment is fixed here, before any test imports rclpy: discovery only on localhost and
a ROS domain of this test run's own, so parallel runs and other machines never see each other.
Pure-core tests use none of this and never import rclpy.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from fpj_common.dds import use_fpj_dds_profiles

REPO_ROOT = Path(__file__).resolve().parents[1]

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
if "FPJ_TEST_DOMAIN_ID" not in os.environ:
    # one domain per test run (1..100), inherited by the subprocesses a test starts
    os.environ["FPJ_TEST_DOMAIN_ID"] = str(1 + os.getpid() % 100)
os.environ["ROS_DOMAIN_ID"] = os.environ["FPJ_TEST_DOMAIN_ID"]
# the fpj Fast DDS profile (3 s lease), as every fpj process loads it, before any participant
use_fpj_dds_profiles()


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """A private, initialised rclpy context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context: Any) -> Iterator[Any]:
    """A single-threaded executor on the private context; its nodes are destroyed after."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


def spin_until(
    executor: Any, predicate: Callable[[], bool], timeout_s: float = 10.0, step_s: float = 0.01
) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout_s`` of wall time passed.

    Returns:
        Whether the predicate became true.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step_s)
    return predicate()


@pytest.fixture
def spin() -> Callable[..., bool]:
    """The :func:`spin_until` helper as a fixture."""
    return spin_until
