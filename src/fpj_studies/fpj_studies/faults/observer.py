"""The campaign's own node (observer and requester) and the capture of stray exceptions.

:class:`FaultAgent` keeps a raw copy of every fpj message of a weld and of ``/rosout``, and
sends what the case's actions ask for: ``StartWeld`` / ``AbortWeld`` requests, set-points,
live parameter changes. :class:`ExceptionHooks` collects exceptions of other threads and
unraisable ones.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Iterable
from typing import Any

from fpj_common import participants

#: every fpj topic of a weld and its message type (the observer keeps a copy of each message)
TOPIC_TYPES = {
    "/fpj/machine/force_torque": "ForceTorque",
    "/fpj/machine/tool_temperature": "ToolTemperature",
    "/fpj/machine/axis_state": "AxisState",
    "/fpj/machine/weld_status": "WeldStatus",
    "/fpj/machine/spindle_command": "SpindleCommand",
    "/fpj/machine/plunge_command": "PlungeCommand",
    "/fpj/control/temperature/diagnostics": "MpcDiagnostics",
    "/fpj/control/force/diagnostics": "MpcDiagnostics",
    "/fpj/control/temperature/setpoint": "Setpoint",
    "/fpj/control/force/setpoint": "Setpoint",
    "/fpj/thermal/estimate": "ThermalEstimate",
    "/fpj/lockstep/ack": "LockstepAck",
}
#: the topics of a bag the analysis decodes
DECODE = (
    "/fpj/machine/force_torque",
    "/fpj/machine/tool_temperature",
    "/fpj/machine/axis_state",
    "/fpj/machine/weld_status",
    "/fpj/machine/spindle_command",
    "/fpj/machine/plunge_command",
    "/fpj/control/temperature/diagnostics",
    "/fpj/control/force/diagnostics",
)


class FaultAgent:
    """The node ``fpj_fault_agent``: observer of every fpj topic and ``/rosout``, requester.

    Attributes:
        node: the rclpy node (the caller adds it to its executor).
        observed: every message received, as (topic, raw CDR bytes), appended to.
        logs: ``/rosout`` entries as (level, node name, text), appended to.
        parameter_clients: a parameter client per node named in ``parameter_targets``.
    """

    def __init__(
        self,
        context: Any,
        observed: list[tuple[str, bytes]],
        logs: list[tuple[int, str, str]],
        *,
        parameter_targets: Iterable[str] = (),
    ) -> None:
        """Create the node, its subscriptions, publishers and clients in ``context``."""
        from rcl_interfaces.msg import Log
        from rclpy.node import Node
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from fpj_common import qos, topics
        from fpj_interfaces.msg import Setpoint
        from fpj_interfaces.srv import AbortWeld, StartWeld
        from fpj_recording.weld_recorder_node import get_message, profile_for

        self.observed, self.logs = observed, logs
        node = self.node = Node("fpj_fault_agent", context=context)
        for topic, name in TOPIC_TYPES.items():
            profile = qos.LOCKSTEP if topic == topics.LOCKSTEP_ACK else profile_for(topic)
            node.create_subscription(
                get_message(f"fpj_interfaces/msg/{name}"),
                topic,
                self._observer(topic),
                profile,
                raw=True,
            )
        rosout = QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        node.create_subscription(
            Log, "/rosout", lambda m: self.logs.append((m.level, m.name, m.msg)), rosout
        )
        self._setpoint_pubs = {
            "temperature": node.create_publisher(
                Setpoint, topics.TEMPERATURE_SETPOINT, qos.COMMAND
            ),
            "force": node.create_publisher(Setpoint, topics.FORCE_SETPOINT, qos.COMMAND),
        }
        self._start = node.create_client(StartWeld, topics.START_WELD)
        self._abort = node.create_client(AbortWeld, topics.ABORT_WELD)
        self.parameter_clients = {
            target: AsyncParameterClient(node, target) for target in sorted(set(parameter_targets))
        }

    def _observer(self, topic: str) -> Callable[[bytes], None]:
        def on_message(data: bytes) -> None:
            self.observed.append((topic, bytes(data)))

        return on_message

    def services_ready(self) -> bool:
        """Whether the machine's ``StartWeld`` and ``AbortWeld`` services are there."""
        return self._start.service_is_ready() and self._abort.service_is_ready()

    def start_weld(self, job: Any) -> Any:
        """Send ``StartWeld`` with ``job`` (a ``WeldJobSpec``); returns the future."""
        from fpj_interfaces.srv import StartWeld
        from fpj_sim import conversions

        return self._start.call_async(StartWeld.Request(job=conversions.job_to_msg(job)))

    def abort_weld(self, reason: str) -> Any:
        """Send ``AbortWeld`` with ``reason``; returns the future."""
        from fpj_interfaces.srv import AbortWeld

        return self._abort.call_async(AbortWeld.Request(reason=reason))

    def publish_setpoint(self, controller: str, value: float, *, time_s: float) -> None:
        """Publish ``value`` as set-point of ``controller`` (temperature, force) at ``time_s``."""
        from fpj_common.stamps import from_seconds
        from fpj_interfaces.msg import Setpoint

        msg = Setpoint(source="fpj_fault_agent", value=value)
        msg.header.stamp = from_seconds(time_s)
        self._setpoint_pubs[controller].publish(msg)

    def recorder_endpoints(self, stale: set[bytes]) -> set[bytes] | None:
        """The recorder's subscriptions to every fpj topic that has a publisher.

        Args:
            stale: subscription endpoints to ignore (a killed recorder's, still in the graph).

        Returns:
            The endpoint GIDs, or ``None`` while some published topic has no new one.
        """
        found: set[bytes] = set()
        for topic in TOPIC_TYPES:
            if not self.node.get_publishers_info_by_topic(topic):
                continue
            subs = {
                bytes(s.endpoint_gid)
                for s in self.node.get_subscriptions_info_by_topic(topic)
                if s.node_name == participants.WELD_RECORDER
            }
            if not subs - stale:
                return None
            found |= subs - stale
        return found

    def endpoints_in_graph(self, gids: set[bytes]) -> bool:
        """Whether any of the subscription endpoints ``gids`` is still in the ROS graph."""
        return any(
            bytes(s.endpoint_gid) in gids
            for topic in TOPIC_TYPES
            for s in self.node.get_subscriptions_info_by_topic(topic)
        )


class ExceptionHooks:
    """Collects exceptions of other threads and unraisable ones while active."""

    def __init__(self, sink: list[str]) -> None:
        self.sink = sink

    def __enter__(self) -> ExceptionHooks:
        self._thread, self._unraisable = threading.excepthook, sys.unraisablehook

        def on_thread(args: Any) -> None:
            self.sink.append(
                f"thread {args.thread.name}: {args.exc_type.__name__}: {args.exc_value}"
            )

        def on_unraisable(args: Any) -> None:
            self.sink.append(f"unraisable: {args.exc_type.__name__}: {args.exc_value}")

        threading.excepthook, sys.unraisablehook = on_thread, on_unraisable
        return self

    def __exit__(self, *exc: object) -> None:
        threading.excepthook, sys.unraisablehook = self._thread, self._unraisable
