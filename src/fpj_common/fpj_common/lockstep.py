"""Participant side of the lock-step protocol (docs/design.md, "Time and lock-step").

A participant (controller, estimator) acknowledges each step it has processed. The machine
does not move its clock past a participant's ``next_step`` until that acknowledgement and
every command counted in it have arrived, so the commands of a control period are applied
before the plant moves past it.
"""

from __future__ import annotations

from rclpy.node import Node

from fpj_common import qos, topics
from fpj_common.stamps import from_seconds
from fpj_interfaces.msg import LockstepAck


class LockstepParticipant:
    """Publishes :class:`LockstepAck` messages and numbers the commands of one node."""

    def __init__(
        self, node: Node, participant: str | None = None, *, step_s: float | None = None
    ) -> None:
        """Create the ack publisher and, given the step, announce the first step.

        Args:
            node: the participating node.
            participant: name in the acks and in the commands' ``source`` (node name default).
            step_s: the participant's step; when given, an ack with ``next_step`` = now +
                ``step_s`` is sent at once, so the machine need not wait for the first timer.
                (The ack topic is transient local: a machine that starts later gets it too.)
        """
        self.name = participant or node.get_name()
        self.commands_sent = 0
        self._pub = node.create_publisher(LockstepAck, topics.LOCKSTEP_ACK, qos.LOCKSTEP)
        if step_s is not None:
            now_s = node.get_clock().now().nanoseconds * 1e-9
            self.ack(now_s, now_s + step_s)

    def next_sequence(self) -> int:
        """Count one more command and return its sequence number (1, 2, ...)."""
        self.commands_sent += 1
        return self.commands_sent

    def ack(self, step_time_s: float, next_step_s: float) -> None:
        """Acknowledge the step at ``step_time_s``; publish after the step's commands."""
        msg = LockstepAck()
        msg.header.stamp = from_seconds(step_time_s)
        msg.participant = self.name
        msg.next_step = from_seconds(next_step_s)
        msg.commands_sent = self.commands_sent
        self._pub.publish(msg)
