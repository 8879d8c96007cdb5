"""``fpj-bag play``'s schedule: log-time order, a /clock before each new log time, and a
closing /clock one tick after the last message (so the last tick's step fires)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fpj_recording.bag.play import PlayConfig, schedule
from fpj_recording.bag.reader import WeldBagReader


def test_schedule_clocks_every_log_time_and_closes_one_tick_after(mcap_bag: Path) -> None:
    with WeldBagReader(mcap_bag) as reader:
        items = list(schedule(reader, PlayConfig(as_fast_as_possible=True)))
        log_times = sorted({m.log_time_ns for m in reader.messages()})
        count = reader.message_count
    *played, last = items
    assert last.message is None and all(i.message is not None for i in played)
    assert len(played) == count
    clocks = [i.clock_ns for i in played if i.clock_ns is not None]
    assert clocks == log_times  # one /clock per new log time, in order
    tick = int(np.min(np.diff(log_times)))
    assert tick > 0 and last.clock_ns == log_times[-1] + tick
    # every message comes after the /clock of its own log time
    current = None
    for item in played:
        current = item.clock_ns if item.clock_ns is not None else current
        assert item.message is not None and item.message.log_time_ns == current
