"""Shared test fixtures: DDS kept on this machine, private rclpy contexts, spinning helpers,
synthetic weld bags.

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
from fpj_recording.bag.synthetic import (
    SyntheticWeld,
    SyntheticWeldConfig,
    generate_weld,
    write_weld_bag,
)
from fpj_recording.bag.writer import WeldBagConfig

REPO_ROOT = Path(__file__).resolve().parents[1]

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
if "FPJ_TEST_DOMAIN_ID" not in os.environ:
    # one domain per test run (1..100), inherited by the subprocesses a test starts
    os.environ["FPJ_TEST_DOMAIN_ID"] = str(1 + os.getpid() % 100)
_XDIST_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
if _XDIST_WORKER.startswith("gw") and "FPJ_TEST_XDIST_BASE" not in os.environ:
    # pytest-xdist (scripts/test.sh runs two workers): each worker gets a domain of its own,
    # 12 apart, and so do the domains derived from it (engine workers +1..+9, the fault,
    # sysid and study domains); the base is shared by the run's workers. Laid out for two or
    # three workers: with more, the derived domains of far-apart workers may wrap into each other
    _run = os.environ.get("PYTEST_XDIST_TESTRUNUID", "0")
    _base = 1 + int(_run[:8] or "0", 16) % 38
    os.environ["FPJ_TEST_XDIST_BASE"] = str(_base)
    os.environ["FPJ_TEST_DOMAIN_ID"] = str(_base + 12 * int(_XDIST_WORKER[2:]))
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


# synthetic welds and the bags written from them (the recording and tools tests)


@pytest.fixture(scope="session")
def weld() -> SyntheticWeld:
    """A complete synthetic weld (100 mm seam at 600 mm/min, all WELD_TOPICS)."""
    return generate_weld(SyntheticWeldConfig())


@pytest.fixture(scope="session")
def aborted_weld() -> SyntheticWeld:
    """A weld aborted at 80 mm of a 100 mm seam (window ends with FEED)."""
    return generate_weld(SyntheticWeldConfig(weld_id="aborted-80", abort_at_mm=80.0, seed=3))


@pytest.fixture(scope="session")
def mcap_bag(weld: SyntheticWeld, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``weld`` written as a closed MCAP bag."""
    out = tmp_path_factory.mktemp("mcap")
    return write_weld_bag(weld, WeldBagConfig(out)).path


@pytest.fixture(scope="session")
def sqlite_bag(weld: SyntheticWeld, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``weld`` written as a closed sqlite3 bag."""
    out = tmp_path_factory.mktemp("sqlite3")
    return write_weld_bag(weld, WeldBagConfig(out, storage="sqlite3")).path
