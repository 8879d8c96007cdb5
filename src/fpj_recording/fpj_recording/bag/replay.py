"""Open-loop re-run of fpj nodes on a recorded weld: the plan, the gate and the diff (no rclpy).

``fpj-replay`` (``fpj_tools.replay_main``) feeds a recorded bag into freshly started
deployable nodes (``tj_estimator``, ``temperature_mpc``, ``force_mpc``) in lock-step, the way
the machine feeds them (docs/design.md, "Time and lock-step"): tick by tick it publishes the
tick's sensor blocks, ``AxisState`` and ``WeldStatus``, then ``/clock``, and it moves on only
when every replayed node has acked the tick and its commands arrived. This module holds the
pure parts:

- :func:`build_plan` splits a bag into the replayed nodes' *inputs*, grouped by machine tick,
  and the recorded *outputs* of those nodes (what the re-run is compared with). A tick is an
  ``AxisState`` (one per machine tick, stamped with the tick's time). A message belongs to the
  first tick at or after which it can have been published: a ``WeldStatus`` at its stamp, a
  sample block not before its last sample was measured, and -- for a bag recorded by
  ``weld_recorder`` -- not before the tick whose ``AxisState`` was logged at the same time
  (the recorder logs a tick's messages at one log time; a TMS block's stamp is its first
  sample's measurement time, which precedes its arrival by the WLAN latency). Per topic the
  ticks never go backwards (the recorded order). A bag written by other tools (log time =
  stamp, or any later time) gets the same grouping from the stamps.
- :class:`ReplayGate`: the lock-step condition (acks and counted commands).
- :func:`diff_outputs`: recorded vs replayed output messages, paired by header stamp.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from fpj_common import participants, topics

from .errors import BagConfigError, MissingTopicError, UnknownTypeError
from .recording import header_stamp_ns
from .typestore import WELD_TOPIC_TYPES, fpj_typestore

if TYPE_CHECKING:
    from .reader import BagMessage, WeldBagReader


@dataclass(frozen=True)
class NodeIO:
    """The topics a replayable node subscribes (inputs) and publishes (outputs)."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]


#: the deployable nodes fpj-replay can re-run, in the order they are created (that of
#: ``fpj_studies.graph``: the executor then orders their timers as in the recorded run)
NODES: dict[str, NodeIO] = {
    participants.FORCE_MPC: NodeIO(
        (topics.FORCE_TORQUE, topics.TOOL_TEMPERATURE, topics.AXIS_STATE, topics.WELD_STATUS,
         topics.FORCE_SETPOINT),
        (topics.PLUNGE_COMMAND, topics.FORCE_MPC_DIAGNOSTICS),
    ),
    participants.TEMPERATURE_MPC: NodeIO(
        (topics.TOOL_TEMPERATURE, topics.FORCE_TORQUE, topics.AXIS_STATE, topics.WELD_STATUS,
         topics.TEMPERATURE_SETPOINT),
        (topics.SPINDLE_COMMAND, topics.TEMPERATURE_MPC_DIAGNOSTICS),
    ),
    participants.TJ_ESTIMATOR: NodeIO(
        (topics.TOOL_TEMPERATURE, topics.AXIS_STATE, topics.WELD_STATUS),
        (topics.THERMAL_ESTIMATE, topics.TEMPERATURE_SETPOINT),
    ),
}  # fmt: skip
#: what every replay needs in the bag (a tick is an AxisState; activation comes from the status)
REQUIRED = (topics.AXIS_STATE, topics.WELD_STATUS)
#: topics that are only optional inputs (a bag without set-points is fine)
OPTIONAL_INPUTS = (topics.TEMPERATURE_SETPOINT, topics.FORCE_SETPOINT)
#: publication order within a machine tick (the machine's, docs/design.md)
TICK_ORDER = (
    topics.FORCE_TORQUE,
    topics.TOOL_TEMPERATURE,
    topics.AXIS_STATE,
    topics.WELD_STATUS,
    topics.TEMPERATURE_SETPOINT,
    topics.FORCE_SETPOINT,
)
BLOCK_TOPICS = (topics.FORCE_TORQUE, topics.TOOL_TEMPERATURE)
#: fields never compared: wall-clock solve times and the per-process command numbering
IGNORED_FIELDS = frozenset({"solve_time_ms", "sequence", "source"})
#: a stamp this close to a tick belongs to it (stamps are integer ns on the wire)
STAMP_SLACK_NS = 1000


