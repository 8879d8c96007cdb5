"""The fpj Fast DDS profile: a SIGKILLed fpj process leaves the graph within its 3 s lease.

Without it a killed participant stays matched for Fast DDS's default 20 s lease, and a reader
restarted in that window may receive nothing from the same writers (``fpj_common.dds``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from fpj_common import dds

pytest.importorskip("rclpy")

from fpj_studies.faults.recorder import recorder_executable


def test_profile_is_installed_next_to_the_module() -> None:
    text = dds.PROFILES_FILE.read_text(encoding="utf-8")
    assert 'is_default_profile="true"' in text
    assert f"<sec>{int(dds.LEASE_DURATION_S)}</sec>" in text


def test_a_profile_the_user_chose_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in (*dds.PROFILES_ENV, dds.LOCALHOST_MARK_ENV):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv(dds.RANGE_ENV, "SUBNET")  # the lease-only profile (localhost: see below)
    assert dds.use_fpj_dds_profiles() == str(dds.PROFILES_FILE)
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(dds.PROFILES_FILE)
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE")
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", "/etc/site/fastdds.xml")
    assert dds.use_fpj_dds_profiles() == "/etc/site/fastdds.xml"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in os.environ
    monkeypatch.setenv(dds.RANGE_ENV, "LOCALHOST")  # the user's file wins over localhost too
    assert dds.use_fpj_dds_profiles() == "/etc/site/fastdds.xml"
    assert os.environ[dds.RANGE_ENV] == "LOCALHOST"


def _recorder_publishers(node: Any) -> int:
    return sum(
        p.node_name == "weld_recorder" for p in node.get_publishers_info_by_topic("/rosout")
    )


@pytest.mark.ros
def test_sigkilled_node_leaves_the_graph_within_the_lease(
    executor: Any, spin: Any, tmp_path: Path
) -> None:
    from rclpy.node import Node

    watcher = Node("dds_profile_watcher", context=executor.context)
    executor.add_node(watcher)
    env = {**os.environ}
    env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)  # the node must load the profile itself
    proc = subprocess.Popen(
        [str(recorder_executable()), "--ros-args", "-p", f"output_dir:={tmp_path}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        assert spin(executor, lambda: _recorder_publishers(watcher) > 0, 30.0)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        t0 = time.monotonic()
        assert spin(executor, lambda: _recorder_publishers(watcher) == 0, 15.0)
        gone_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # Fast DDS's default lease would keep it 20 s; the fpj lease is 3 s (+ one check period)
    assert gone_s < dds.LEASE_DURATION_S + 2.0, gone_s
