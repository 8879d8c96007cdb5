"""``weld_recorder``: one rosbag per weld of every fpj topic, raw CDR bytes as received.

Thin node around :class:`fpj_recording.bag.recording.WeldRecording`: it discovers topics
(``include`` / ``exclude`` globs, default ``/fpj/**``) on a wall timer, subscribes with
``raw=True`` and the QoS of ``fpj_common.qos`` read live-only (``qos.live_only``: volatile, the
bag still states the writers' profile), and stamps every message with the node clock
(sim time under ``use_sim_time``). What became of each weld's bag (recording, closed,
truncated, not recorded, with the path and the reason) goes to ``/diagnostics`` as a
``DiagnosticStatus`` named ``weld_recorder``. A problem of one weld (a bag that cannot be
created, a failed write) is logged and reported there; the recorder goes on with the next
weld. See ``docs/recording.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from fpj_common import participants, qos, topics
from fpj_common.messages import message_class, message_dict
from fpj_common.node_main import run_node
from fpj_common.params import declare_parameters
from fpj_common.phases import FINISHED, PHASE_NAMES
from fpj_interfaces.msg import WeldStatus
from fpj_recording.bag.errors import BagConfigError
from fpj_recording.bag.recording import (
    BAG_NOT_RECORDED,
    BAG_TRUNCATED,
    BagState,
    RecorderConfig,
    WeldRecording,
    output_dir_problem,
    topic_selected,
)
from fpj_recording.recorder_params import PARAMS

_ZERO = QosTime(0, 0)
COUNTERS = (
    "spindle_commands_clamped",
    "plunge_commands_clamped",
    "commands_non_finite",
    "watchdog_holds",
)
get_message = message_class  # the names other modules import from here
profile_for = qos.profile_for
#: ``DiagnosticStatus.name`` of the recorder's reports on /diagnostics
DIAGNOSTIC_NAME = participants.WELD_RECORDER


def bag_state_msg(state: BagState, stamp: Any) -> DiagnosticArray:
    """A weld's :class:`BagState` as a ``DiagnosticArray`` (ERROR when the bag is not whole)."""
    bad = state.state in (BAG_NOT_RECORDED, BAG_TRUNCATED)
    status = DiagnosticStatus(
        level=DiagnosticStatus.ERROR if bad else DiagnosticStatus.OK,
        name=DIAGNOSTIC_NAME,
        message=f"weld {state.weld_id}: {state.state}"
        + (f": {state.reason}" if state.reason else ""),
        hardware_id="fpj_recording",
        values=[
            KeyValue(key="weld_id", value=state.weld_id),
            KeyValue(key="bag_state", value=state.state),
            KeyValue(key="bag", value=state.path),
            KeyValue(key="reason", value=state.reason),
        ],
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


def bag_state_from_msg(msg: DiagnosticArray) -> BagState | None:
    """The recorder's :class:`BagState` in a /diagnostics message (``None``: not its)."""
    for status in msg.status:
        if status.name == DIAGNOSTIC_NAME:
            values = {kv.key: kv.value for kv in status.values}
            return BagState(
                values.get("weld_id", ""),
                values.get("bag_state", ""),
                values.get("bag", ""),
                values.get("reason", ""),
            )
    return None


def to_bag_qos(profile: QoSProfile) -> Qos:
    """Rclpy QoS profile -> the ``offered_qos_profiles`` entry of the bag."""
    return Qos(
        QosHistory[profile.history.name],
        profile.depth,
        QosReliability[profile.reliability.name],
        QosDurability[profile.durability.name],
        _ZERO,
        _ZERO,
        QosLiveliness.AUTOMATIC,
        _ZERO,
        False,
    )


class WeldRecorder(Node):
    """Records every selected topic into one bag per weld."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(participants.WELD_RECORDER, **kwargs)
        config = declare_parameters(self, PARAMS, self._build, self._apply)
        self._pub_diag = self.create_publisher(
            DiagnosticArray, topics.RECORDER_DIAGNOSTICS, qos.DIAGNOSTICS
        )
        self.recording = WeldRecording(
            config,
            on_error=self.get_logger().error,
            on_closed=self._on_closed,
            on_state=self._on_state,
        )
        self.closed_bags: list[str] = []
        #: the last :class:`BagState` of every weld seen
        self.bag_states: dict[str, BagState] = {}
        self._subs: dict[str, Any] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._close_timer: Any = None
        period = float(self.get_parameter("discovery_period_s").value)
        self.create_timer(period, self.discover, clock=self._steady)
        self.create_timer(config.flush_interval_s, self._on_wall_timer, clock=self._steady)
        self.discover()

    @staticmethod
    def _build(values: dict[str, Any]) -> RecorderConfig:
        for name in ("include", "exclude"):
            value = values[name]
            if not isinstance(value, list | tuple) or not all(isinstance(p, str) for p in value):
                msg = f"{name} must be a list of topic globs (strings), e.g. ['/fpj/**']"
                raise BagConfigError(msg)
        if problem := output_dir_problem(Path(values["output_dir"])):
            raise BagConfigError(problem)
        return RecorderConfig(
            output_dir=values["output_dir"],
            storage=values["storage"],
            include=tuple(p for p in values["include"] if p),
            exclude=tuple(p for p in values["exclude"] if p),
            flush_interval_s=values["flush_interval_s"],
            pre_roll_s=values["pre_roll_s"],
            close_delay_s=values["close_delay_s"],
        )

    def _apply(self, config: RecorderConfig) -> None:
        self.recording.config = config  # takes effect with the next bag

    def _on_wall_timer(self) -> None:
        try:
            self.recording.tick()
            self.recording.flush()
        except Exception as exc:  # a weld's problem never stops the recorder
            self.get_logger().error(f"bag not flushed / closed: {type(exc).__name__}: {exc}")

    def discover(self) -> None:
        """Subscribe to new selected topics (one type per topic)."""
        config = self.recording.config
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or len(types) != 1:
                continue
            if not topic_selected(topic, config.include, config.exclude):
                continue
            try:
                msg_class = get_message(types[0])
            except (AttributeError, ModuleNotFoundError, ValueError) as exc:
                self.get_logger().error(f"cannot record {topic} ({types[0]}): {exc}")
                self._subs[topic] = None
                continue
            profile = profile_for(topic)  # the writers' QoS, as the bag states it
            self.recording.add_topic(topic, types[0], [to_bag_qos(profile)])
            # read live-only: a weld's bag needs its messages from the recorder's start on,
            # and a late-joining transient-local reader can stay without a writer's samples;
            # a deep reader history, so that a busy recorder drops no sample it was sent
            reader_qos = qos.live_only(profile, min_depth=qos.RECORDER_DEPTH)
            self._subs[topic] = self.create_subscription(
                msg_class, topic, self._callback(topic), reader_qos, raw=True
            )

    def _callback(self, topic: str) -> Any:
        def on_message(data: bytes) -> None:
            try:
                handle(data)
            except Exception as exc:  # a weld's problem never stops the recorder
                self.get_logger().error(
                    f"message on {topic} not recorded: {type(exc).__name__}: {exc}"
                )

        def handle(data: bytes) -> None:
            now_ns = self.get_clock().now().nanoseconds
            status = deserialize_message(data, WeldStatus) if topic == topics.WELD_STATUS else None
            if status is not None:
                self.recording.status(
                    weld_id=status.weld_id,
                    phase=status.phase,
                    job=message_dict(status.job),
                    log_time_ns=now_ns,
                    stamp_ns=Time.from_msg(status.header.stamp).nanoseconds,
                )
            self.recording.record(topic, now_ns, data)
            if status is not None and status.phase in FINISHED:
                outcome = {"phase": PHASE_NAMES[status.phase], "message": status.message}
                outcome.update({k: int(getattr(status, k)) for k in COUNTERS})
                self.recording.finished(outcome, log_time_ns=now_ns)
                self._close_when_due()

        return on_message

    def _close_when_due(self) -> None:
        """Close the finished weld's bag at its deadline, with a one-shot wall timer.

        Without it the bag would close at the next flush, up to ``flush_interval_s`` later;
        the flush timer still closes it should this timer be late.
        """
        delay_s = self.recording.config.close_delay_s
        if self._close_timer is not None or self.recording.writer is None or delay_s <= 0.0:
            return

        def fire() -> None:
            timer, self._close_timer = self._close_timer, None
            if timer is not None:
                self.destroy_timer(timer)
            self._on_wall_timer()

        # a little after the deadline: the timer's steady clock and the recording's clock
        # are both monotonic but not read at the same instant
        self._close_timer = self.create_timer(delay_s + 0.005, fire, clock=self._steady)

    def _on_state(self, state: BagState) -> None:
        self.bag_states[state.weld_id] = state
        self._pub_diag.publish(bag_state_msg(state, self.get_clock().now().to_msg()))

    def _on_closed(self, path: Any) -> None:
        self.closed_bags.append(str(path))
        counts = ", ".join(f"{t}: {n}" for t, n in sorted(self.recording.recorded.items()))
        self.get_logger().info(f"closed {path} ({counts})")

    def destroy_node(self) -> None:
        """Close an open bag (interrupted weld) before going."""
        self.recording.close({"phase": "INTERRUPTED", "message": "recorder shut down"})
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """``ros2 run fpj_recording weld_recorder``."""
    run_node(WeldRecorder, args)


if __name__ == "__main__":
    main()