def parse_nodes(text: str) -> tuple[str, ...]:
    """``"tj_estimator,temperature_mpc"`` -> the node names, in creation order.

    Raises:
        BagConfigError: empty, unknown or repeated names.
    """
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in NODES]
    if not names or unknown or len(set(names)) != len(names):
        msg = f"--nodes takes distinct names of {', '.join(NODES)}, got {text!r}"
        raise BagConfigError(msg)
    return tuple(n for n in NODES if n in names)


@dataclass(frozen=True)
class Tick:
    """One machine tick of the recording: its time and the input messages published in it."""

    time_ns: int
    messages: tuple[BagMessage, ...]


@dataclass
class ReplayPlan:
    """What a replay publishes and what it compares with (see :func:`build_plan`)."""

    nodes: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    ticks: list[Tick]
    #: recorded messages of the replayed nodes' outputs in the bag, per topic (log-time order)
    recorded_outputs: dict[str, list[BagMessage]]
    #: other recorded weld topics, copied into the new bag as they are
    passthrough: list[BagMessage]
    topic_types: dict[str, str]
    weld_id: str
    job: dict[str, Any]
    outcome: dict[str, Any] | None
    tick_s: float = field(default=0.0)

    @property
    def message_count(self) -> int:
        """Input messages the replay publishes."""
        return sum(len(t.messages) for t in self.ticks)


def _check_topics(reader: WeldBagReader, nodes: Sequence[str]) -> tuple[list[str], list[str]]:
    inputs = sorted({t for n in nodes for t in NODES[n].inputs}, key=TICK_ORDER.index)
    outputs = [t for n in nodes for t in NODES[n].outputs]
    inputs = [t for t in inputs if t not in outputs]
    store = fpj_typestore()
    for topic in (*inputs, *outputs):
        summary = reader.topics.get(topic)
        if summary is None:
            continue
        expected = WELD_TOPIC_TYPES[topic]
        if summary.msgtype != expected:
            msg = f"{reader.path}: {topic} has type {summary.msgtype}, expected {expected}"
            raise UnknownTypeError(msg)
        if summary.type_hash and summary.type_hash != store.hash_rihs01(expected):
            msg = (
                f"{reader.path}: {topic} was recorded with another definition of {expected} "
                f"({summary.type_hash}), not the one these nodes use"
            )
            raise UnknownTypeError(msg)
    missing = [
        t
        for t in inputs
        if t not in OPTIONAL_INPUTS and not (t in reader.topics and reader.topics[t].count)
    ]
    if missing:
        msg = f"{reader.path}: no messages on {', '.join(missing)} (needed by {', '.join(nodes)})"
        raise MissingTopicError(msg)
    return inputs, outputs


def _last_sample_ns(reader: WeldBagReader, message: BagMessage) -> int:
    decoded = reader.decode(message)
    values = (
        decoded.temperature_c
        if message.topic == topics.TOOL_TEMPERATURE
        else (decoded.axial_force_n)
    )
    stamp = int(decoded.header.stamp.sec) * 10**9 + int(decoded.header.stamp.nanosec)
    return stamp + round(max(len(values) - 1, 0) * float(decoded.sample_period_s) * 1e9)


