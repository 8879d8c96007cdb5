"""The weld recorder node in one process against scripted publishers (real DDS)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
if not hasattr(pytest.importorskip("fpj_interfaces.msg"), "WeldStatus"):
    pytest.skip("fpj_interfaces not built: source scripts/env.sh", allow_module_level=True)

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from fpj_common import qos, topics  # noqa: E402
from fpj_interfaces.msg import AxisState, ForceTorque, WeldJob, WeldStatus  # noqa: E402
from fpj_recording.bag.reader import WeldBagReader  # noqa: E402
from fpj_recording.weld_recorder_node import WeldRecorder, profile_for  # noqa: E402

CLOCK_T = Time(sec=42, nanosec=500_000_000)


def _status(weld_id: str, phase: int, **kw: Any) -> WeldStatus:
    job = WeldJob(
        weld_id=weld_id,
        material="pehd_6082",
        feed_rate_mm_min=450.0,
        force_setpoint_n=2000.0,
        temperature_setpoint_c=240.0,
        seam_length_mm=200.0,
    )
    return WeldStatus(weld_id=weld_id, phase=phase, job=job, **kw)


def test_records_one_weld_with_all_messages(
    ros_context: Any,
    executor: Any,
    spin: Any,
    make_recorder: Any,
    tmp_path: Path,
) -> None:
    recorder = make_recorder(tmp_path, use_sim_time=True, close_delay_s=3.0)
    script = rclpy.create_node("script", context=ros_context)
    executor.add_node(script)
    clock = script.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
    pubs = {
        topics.WELD_STATUS: script.create_publisher(WeldStatus, topics.WELD_STATUS, qos.STATUS),
        topics.AXIS_STATE: script.create_publisher(AxisState, topics.AXIS_STATE, qos.SENSOR),
        topics.FORCE_TORQUE: script.create_publisher(ForceTorque, topics.FORCE_TORQUE, qos.SENSOR),
    }
    other = script.create_publisher(AxisState, "/elsewhere/axis", qos.SENSOR)  # not under /fpj
    assert spin(executor, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()))
    assert other.get_subscription_count() == 0
    clock.publish(Clock(clock=CLOCK_T))
    assert spin(executor, lambda: recorder.get_clock().now().nanoseconds > 0)

    published: dict[str, list[Any]] = {t: [] for t in pubs}

    def send(topic: str, msg: Any) -> None:
        pubs[topic].publish(msg)
        published[topic].append(msg)

    rng = np.random.default_rng(1)
    send(topics.WELD_STATUS, _status("w-1", WeldStatus.PHASE_PLUNGE))
    spin(executor, lambda: recorder.recording.writer is not None, timeout_s=5.0)
    for k in range(300):
        send(topics.AXIS_STATE, AxisState(weld_id="w-1", phase=2, seam_position_mm=k * 0.5))
        send(
            topics.FORCE_TORQUE,
            ForceTorque(
                first_sequence=20 * k,
                sample_period_s=0.001,
                axial_force_n=rng.normal(2000, 100, 20).tolist(),
                torque_nm=[25.0] * 20,
            ),
        )
        if k % 50 == 0:
            send(topics.WELD_STATUS, _status("w-1", WeldStatus.PHASE_FEED))
        if k % 20 == 0:
            executor.spin_once(timeout_sec=0.0)
    send(topics.WELD_STATUS, _status("w-1", WeldStatus.PHASE_DONE, spindle_commands_clamped=3))
    assert spin(executor, lambda: len(recorder.closed_bags) == 1, timeout_s=20.0)

    with WeldBagReader(Path(recorder.closed_bags[0])) as reader:
        assert reader.weld_id == "w-1"
        assert reader.job is not None and reader.job["feed_rate_mm_min"] == 450.0
        assert reader.outcome is not None and reader.outcome["phase"] == "DONE"
        assert reader.outcome["spindle_commands_clamped"] == 3
        recorded: dict[str, list[Any]] = {}
        log_times = set()
        for m in reader.messages():
            cls = type(published[m.topic][0])
            recorded.setdefault(m.topic, []).append(deserialize_message(m.data, cls))
            assert reader.decode(m).header.stamp.sec == 0  # also decodes with rosbags
            log_times.add(m.log_time_ns)
    assert set(recorded) == set(published)
    for topic, sent in published.items():
        assert len(recorded[topic]) == len(sent), topic
        assert recorded[topic] == sent, topic  # content as published, in order
    assert log_times == {CLOCK_T.sec * 1_000_000_000 + CLOCK_T.nanosec}  # node clock, sim time
    assert recorder.recording.dropped == 0


def test_a_finished_bag_closes_at_its_close_delay_not_at_the_next_flush(
    ros_context: Any,
    executor: Any,
    spin: Any,
    make_recorder: Any,
    tmp_path: Path,
) -> None:
    # the flush timer alone would close the bag 60 s after its status
    recorder = make_recorder(tmp_path, flush_interval_s=60.0, close_delay_s=0.2)
    script = rclpy.create_node("script_close", context=ros_context)
    executor.add_node(script)
    pub = script.create_publisher(WeldStatus, topics.WELD_STATUS, qos.STATUS)
    assert spin(executor, lambda: pub.get_subscription_count() >= 1)
    pub.publish(_status("w-close", WeldStatus.PHASE_PLUNGE))
    assert spin(executor, lambda: recorder.recording.writer is not None, timeout_s=5.0)
    pub.publish(_status("w-close", WeldStatus.PHASE_DONE))
    assert spin(executor, lambda: len(recorder.closed_bags) == 1, timeout_s=10.0)
    with WeldBagReader(Path(recorder.closed_bags[0])) as reader:
        assert reader.complete
        assert reader.outcome is not None and reader.outcome["phase"] == "DONE"
    # the next weld gets its own bag and its own timer
    pub.publish(_status("w-close-2", WeldStatus.PHASE_PLUNGE))
    assert spin(executor, lambda: recorder.recording.writer is not None, timeout_s=5.0)
    pub.publish(_status("w-close-2", WeldStatus.PHASE_ABORTED))
    assert spin(executor, lambda: len(recorder.closed_bags) == 2, timeout_s=10.0)


def test_unwritable_output_logs_and_keeps_running(
    ros_context: Any,
    executor: Any,
    spin: Any,
    tmp_path: Path,
) -> None:
    errors: list[str] = []
    recorder = WeldRecorder(
        context=ros_context,
        parameter_overrides=[
            Parameter("output_dir", value=str(tmp_path / "bags")),
            Parameter("discovery_period_s", value=0.05),
        ],
    )
    recorder.recording.on_error = errors.append
    (tmp_path / "bags").write_text("x")  # the folder became unusable after the start
    script = rclpy.create_node("script2", context=ros_context)
    executor.add_node(recorder)
    executor.add_node(script)
    pub = script.create_publisher(WeldStatus, topics.WELD_STATUS, qos.STATUS)
    assert spin(executor, lambda: pub.get_subscription_count() >= 1)
    pub.publish(_status("w-2", WeldStatus.PHASE_PLUNGE))
    assert spin(executor, lambda: bool(errors))
    assert "not recorded" in errors[0] and "cannot create bag" in errors[0]
    assert recorder.bag_states["w-2"].state == "not_recorded"
    assert profile_for(topics.WELD_STATUS) is qos.STATUS


def test_transient_local_topics_are_read_live_only_and_stated_as_offered(
    executor: Any, spin: Any, make_recorder: Any, ros_context: Any, tmp_path: Path
) -> None:
    """A late-joining transient-local reader can get nothing (Fast DDS #3822): read volatile.

    Every reader is at least :data:`qos.RECORDER_DEPTH` deep (the status writer's history is 50).
    """
    from rclpy.qos import DurabilityPolicy
    from rosbags.interfaces import QosDurability

    from fpj_interfaces.msg import LockstepAck

    recorder = make_recorder(tmp_path)
    script = rclpy.create_node("script_qos", context=ros_context)
    executor.add_node(script)
    script.create_publisher(WeldStatus, topics.WELD_STATUS, qos.STATUS)
    script.create_publisher(LockstepAck, topics.LOCKSTEP_ACK, qos.LOCKSTEP)
    wanted = (topics.WELD_STATUS, topics.LOCKSTEP_ACK)
    assert spin(executor, lambda: all(t in recorder._subs for t in wanted))
    for topic in wanted:
        assert profile_for(topic).durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert recorder._subs[topic].qos_profile.durability == DurabilityPolicy.VOLATILE
        # and deep: a busy recorder's reader history must not drop the status writer's samples
        assert recorder._subs[topic].qos_profile.depth >= qos.RECORDER_DEPTH
        (offered,) = recorder.recording._types[topic][1]  # what the bag says the writers offer
        assert offered.durability == QosDurability.TRANSIENT_LOCAL
