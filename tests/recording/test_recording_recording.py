"""The recorder logic without ROS: selection, one bag per weld, pre-roll, close delay."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from fpj_common import topics
from fpj_recording.bag.errors import BagConfigError
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.recording import RecorderConfig, WeldRecording, topic_selected
from fpj_recording.bag.synthetic import SyntheticWeld
from fpj_recording.bag.typestore import WELD_TOPIC_TYPES


def test_topic_selection_globs() -> None:
    assert topic_selected("/fpj/machine/axis_state", ("/fpj/**",), ())
    assert not topic_selected("/clock", ("/fpj/**",), ())
    assert not topic_selected("/fpj/lockstep/ack", ("/fpj/**",), ("/fpj/lockstep/*",))


def test_config_validation(tmp_path: Path) -> None:
    with pytest.raises(BagConfigError):
        RecorderConfig(tmp_path, include=())
    with pytest.raises(BagConfigError):
        RecorderConfig(tmp_path, close_delay_s=-1.0)
    with pytest.raises(BagConfigError):
        RecorderConfig(tmp_path, storage="zip")  # type: ignore[arg-type]


def test_one_bag_per_weld_with_pre_roll_and_close_delay(
    weld: SyntheticWeld, tmp_path: Path
) -> None:
    now = [0.0]
    closed: list[Path] = []
    rec = WeldRecording(
        RecorderConfig(tmp_path, close_delay_s=1.0),
        on_closed=closed.append,
        wall_clock=lambda: now[0],
    )
    for topic, msgtype in WELD_TOPIC_TYPES.items():
        rec.add_topic(topic, msgtype)
    t0 = 1_000_000_000
    rec.record(topics.AXIS_STATE, t0 - 20_000_000, b"old")  # earlier tick: not in the weld
    rec.record(topics.AXIS_STATE, t0, weld.messages[0][3])  # same tick as PLUNGE: pre-roll
    rec.status(weld_id="w", phase=1, job={"weld_id": "w"}, log_time_ns=t0)
    rec.record(topics.WELD_STATUS, t0, weld.messages[1][3])
    rec.finished({"phase": "DONE"}, log_time_ns=t0 + 5)
    rec.record(topics.FORCE_TORQUE, t0 + 5, weld.messages[2][3])  # late message of last tick
    rec.record(topics.FORCE_TORQUE, t0 + 10, weld.messages[3][3])  # after: not in this bag
    rec.tick()
    assert not closed
    now[0] = 1.5
    rec.tick()
    assert len(closed) == 1
    with WeldBagReader(closed[0]) as reader:
        assert {t: s.count for t, s in reader.topics.items()} == {
            topics.AXIS_STATE: 1,
            topics.WELD_STATUS: 1,
            topics.FORCE_TORQUE: 1,
        }
        assert reader.outcome == {"phase": "DONE"}


def test_new_weld_closes_previous_as_interrupted(tmp_path: Path) -> None:
    closed: list[Path] = []
    rec = WeldRecording(RecorderConfig(tmp_path), on_closed=closed.append)
    rec.status(weld_id="a", phase=1, job={}, log_time_ns=1)
    rec.status(weld_id="b", phase=1, job={}, log_time_ns=2)
    assert len(closed) == 1 and rec.writer is not None and rec.writer.weld_id == "b"
    rec.close()
    with WeldBagReader(closed[0]) as reader:
        assert reader.outcome is not None and reader.outcome["phase"] == "INTERRUPTED"


def _stamped(stamp_ns: int) -> bytes:
    """Bytes that start like a CDR message with a std_msgs/Header stamped ``stamp_ns``."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return b"\x00\x01\x00\x00" + struct.pack("<iI", sec, nanosec) + bytes(8)


def test_bag_edges_follow_header_stamps_not_the_recorders_clock(tmp_path: Path) -> None:
    """A recorder in its own process may take a tick's messages around the status and a
    ``/clock`` of another tick: the weld's first and last ticks are kept by their stamps."""
    now = [0.0]
    closed: list[Path] = []
    rec = WeldRecording(
        RecorderConfig(tmp_path, pre_roll_s=0.5, close_delay_s=1.0),
        on_closed=closed.append,
        wall_clock=lambda: now[0],
    )
    for topic, msgtype in WELD_TOPIC_TYPES.items():
        rec.add_topic(topic, msgtype)
    tick = 50_000_000
    start, end = 19 * 1_000_000_000, 25 * 1_000_000_000
    rec.record(topics.AXIS_STATE, start - 2 * tick, _stamped(start - tick))  # idle: not kept
    rec.record(topics.AXIS_STATE, start - 3 * tick, _stamped(start))  # before the status,
    rec.record(topics.AXIS_STATE, start - 2 * tick, _stamped(start + tick))  # old log times
    rec.status(weld_id="w", phase=1, job={"weld_id": "w"}, log_time_ns=start, stamp_ns=start)
    rec.record(topics.WELD_STATUS, start, _stamped(start))
    rec.record(topics.AXIS_STATE, start + 2 * tick, _stamped(start + 2 * tick))
    rec.status(weld_id="w", phase=4, job={"weld_id": "w"}, log_time_ns=end - tick, stamp_ns=end)
    rec.record(topics.WELD_STATUS, end - tick, _stamped(end))
    rec.finished({"phase": "DONE"}, log_time_ns=end - tick)
    rec.record(topics.FORCE_TORQUE, end + tick, _stamped(end))  # the last tick, clock ahead
    rec.record(topics.FORCE_TORQUE, end + tick, _stamped(end + tick))  # after the weld
    now[0] = 2.0
    rec.tick()
    assert len(closed) == 1
    with WeldBagReader(closed[0]) as reader:
        counts = {t: s.count for t, s in reader.topics.items()}
    assert counts == {topics.AXIS_STATE: 3, topics.WELD_STATUS: 2, topics.FORCE_TORQUE: 1}
