"""The ``WeldStatus`` subscription of a node that follows the running weld.

A late-joining reliable transient-local reader of Fast DDS can stay without any sample of a
matched writer (eProsima/Fast-DDS issue #3822): a restarted controller then never learns that
the machine expects its commands, and the weld aborts (docs/safety.md, "Restarted nodes").
The machine's ``AxisState`` names the running weld every tick, so a node sees that its status
stream is silent: when the axis state names a running weld whose status has not arrived for
:data:`STATUS_SILENT_RESUBSCRIBE_S`, :class:`WeldStatusSubscription` re-creates the
subscription live-only (volatile: the machine's next status, at least every
``status_period_s``, instead of the writer's history) and says so in the log.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from fpj_common import qos, topics
from fpj_common.phases import RUNNING
from fpj_interfaces.msg import WeldStatus

#: a running weld's status silent this long (sim s): the subscription is re-created
STATUS_SILENT_RESUBSCRIBE_S = 0.2
#: the status profile without the writer's history (what a re-created subscription uses)
LIVE_STATUS = qos.live_only(qos.STATUS)


class WeldStatusSubscription:
    """A node's ``/fpj/machine/weld_status`` subscription, re-created when it stays silent.

    Attributes:
        subscription: the rclpy subscription in use.
        resubscriptions: how often it was re-created.
    """

    def __init__(self, node: Node, callback: Callable[[WeldStatus], None]) -> None:
        """Subscribe ``callback`` with the fpj status profile (transient local)."""
        self._node, self._callback = node, callback
        self.subscription: Any = node.create_subscription(
            WeldStatus, topics.WELD_STATUS, callback, qos.STATUS
        )
        self.resubscriptions = 0
        self._missing_since_s = math.nan

    def check(self, t_s: float, axis_weld_id: str, axis_phase: int, status_weld_id: str) -> bool:
        """Re-subscribe when the axis state's running weld has no status; whether it did.

        Args:
            t_s: sim time of the check, s.
            axis_weld_id: the weld of the newest ``AxisState`` ("" when idle).
            axis_phase: its phase (``WeldStatus.PHASE_*``).
            status_weld_id: the weld of the newest ``WeldStatus`` received ("" if none).
        """
        running = axis_weld_id != "" and axis_phase in RUNNING
        if not running or status_weld_id == axis_weld_id:
            self._missing_since_s = math.nan
            return False
        if math.isnan(self._missing_since_s):
            self._missing_since_s = t_s
            return False
        if t_s - self._missing_since_s < STATUS_SILENT_RESUBSCRIBE_S - 1e-9:
            return False
        self._node.destroy_subscription(self.subscription)
        self.subscription = self._node.create_subscription(
            WeldStatus, topics.WELD_STATUS, self._callback, LIVE_STATUS
        )
        self._missing_since_s = t_s
        self.resubscriptions += 1
        self._node.get_logger().warning(
            f"weld {axis_weld_id} runs (axis state) but no weld status arrived for "
            f"{STATUS_SILENT_RESUBSCRIBE_S:g} s: status subscription re-created"
        )
        return True