def build_plan(reader: WeldBagReader, nodes: Sequence[str]) -> ReplayPlan:
    """The inputs of ``nodes`` grouped by tick, and their recorded outputs (module docstring).

    Raises:
        MissingTopicError: an input the nodes need is not in the bag.
        UnknownTypeError: a topic has another type (or definition) than the nodes use.
    """
    inputs, outputs = _check_topics(reader, nodes)
    axis_stamps: list[int] = []
    axis_logs: list[int] = []
    by_topic: dict[str, list[BagMessage]] = {t: [] for t in inputs}
    # outputs the bag does not have (a bag fpj did not record) have nothing to compare with
    recorded: dict[str, list[BagMessage]] = {t: [] for t in outputs if t in reader.topics}
    passthrough: list[BagMessage] = []
    for message in reader.messages():
        if message.topic in by_topic:
            by_topic[message.topic].append(message)
        elif message.topic in recorded:
            recorded[message.topic].append(message)
        elif (
            message.topic in WELD_TOPIC_TYPES
            and message.msgtype == (WELD_TOPIC_TYPES[message.topic])
        ):
            passthrough.append(message)
    stamped = []
    for message in by_topic[topics.AXIS_STATE]:
        stamp = header_stamp_ns(message.data)
        if stamp is None:
            msg = f"{reader.path}: an {topics.AXIS_STATE} message cannot be read"
            raise UnknownTypeError(msg)
        stamped.append((stamp, message.log_time_ns))
    stamped.sort()
    axis_stamps = [s for s, _ in stamped]
    axis_logs = [lg for _, lg in stamped]
    # the AxisState log times are non-decreasing with the ticks for a recorder's bag; a bag
    # whose log times disagree with the stamps gets the stamp rule alone
    logs_usable = all(b >= a for a, b in itertools.pairwise(axis_logs))
    n_ticks = len(axis_stamps)
    grouped: list[list[BagMessage]] = [[] for _ in range(n_ticks)]
    for topic in inputs:
        floor = 0
        for message in by_topic[topic]:
            stamp = (
                _last_sample_ns(reader, message)
                if topic in BLOCK_TOPICS
                else header_stamp_ns(message.data)
            )
            if stamp is None:
                msg = f"{reader.path}: a {topic} message cannot be read"
                raise UnknownTypeError(msg)
            earliest = stamp
            index = bisect.bisect_left(axis_stamps, earliest - STAMP_SLACK_NS)
            if logs_usable and topic != topics.AXIS_STATE:
                index = max(index, bisect.bisect_left(axis_logs, message.log_time_ns))
            index = max(index, floor)
            floor = index
            if index < n_ticks:
                grouped[index].append(message)  # later than the last tick: not replayed
    ticks = [
        Tick(stamp, tuple(sorted(msgs, key=lambda m: TICK_ORDER.index(m.topic))))
        for stamp, msgs in zip(axis_stamps, grouped, strict=True)
    ]
    diffs = np.diff(np.array(axis_stamps, dtype=np.int64))
    tick_s = float(np.median(diffs)) * 1e-9 if diffs.size else 0.0
    topic_types = {t: WELD_TOPIC_TYPES[t] for t in (*inputs, *outputs)}
    topic_types.update({m.topic: m.msgtype for m in passthrough})
    return ReplayPlan(
        nodes=tuple(nodes),
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        ticks=ticks,
        recorded_outputs=recorded,
        passthrough=passthrough,
        topic_types=topic_types,
        weld_id=reader.weld_id,
        job=dict(reader.job or {}),
        outcome=reader.outcome,
        tick_s=tick_s,
    )


def to_ns(time_s: float) -> int:
    """Sim time in integer nanoseconds (rounded, like ``builtin_interfaces/Time``)."""
    return round(time_s * 1e9)


class ReplayGate:
    """The machine's lock-step condition for the replayed participants (docs/design.md).

    The replay moves past tick time ``t`` only when every participant's last ack has
    ``next_step > t`` and every command counted in it has arrived.
    """

    def __init__(self, participants: Iterable[str]) -> None:
        """Gate on ``participants`` (node names)."""
        self._next: dict[str, int | None] = dict.fromkeys(participants)
        self._acked: dict[str, int] = dict.fromkeys(self._next, 0)
        self._received: dict[str, int] = dict.fromkeys(self._next, 0)

    def on_ack(self, participant: str, next_step_ns: int, commands_sent: int) -> None:
        """Record a ``LockstepAck`` (acks of other nodes are ignored)."""
        if participant in self._next:
            self._next[participant] = next_step_ns
            self._acked[participant] = max(self._acked[participant], commands_sent)

    def on_command(self, source: str, sequence: int) -> None:
        """Record a command numbered ``sequence`` by ``source``."""
        if source in self._received:
            self._received[source] = max(self._received[source], sequence)

    def waiting_for(self, time_ns: int) -> list[str]:
        """Participants that keep the replay at ``time_ns``."""
        return [
            name
            for name, next_ns in self._next.items()
            if next_ns is None or next_ns <= time_ns or self._received[name] < self._acked[name]
        ]


