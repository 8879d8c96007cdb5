"""DDS settings every fpj process applies before rclpy creates its participant.

Fast DDS keeps a participant that died without a goodbye (SIGKILL, power loss) matched until
its lease expires, 20 s by default, and while its stale readers stay matched a reader of a
restarted process may receive nothing from the same writers (Fast DDS issue #5469; seen as a
restarted ``weld_recorder`` recording none of some topics). ``fastdds_profiles.xml`` next to
this module shortens the lease every fpj participant announces to 3 s. The lease is announced
by the participant that may die, so each fpj process must load the profile itself.

Localhost discovery (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) must also hold at the socket
level, and rmw_fastrtps_cpp's LOCALHOST mode does not give that: it appends a UDPv4 transport
without an interface allowlist, whose sockets bind 0.0.0.0 and every interface. When the user
asks for LOCALHOST (no ``ROS_STATIC_PEERS``, no profile file of their own), every fpj process
therefore loads ``fastdds_profiles_localhost.xml`` (shared memory + UDPv4 on 127.0.0.1 only,
initial peer 127.0.0.1, the same lease) and sets the range to ``SYSTEM_DEFAULT``, so that rmw
leaves the transports to the profile; ``FPJ_DDS_LOCALHOST=1`` keeps that choice for child
processes. Any other range (a multi-host graph) gets the lease-only profile and an untouched
environment.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the environment variables Fast DDS (2.x, 3.x) reads its default XML profiles from
PROFILES_ENV = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
#: the profile of localhost discovery: every transport on the loopback interface
LOCALHOST_PROFILES_FILE = Path(__file__).with_name("fastdds_profiles_localhost.xml")
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
#: set by :func:`use_fpj_dds_profiles` when it turned LOCALHOST into the loopback profile
LOCALHOST_MARK_ENV = "FPJ_DDS_LOCALHOST"
#: participant lease duration of the profile, s (a killed process leaves the graph within it)
LEASE_DURATION_S = 3.0


def use_fpj_dds_profiles() -> str | None:
    """Point Fast DDS at fpj's participant profile unless the user chose a profile file.

    Call before ``rclpy.init``: Fast DDS reads the file when the first participant is created,
    and rcl reads the discovery range then. With localhost discovery asked for (and no static
    peers) the profile is :data:`LOCALHOST_PROFILES_FILE` and the range becomes
    ``SYSTEM_DEFAULT`` (see the module docstring); otherwise :data:`PROFILES_FILE`.

    Returns:
        The profile file in effect (the user's own if one was set), or ``None`` if ours is
        missing from the installation (Fast DDS defaults then apply).
    """
    ours = {_resolved(PROFILES_FILE), _resolved(LOCALHOST_PROFILES_FILE)}
    for name in PROFILES_ENV:
        chosen = os.environ.get(name)
        if chosen and _resolved(Path(chosen)) not in ours:
            return chosen
    # one of ours, inherited from an fpj parent (or none): chosen again for this environment,
    # e.g. a child that asks for LOCALHOST once more gets the loopback profile *and* the range
    for name in PROFILES_ENV:
        os.environ.pop(name, None)
    if localhost_requested():
        if not LOCALHOST_PROFILES_FILE.is_file():
            return None
        os.environ[RANGE_ENV] = "SYSTEM_DEFAULT"
        os.environ[LOCALHOST_MARK_ENV] = "1"
        os.environ[PROFILES_ENV[1]] = str(LOCALHOST_PROFILES_FILE)
        return str(LOCALHOST_PROFILES_FILE)
    if not PROFILES_FILE.is_file():
        return None
    os.environ[PROFILES_ENV[1]] = str(PROFILES_FILE)
    return str(PROFILES_FILE)


def _resolved(path: Path) -> Path:
    try:
        return path.resolve()
    except OSError:
        return path


def localhost_requested() -> bool:
    """Whether the environment asks for DDS on this machine only (and names no static peer).

    True for ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, and for the ``SYSTEM_DEFAULT`` this
    module put in its place (``FPJ_DDS_LOCALHOST=1``, inherited by child processes).
    """
    if os.environ.get("ROS_STATIC_PEERS", "").strip():
        return False
    wanted = os.environ.get(RANGE_ENV, "")
    return wanted == "LOCALHOST" or (
        wanted == "SYSTEM_DEFAULT" and os.environ.get(LOCALHOST_MARK_ENV) == "1"
    )
