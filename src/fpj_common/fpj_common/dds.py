"""DDS settings every fpj process applies before rclpy creates its participant.

Fast DDS keeps a participant that died without a goodbye (SIGKILL, power loss) matched until
its lease expires, 20 s by default, and while its stale readers stay matched a reader of a
restarted process may receive nothing from the same writers (Fast DDS issue #5469; seen as a
restarted ``weld_recorder`` recording none of some topics). ``fastdds_profiles.xml`` next to
this module shortens the lease every fpj participant announces to 3 s. The lease is announced
by the participant that may die, so each fpj process must load the profile itself.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the environment variables Fast DDS (2.x, 3.x) reads its default XML profiles from
PROFILES_ENV = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
#: participant lease duration of the profile, s (a killed process leaves the graph within it)
LEASE_DURATION_S = 3.0


def use_fpj_dds_profiles() -> str | None:
    """Point Fast DDS at fpj's participant profile unless the user chose a profile file.

    Call before ``rclpy.init``: Fast DDS reads the file when the first participant is created.

    Returns:
        The profile file in effect (the user's own if one was set), or ``None`` if ours is
        missing from the installation (Fast DDS defaults then apply).
    """
    for name in PROFILES_ENV:
        if os.environ.get(name):
            return os.environ[name]
    if not PROFILES_FILE.is_file():
        return None
    os.environ[PROFILES_ENV[1]] = str(PROFILES_FILE)
    return str(PROFILES_FILE)