# -- the diff -------------------------------------------------------------------------------
def _values(msg: Any, prefix: str = "") -> dict[str, Any]:
    """Compared fields of a decoded message: numbers, bools, strings, arrays (flattened)."""
    out: dict[str, Any] = {}
    for name in msg.__dataclass_fields__:
        if name.startswith("__") or name == "header" or name in IGNORED_FIELDS:
            continue
        value = getattr(msg, name)
        if hasattr(value, "__dataclass_fields__"):
            out.update(_values(value, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = value
    return out


def _difference(a: Any, b: Any) -> float:
    """|a - b| (NaN = NaN is 0, NaN vs a number inf; strings: 0 or inf; arrays: the max)."""
    if isinstance(a, str) or isinstance(b, str):
        return 0.0 if a == b else math.inf
    xa = np.atleast_1d(np.asarray(a, dtype=np.float64))
    xb = np.atleast_1d(np.asarray(b, dtype=np.float64))
    if xa.shape != xb.shape:
        return math.inf
    if xa.size == 0:
        return 0.0
    both_nan = np.isnan(xa) & np.isnan(xb)
    with np.errstate(invalid="ignore"):
        d = np.abs(xa - xb)
    d = np.where(both_nan, 0.0, np.where(np.isnan(d), math.inf, d))
    return float(d.max())


@dataclass(frozen=True)
class FieldDiff:
    """Differences of one field over the paired messages of a topic."""

    field: str
    max_abs: float
    rms: float
    first_time_s: float  # first stamp where the difference exceeds the tolerance (NaN: none)


@dataclass(frozen=True)
class TopicDiff:
    """Recorded vs replayed messages of one output topic."""

    topic: str
    recorded: int
    replayed: int
    paired: int
    fields: tuple[FieldDiff, ...]
    tolerance: float
    #: replayed messages stamped before the first / after the last recorded one (the
    #: recorder opens a bag at the PLUNGE status and may miss a step of that first tick)
    outside_span: int = 0

    @property
    def max_abs(self) -> float:
        """The largest difference of any field (0 when every value is equal)."""
        return max((f.max_abs for f in self.fields), default=0.0)

    @property
    def first_time_s(self) -> float:
        """First stamp at which a field differs beyond the tolerance (NaN: none)."""
        times = [f.first_time_s for f in self.fields if math.isfinite(f.first_time_s)]
        return min(times, default=math.nan)

    @property
    def equal(self) -> bool:
        """Same messages at the same stamps, every field within the tolerance."""
        counts = self.recorded == self.replayed - self.outside_span == self.paired
        return counts and all(f.max_abs <= self.tolerance for f in self.fields)


def diff_outputs(
    recorded: Mapping[str, Sequence[tuple[int, Any]]],
    replayed: Mapping[str, Sequence[tuple[int, Any]]],
    *,
    tolerance: float = 0.0,
) -> list[TopicDiff]:
    """Compare (stamp ns, decoded message) lists per topic, paired by stamp.

    A message whose stamp has no partner counts in ``recorded`` / ``replayed`` but not in
    ``paired``; replayed messages stamped outside the recorded ones' span are counted apart
    (``outside_span``) and are no difference; a difference beyond ``tolerance`` (absolute,
    in the field's unit) gives the field's first time of difference.

    Raises:
        BagConfigError: the tolerance is negative or not finite.
    """
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        msg = f"tolerance must be finite and >= 0, got {tolerance}"
        raise BagConfigError(msg)
    out = []
    for topic in recorded:
        old = {stamp: msg for stamp, msg in recorded[topic]}
        new = {stamp: msg for stamp, msg in replayed.get(topic, ())}
        stamps = sorted(old.keys() & new.keys())
        span = (min(old), max(old)) if old else None
        outside = sum(1 for t in new if span is None or not span[0] <= t <= span[1])
        per_field: dict[str, list[float]] = {}
        first: dict[str, float] = {}
        for stamp in stamps:
            a, b = _values(old[stamp]), _values(new[stamp])
            for name in a.keys() | b.keys():
                d = _difference(a.get(name), b.get(name)) if name in a and name in b else math.inf
                per_field.setdefault(name, []).append(d)
                if d > tolerance and name not in first:
                    first[name] = stamp * 1e-9
        fields = []
        for name in sorted(per_field):
            values = np.array(per_field[name], dtype=np.float64)
            finite = values[np.isfinite(values)]
            rms = float(np.sqrt(np.mean(values**2))) if finite.size == values.size else math.inf
            fields.append(FieldDiff(name, float(values.max()), rms, first.get(name, math.nan)))
        out.append(
            TopicDiff(topic, len(old), len(new), len(stamps), tuple(fields), tolerance, outside)
        )
    return out


def format_diff(diffs: Sequence[TopicDiff]) -> str:
    """The diff report: one line per topic, then the fields that differ."""
    lines = []
    for d in diffs:
        counts = f"{d.paired} paired ({d.recorded} recorded, {d.replayed} replayed)"
        if d.outside_span:
            counts += f", {d.outside_span} replayed outside the recorded span"
        if d.equal:
            lines.append(f"{d.topic}: identical within {d.tolerance:g}, {counts}")
            continue
        first = f", first at {d.first_time_s:.3f} s" if math.isfinite(d.first_time_s) else ""
        lines.append(f"{d.topic}: DIFFERS, max |Δ| {d.max_abs:.6g}{first}; {counts}")
        for f in d.fields:
            if f.max_abs > d.tolerance:
                at = f"{f.first_time_s:.3f} s" if math.isfinite(f.first_time_s) else "-"
                lines.append(
                    f"    {f.field:<28} max |Δ| {f.max_abs:<12.6g} RMS {f.rms:<12.6g} first {at}"
                )
    return "\n".join(lines)
