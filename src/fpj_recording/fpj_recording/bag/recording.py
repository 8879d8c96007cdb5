"""The weld recorder's logic without ROS: topic selection and one bag per weld.

The recorder node feeds every received message (raw CDR bytes, log time = node clock) to
:meth:`WeldRecording.record` and every WeldStatus (decoded: weld id, phase, job, outcome) to
:meth:`WeldRecording.status` *before* recording its bytes. A bag opens when a weld enters
PLUNGE (a new weld id, or the first PLUNGE after DONE / ABORTED). After the DONE / ABORTED
status the bag stays open for ``close_delay_s`` of wall time and takes every message whose log
time is not later than that status (DDS does not order across topics: the last sensor blocks of
the weld may be taken after the status); then :meth:`WeldRecording.tick` closes it. Messages
of the same log time as the opening status (the rest of that machine tick) are kept in a short
pre-roll buffer and written first. Errors never propagate: they are reported through
``on_error`` (write errors counted in ``dropped``), and what became of each weld's bag
(recording, closed, left truncated, not recorded) through ``on_state``; a weld whose bag
cannot be opened is not recorded, and the next weld is.
"""

from __future__ import annotations

import contextlib
import math
import os
import struct
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos

from fpj_common.phases import WeldPhase

from .errors import BagConfigError, BagError
from .typestore import fpj_typestore
from .writer import Storage, WeldBagConfig, WeldBagWriter

#: what became of a weld's bag (:class:`BagState`)
BAG_RECORDING, BAG_CLOSED, BAG_TRUNCATED, BAG_NOT_RECORDED = (
    "recording",
    "closed",
    "truncated",
    "not_recorded",
)


@dataclass(frozen=True)
class BagState:
    """What became of one weld's bag.

    Attributes:
        weld_id: the weld.
        state: ``recording`` (open), ``closed`` (complete), ``truncated`` (a write failed:
            closed with what was written, ``fpj.error`` set) or ``not_recorded`` (no bag).
        path: the bag folder ("" when not recorded).
        reason: why it is truncated / not recorded ("" otherwise).
    """

    weld_id: str
    state: str
    path: str = ""
    reason: str = ""


def output_dir_problem(output_dir: Path) -> str:
    """Why bags cannot be written into ``output_dir`` ("" when they can).

    Creates the missing folders, creates and removes a probe file in the folder, and removes
    the folders it created again (no trace is left): the only check that also holds for root,
    read-only mounts and ``/proc``.
    """
    path = Path(output_dir)
    created = [p for p in (path, *path.parents) if not os.path.lexists(p)]
    try:
        return _probe(path)
    finally:
        for folder in created:  # deepest first
            with contextlib.suppress(OSError):
                folder.rmdir()


def _probe(path: Path) -> str:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"output folder {path} is not a folder"
    except OSError as exc:
        return f"output folder {path} cannot be created: {exc.strerror or exc}"
    if not path.is_dir():
        return f"output folder {path} is not a folder"
    try:
        with tempfile.NamedTemporaryFile(dir=path, prefix=".fpj-probe-"):
            pass
    except OSError as exc:
        return f"output folder {path} is not writable: {exc.strerror or exc}"
    if not os.access(path, os.W_OK | os.X_OK):
        return f"output folder {path} is not writable"
    return ""


