"""Named QoS profiles of the fpj graph.

Every stream is reliable: the weld recorder must not lose a sample, and the sensor rates
(blocks at the machine tick) are low enough that reliable delivery costs nothing here.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fpj_common import topics

#: sensor blocks (force/torque, tool temperature, axis state): a reliable KEEP_LAST writer drops
#: its oldest sample once its history is full, so the depth is what a subscriber may lag behind
#: (a recorder in its own process at 14x real time: 2000 = 100 s sim, 7 s wall at 20 Hz)
SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE
)
#: commands to the machine (deep for the same reason: the recorder records them)
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE
)
#: weld status and events: late joiners get the last ones
STATUS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: controller diagnostics, thermal estimates, set-points
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE
)
#: /clock as published by the machine (readable by reliable and best-effort subscribers)
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
#: lock-step acks: transient local, so the machine also gets the acks participants sent
#: when they came up (before discovery matched them); deep, because a recorder in another
#: process must not lose acks the writer's history overwrites
LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=2000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


#: the least history of every reader of the weld recorder: a reader's KEEP_LAST history
#: drops its oldest sample when the executor falls behind (the status writer's 50 samples
#: are 0.35 s of wall time in lock-step at 14x real time)
RECORDER_DEPTH = 2000


def live_only(profile: QoSProfile, *, min_depth: int = 0) -> QoSProfile:
    """``profile`` with volatile durability: no writer history, the samples from the match on.

    A volatile reader matches a transient-local writer. The weld recorder and a re-created
    status subscription (``fpj_common.status_stream``) read the transient-local topics so:
    a late-joining transient-local reader of Fast DDS can stay without any sample of a
    matched writer (eProsima/Fast-DDS issue #3822; docs/safety.md). ``min_depth``: the
    reader's history holds at least that many samples (the recorder's :data:`RECORDER_DEPTH`).
    """
    return QoSProfile(
        history=profile.history,
        depth=max(profile.depth, min_depth),
        reliability=profile.reliability,
        durability=DurabilityPolicy.VOLATILE,
    )


def profile_for(topic: str) -> QoSProfile:
    """The profile of an fpj topic (subscribers that must match every publisher use it)."""
    if topic == topics.WELD_STATUS:
        return STATUS
    if topic == topics.LOCKSTEP_ACK:
        return LOCKSTEP
    if topic in (topics.FORCE_TORQUE, topics.TOOL_TEMPERATURE, topics.AXIS_STATE):
        return SENSOR
    if topic in (topics.SPINDLE_COMMAND, topics.PLUNGE_COMMAND):
        return COMMAND
    if topic == topics.CLOCK:
        return CLOCK
    return DIAGNOSTICS
