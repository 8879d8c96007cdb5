"""Localhost discovery holds at the socket level: every UDP socket of fpj on 127.0.0.1 (issue 15).

Reads ``/proc/net/udp`` and ``/proc/net/udp6`` and keeps the sockets whose inode one of our
processes holds (``/proc/<pid>/fd``), while an in-process graph welds and a recorder runs in a
process of its own.
"""

from __future__ import annotations

import ipaddress
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

from fpj_common import dds

pytestmark = pytest.mark.ros

pytest.importorskip("rclpy")

from fpj_studies.faults.recorder import recorder_executable  # noqa: E402


def _socket_inodes(pid: int | str) -> set[str]:
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    return inodes


def _address(hex_addr: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    raw = bytes.fromhex(hex_addr)
    # /proc/net/udp* print each 32-bit word in host (little-endian) order
    return ipaddress.ip_address(b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4)))


def udp_sockets(pid: int | str) -> list[tuple[str, int]]:
    """(local address, port) of every UDP / UDPv6 socket process ``pid`` holds."""
    inodes = _socket_inodes(pid)
    found = []
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] in inodes:
                addr, port = fields[1].split(":")
                found.append((str(_address(addr)), int(port, 16)))
    return found


def shm_segments(pid: int | str) -> set[str]:
    """The Fast DDS shared-memory segments (``/dev/shm/fastrtps_*``) a process has mapped."""
    maps = Path(f"/proc/{pid}/maps").read_text(encoding="utf-8")
    return {line.split()[-1] for line in maps.splitlines() if "/dev/shm/fastrtps" in line}


def test_localhost_discovery_loads_the_loopback_profile(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in (*dds.PROFILES_ENV, dds.LOCALHOST_MARK_ENV, "ROS_STATIC_PEERS"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv(dds.RANGE_ENV, "LOCALHOST")
    assert dds.use_fpj_dds_profiles() == str(dds.LOCALHOST_PROFILES_FILE)
    assert os.environ[dds.RANGE_ENV] == "SYSTEM_DEFAULT"
    text = dds.LOCALHOST_PROFILES_FILE.read_text(encoding="utf-8")
    assert "<address>127.0.0.1</address>" in text and "<type>SHM</type>" not in text
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text  # UDP loopback only
    assert f"<sec>{int(dds.LEASE_DURATION_S)}</sec>" in text
    # a child process that inherits the environment keeps the loopback profile
    monkeypatch.delenv(dds.PROFILES_ENV[1])
    assert dds.use_fpj_dds_profiles() == str(dds.LOCALHOST_PROFILES_FILE)
    # ... also when it inherits our profile file and asks for LOCALHOST again (the range
    # must become SYSTEM_DEFAULT, or rmw adds a UDP transport on every interface)
    monkeypatch.setenv(dds.RANGE_ENV, "LOCALHOST")
    assert os.environ[dds.PROFILES_ENV[1]] == str(dds.LOCALHOST_PROFILES_FILE)
    assert dds.use_fpj_dds_profiles() == str(dds.LOCALHOST_PROFILES_FILE)
    assert os.environ[dds.RANGE_ENV] == "SYSTEM_DEFAULT"
    # a profile file of the user's own is theirs: left as it is, range and all
    monkeypatch.setenv(dds.PROFILES_ENV[0], "/etc/my_profiles.xml")
    monkeypatch.setenv(dds.RANGE_ENV, "LOCALHOST")
    assert dds.use_fpj_dds_profiles() == "/etc/my_profiles.xml"
    assert os.environ[dds.RANGE_ENV] == "LOCALHOST"
    monkeypatch.delenv(dds.PROFILES_ENV[0])
    # a multi-host graph: the lease-only profile, the range left as the user set it
    for wanted, peers in (("SUBNET", ""), ("LOCALHOST", "192.0.2.7")):
        for name in (*dds.PROFILES_ENV, dds.LOCALHOST_MARK_ENV):
            monkeypatch.delenv(name, raising=False)
        monkeypatch.setenv(dds.RANGE_ENV, wanted)
        monkeypatch.setenv("ROS_STATIC_PEERS", peers)
        assert dds.use_fpj_dds_profiles() == str(dds.PROFILES_FILE)
        assert os.environ[dds.RANGE_ENV] == wanted


def test_every_udp_socket_of_a_running_graph_is_on_loopback(tmp_path: Path) -> None:
    from fpj_common.jobs import WeldJobSpec
    from fpj_studies.graph import GraphOptions, InProcessGraph

    assert dds.localhost_requested()  # tests/conftest.py asks for LOCALHOST
    seen: dict[str, list[tuple[str, int]]] = {}
    shared: dict[str, set[str]] = {}
    child = subprocess.Popen(
        [str(recorder_executable()), "--ros-args", "-p", f"output_dir:={tmp_path / 'child'}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with InProcessGraph(GraphOptions(output_dir=tmp_path / "bags")) as graph:
            node: Any = graph._client_node
            # discovery across processes still works on loopback (two weld_recorder nodes)
            assert graph.spin_until(lambda: node.get_node_names().count("weld_recorder") == 2, 30)

            def sample() -> None:
                seen.setdefault("graph", []).extend(udp_sockets("self"))
                seen.setdefault("child", []).extend(udp_sockets(child.pid))
                for who, pid in (("graph", "self"), ("child", child.pid)):
                    shared.setdefault(who, set()).update(shm_segments(pid))

            sample()
            run = graph.run_weld(
                WeldJobSpec(feed_rate_mm_min=750.0, seam_length_mm=80.0),
                progress=lambda _p: sample(),
            )
            sample()
            assert run.phase == "DONE"
    finally:
        child.terminate()
        child.wait(timeout=20)
    assert seen["graph"] and seen["child"]
    # no Fast DDS shared-memory transport either (a restarted process could match and receive
    # nothing over it; docs/safety.md): every sample went over UDP on loopback
    assert shared == {"graph": set(), "child": set()}, shared
    for who, sockets in seen.items():
        off_loopback = sorted({s for s in sockets if not ipaddress.ip_address(s[0]).is_loopback})
        assert not off_loopback, (who, off_loopback)