def header_stamp_ns(cdr: bytes) -> int | None:
    """The ``std_msgs/Header`` stamp of a CDR message whose first field is the header, ns.

    Every fpj message but ``WeldJob`` starts with its header: after the 4-byte encapsulation
    come ``int32 sec`` and ``uint32 nanosec``. ``None`` when the bytes are too short.
    """
    if len(cdr) < 12:
        return None
    endian = "<" if cdr[1] & 0x01 else ">"
    sec, nanosec = struct.unpack_from(f"{endian}iI", cdr, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


def topic_selected(topic: str, include: Sequence[str], exclude: Sequence[str]) -> bool:
    """Whether ``topic`` matches an include glob and no exclude glob (``*`` spans ``/``)."""
    return any(fnmatchcase(topic, p) for p in include) and not any(
        fnmatchcase(topic, p) for p in exclude
    )


@dataclass(frozen=True)
class RecorderConfig:
    """Recorder settings (the node's parameters)."""

    output_dir: Path
    storage: Storage = Storage.MCAP
    include: tuple[str, ...] = ("/fpj/**",)
    exclude: tuple[str, ...] = ()
    flush_interval_s: float = 0.25
    pre_roll_s: float = 0.0
    close_delay_s: float = 1.0

    def __post_init__(self) -> None:
        """Validate (raises BagConfigError, a ValueError)."""
        object.__setattr__(self, "output_dir", Path(self.output_dir))
        object.__setattr__(self, "include", tuple(self.include))
        object.__setattr__(self, "exclude", tuple(self.exclude))
        if not self.include:
            msg = "include must name at least one topic pattern"
            raise BagConfigError(msg)
        if not (math.isfinite(self.pre_roll_s) and 0.0 <= self.pre_roll_s <= 10.0):
            msg = f"pre_roll_s must lie in [0, 10], got {self.pre_roll_s}"
            raise BagConfigError(msg)
        if not (math.isfinite(self.close_delay_s) and 0.0 <= self.close_delay_s <= 60.0):
            msg = f"close_delay_s must lie in [0, 60], got {self.close_delay_s}"
            raise BagConfigError(msg)
        self.bag_config()  # validates storage and flush interval

    def bag_config(self) -> WeldBagConfig:
        """The writer configuration."""
        return WeldBagConfig(
            self.output_dir, storage=self.storage, flush_interval_s=self.flush_interval_s
        )


AXIS_STATE_TYPE = "fpj_interfaces/msg/AxisState"
RUNNING_PHASES = (WeldPhase.PLUNGE, WeldPhase.FEED, WeldPhase.WITHDRAW)


def _machine_at_rest(item: _Pending) -> bool:
    """Whether a pre-roll message is an AxisState of the machine at rest (IDLE, DONE, ...).

    The machine stamps the PLUNGE status with the weld's start time, which is also the stamp
    of the last tick before the weld: that tick's AxisState (the machine at rest) is not part
    of the weld (it is not in the machine's count of the weld's messages).
    """
    if item.msgtype != AXIS_STATE_TYPE:
        return False
    try:
        axis = fpj_typestore().deserialize_cdr(item.data, AXIS_STATE_TYPE)
        phase = int(getattr(axis, "phase"))  # noqa: B009 - a rosbags message, typed object
    except Exception:  # undecodable: keep it, the bag holds what came
        return False
    return phase not in RUNNING_PHASES


@dataclass
class _Pending:
    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes
    qos: tuple[Qos, ...]
    weld_id: str | None = None  # of a WeldStatus message


@dataclass
class WeldRecording:
    """Opens, feeds and closes one :class:`WeldBagWriter` per weld.

    Args:
        config: recorder settings.
        on_error: called with a one-line message for every error (logging).
        on_closed: called with the bag path when a bag was closed.
        on_state: called with a :class:`BagState` whenever a weld's bag opens, closes, is
            left truncated or cannot be recorded.
        wall_clock: monotonic wall time in s (injectable for tests).
    """

    config: RecorderConfig
    on_error: Callable[[str], None] = lambda _msg: None
    on_closed: Callable[[Path], None] = lambda _path: None
    on_state: Callable[[BagState], None] = lambda _state: None
    wall_clock: Callable[[], float] = time.monotonic
    writer: WeldBagWriter | None = None
    recorded: dict[str, int] = field(default_factory=dict)
    dropped: int = 0
    _types: dict[str, tuple[str, tuple[Qos, ...]]] = field(default_factory=dict)
    _pre_roll: deque[_Pending] = field(default_factory=deque)
    _last_phase: int = -1
    _status_weld_id: str | None = None  # the weld of the status about to be recorded
    #: outcome, deadline, log time and header stamp (or None) of the DONE / ABORTED status
    _closing: tuple[dict[str, Any], float, int, int | None] | None = None
    _last_status_stamp_ns: int | None = None
    #: the weld whose bag could not be opened (not retried at its later PLUNGE statuses)
    _unrecorded_weld_id: str | None = None

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Announce a subscribed topic (registered in every bag when its first message comes)."""
        self._types[topic] = (msgtype, tuple(qos))

    def status(
        self,
        *,
        weld_id: str,
        phase: int,
        job: Mapping[str, Any],
        log_time_ns: int,
        stamp_ns: int | None = None,
    ) -> None:
        """A WeldStatus arrived (call before :meth:`record` of its bytes).

        ``stamp_ns`` is the status' header stamp: of the pre-roll, a new weld's bag takes the
        messages stamped at or after it (not the idle ticks before the weld).
        """
        self._status_weld_id = weld_id
        self._last_status_stamp_ns = stamp_ns
        if self._unrecorded_weld_id is not None and (
            weld_id != self._unrecorded_weld_id or phase in (WeldPhase.DONE, WeldPhase.ABORTED)
        ):
            self._unrecorded_weld_id = None  # that weld is over: record the next one
        starting = (
            phase == WeldPhase.PLUNGE
            and (self.writer is None or self.writer.weld_id != weld_id)
            and weld_id != self._unrecorded_weld_id
        )
        if phase == WeldPhase.PLUNGE and self._closing is not None:
            self.close(self._closing[0])
            starting = True
        if starting:
            if self.writer is not None:
                self.close({"phase": "INTERRUPTED", "message": f"weld {weld_id} started"})
            self._open(weld_id, job, log_time_ns, stamp_ns)
        elif self.writer is not None and job:
            self.writer.set_job(job)
        self._last_phase = phase

    def record(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """A message arrived: write it into the open bag (or keep it in the pre-roll)."""
        msgtype, qos = self._types.get(topic, ("", ()))
        if not msgtype:
            self._report(f"message on unannounced topic {topic} dropped")
            return
        weld_id, self._status_weld_id = self._status_weld_id, None
        item = _Pending(topic, msgtype, log_time_ns, data, qos, weld_id)
        if self.writer is None or (self._closing is not None and self._after_end(item)):
            self._keep_pre_roll(item)
            return
        self._write(item)

    def _after_end(self, item: _Pending) -> bool:
        """Whether ``item`` came after the finished weld's DONE / ABORTED status.

        By header stamp when both have one (the machine stamps a tick's messages alike, and a
        recorder in its own process may take a tick's last sensor blocks after the status and
        after the next ``/clock``), else by log time.
        """
        assert self._closing is not None
        _, _, end_log_ns, end_stamp_ns = self._closing
        stamp = header_stamp_ns(item.data)
        if stamp is not None and end_stamp_ns is not None:
            return stamp > end_stamp_ns
        return item.log_time_ns > end_log_ns

    def finished(self, outcome: Mapping[str, Any], *, log_time_ns: int) -> None:
        """The status just recorded was DONE / ABORTED: close after ``close_delay_s``."""
        if self.writer is not None and self._closing is None:
            deadline = self.wall_clock() + self.config.close_delay_s
            self._closing = (dict(outcome), deadline, log_time_ns, self._last_status_stamp_ns)
            if self.config.close_delay_s == 0.0:
                self.tick()

    def tick(self) -> None:
        """Close a finished weld's bag once its close delay has passed (wall timer)."""
        if self._closing is not None and self.wall_clock() >= self._closing[1]:
            self.close(self._closing[0])

    def flush(self) -> None:
        """Flush the open bag (called periodically on a wall timer)."""
        if self.writer is not None and self.writer.failed is None:
            try:
                self.writer.flush()
            except BagError as exc:
                self._report(str(exc))

    def close(self, outcome: Mapping[str, Any] | None = None) -> Path | None:
        """Close the open bag (also at shutdown); returns its path."""
        writer, self.writer = self.writer, None
        self._closing = None
        if writer is None:
            return None
        try:
            path = writer.close(outcome=outcome)
        except BagError as exc:
            self._report(str(exc))
            self._state(BagState(writer.weld_id, BAG_TRUNCATED, str(writer.path), str(exc)))
            return None
        except Exception as exc:  # one weld's problem never stops the recorder
            self._report(f"bag {writer.path} not closed: {type(exc).__name__}: {exc}")
            self._state(BagState(writer.weld_id, BAG_TRUNCATED, str(writer.path), str(exc)))
            return None
        self._state(BagState(writer.weld_id, BAG_CLOSED, str(path)))
        self.on_closed(path)
        return path

    # -- internals -----------------------------------------------------------------------
    def _open(
        self, weld_id: str, job: Mapping[str, Any], log_time_ns: int, stamp_ns: int | None
    ) -> None:
        try:
            writer = WeldBagWriter(
                self.config.bag_config(), weld_id=weld_id, job=job, started=datetime.now(UTC)
            )
            writer.open()
        except Exception as exc:  # one weld's problem never stops the recorder
            reason = str(exc) if isinstance(exc, BagError) else f"{type(exc).__name__}: {exc}"
            self._report(f"weld {weld_id} not recorded: {reason}")
            self._pre_roll.clear()
            self._unrecorded_weld_id = weld_id
            self._state(BagState(weld_id, BAG_NOT_RECORDED, "", reason))
            return
        self.writer = writer
        self._state(BagState(weld_id, BAG_RECORDING, str(writer.path)))
        self.recorded = {}
        horizon = log_time_ns - round(self.config.pre_roll_s * 1e9)
        pending = [
            p
            for p in self._pre_roll
            if p.log_time_ns >= horizon
            and (stamp_ns is None or (header_stamp_ns(p.data) or stamp_ns) >= stamp_ns)
            and p.weld_id in (None, weld_id)  # not the last weld's final status
            and not _machine_at_rest(p)  # not the idle tick stamped at the weld's start
        ]
        self._pre_roll.clear()
        for item in pending:
            self._write(item)

    def _keep_pre_roll(self, item: _Pending) -> None:
        self._pre_roll.append(item)
        horizon = item.log_time_ns - round(self.config.pre_roll_s * 1e9)
        while self._pre_roll and self._pre_roll[0].log_time_ns < horizon:
            self._pre_roll.popleft()

    def _write(self, item: _Pending) -> None:
        writer = self.writer
        assert writer is not None
        try:
            writer.add_topic(item.topic, item.msgtype, qos=item.qos)
            writer.write(item.topic, item.log_time_ns, item.data)
        except BagError as exc:
            self.dropped += 1
            if self.dropped == 1 or self.dropped % 1000 == 0:
                self._report(f"{exc} ({self.dropped} messages dropped)")
            return
        self.recorded[item.topic] = self.recorded.get(item.topic, 0) + 1

    def _report(self, message: str) -> None:
        with contextlib.suppress(Exception):
            self.on_error(message)

    def _state(self, state: BagState) -> None:
        with contextlib.suppress(Exception):
            self.on_state(state)
