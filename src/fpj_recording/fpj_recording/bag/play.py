"""What ``fpj-bag play`` publishes and when (no rclpy; the node is ``fpj_tools.play_main``).

A bag is played in log-time order (the recorder's clock: sim time). ``/clock`` is not in a
weld bag (``weld_recorder`` does not record it), so the player synthesizes it from the log
times: before the first message of a new log time ``L`` it publishes ``/clock = L``. A
recorder logs a machine tick's messages at the clock of the tick before (they arrive before
the tick's ``/clock``), so a node with ``use_sim_time`` gets the tick's messages and then the
clock that fires its step -- the order the machine gives them. After the last message the
player publishes one more ``/clock``, one tick (the bag's smallest log-time step) later, so
the step that the last tick's messages fire happens too.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import BagConfigError, MissingTopicError

if TYPE_CHECKING:
    from .reader import BagMessage, WeldBagReader


@dataclass(frozen=True)
class PlayConfig:
    """What to play and how fast.

    Attributes:
        rate: sim seconds per wall second (ignored when ``as_fast_as_possible``).
        as_fast_as_possible: no pacing at all.
        topics: only these topics (empty: every topic of the bag).
        start_s, end_s: play from / to this many seconds after the bag's first log time.
    """

    rate: float = 1.0
    as_fast_as_possible: bool = False
    topics: tuple[str, ...] = ()
    start_s: float = 0.0
    end_s: float = math.inf

    def __post_init__(self) -> None:
        """Validate."""
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            msg = f"--rate must be > 0, got {self.rate}"
            raise BagConfigError(msg)
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            msg = f"--start must be >= 0 s, got {self.start_s}"
            raise BagConfigError(msg)
        if not self.end_s > self.start_s:
            msg = f"--end ({self.end_s} s) must be after --start ({self.start_s} s)"
            raise BagConfigError(msg)


@dataclass(frozen=True)
class PlayItem:
    """Publish ``message``; first publish ``/clock = clock_ns`` when it is not None.

    The last item of a schedule has no message: only the closing ``/clock``.
    """

    clock_ns: int | None
    message: BagMessage | None


def selected_topics(reader: WeldBagReader, config: PlayConfig) -> dict[str, str]:
    """Topic -> type of what will be played.

    Raises:
        MissingTopicError: a requested topic is not in the bag, or nothing is left to play.
    """
    available = {t: s.msgtype for t, s in reader.topics.items() if s.count}
    if config.topics:
        missing = [t for t in config.topics if t not in available]
        if missing:
            msg = f"{reader.path}: no messages on {', '.join(missing)}"
            raise MissingTopicError(msg)
        available = {t: available[t] for t in config.topics}
    if not available:
        msg = f"{reader.path}: no messages to play"
        raise MissingTopicError(msg)
    return available


def offered_qos(reader: WeldBagReader) -> dict[str, Any]:
    """The first offered QoS profile (rosbags ``Qos``) of each topic the bag stores one for.

    Empty for a truncated MCAP (its channels are recovered without the metadata).
    """
    if reader.storage == "mcap" and not reader.complete:
        return {}
    bag = reader._rosbags_reader()  # the same package's reader
    try:
        profiles = {c.topic: getattr(c.ext, "offered_qos_profiles", None) for c in bag.connections}
        return {topic: qos[0] for topic, qos in profiles.items() if qos}
    finally:
        bag.close()


def schedule(reader: WeldBagReader, config: PlayConfig) -> Iterator[PlayItem]:
    """The messages to play, in log-time order, with the ``/clock`` to publish before each."""
    first, _ = reader.time_range_ns()
    lo = first + round(config.start_s * 1e9)
    hi = first + round(config.end_s * 1e9) if math.isfinite(config.end_s) else None
    last_clock: int | None = None
    tick_ns: int | None = None
    wanted: Sequence[str] = tuple(selected_topics(reader, config))
    for message in reader.messages(wanted):
        t = message.log_time_ns
        if t < lo or (hi is not None and t > hi):
            continue
        clock = None
        if last_clock is None or t > last_clock:
            if last_clock is not None:
                tick_ns = t - last_clock if tick_ns is None else min(tick_ns, t - last_clock)
            clock = last_clock = t
        yield PlayItem(clock, message)
    if last_clock is not None and tick_ns is not None:
        yield PlayItem(last_clock + tick_ns, None)
