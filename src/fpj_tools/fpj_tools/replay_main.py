"""``fpj-replay``: re-run deployable nodes open-loop on a recorded weld and diff their outputs.

The named nodes (``tj_estimator``, ``temperature_mpc``, ``force_mpc``: the nodes of
``fpj_thermal`` / ``fpj_control`` as ``ros2 run`` starts them) run in this process on one
events executor with ``use_sim_time``. A driver node feeds them the recorded sensor blocks,
axis states and weld statuses tick by tick and drives ``/clock``, in the machine's lock-step
protocol (docs/design.md): it moves past a tick only when every replayed node acked it and its
commands arrived. What they publish goes into a new bag (with the recorded inputs and the
other recorded weld topics), and the outputs are compared with the recorded ones
(``fpj_recording.bag.replay``). Exit 0: identical within the tolerance; 1: they differ;
2: bad input.

Every topic of this process is remapped under a private prefix (``/fpj_replay_<pid>``), so
a replay never commands a machine that runs on the same ROS domain, and a live machine's
``/clock`` or sensors never reach the replayed nodes. Nothing of the simulator is imported.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fpj_common import participants, qos, topics
from fpj_recording.bag.errors import BagConfigError, BagError
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.replay import (
    NODES,
    ReplayGate,
    ReplayPlan,
    build_plan,
    diff_outputs,
    format_diff,
    parse_nodes,
)
from fpj_recording.bag.typestore import fpj_typestore
from fpj_recording.bag.writer import WeldBagConfig, WeldBagWriter

EXIT_SAME, EXIT_DIFFERENT, EXIT_ERROR = 0, 1, 2
#: the lock-step participant (and node) names of the replayable nodes
COMMAND_TOPICS = (topics.SPINDLE_COMMAND, topics.PLUNGE_COMMAND)


class ReplayError(BagError):
    """The replay could not run to its end (a node did not come up or stopped acking)."""


def parse_param(text: str, nodes: Sequence[str]) -> tuple[str, str, Any]:
    """``node:name:=value`` -> (node, name, value); the value is YAML (``1.5``, ``true``, ``x``).

    Raises:
        BagConfigError: malformed, or a node that is not replayed.
    """
    from ruamel.yaml import YAML, YAMLError

    head, sep, raw = text.partition(":=")
    node, colon, name = head.partition(":")
    if not (sep and colon and node and name):
        msg = f"--param takes node:name:=value, got {text!r}"
        raise BagConfigError(msg)
    if node not in nodes:
        msg = f"--param {text!r}: {node} is not replayed (--nodes {','.join(nodes)})"
        raise BagConfigError(msg)
    try:
        value = YAML(typ="safe").load(raw) if raw.strip() else ""
    except YAMLError:
        value = raw
    if isinstance(value, str) and value.lower() in ("nan", ".nan"):
        value = math.nan
    if not isinstance(value, bool | int | float | str | list):
        value = raw
    return node, name, value


def _remaps(prefix: str) -> list[str]:
    names = {*topics.WELD_TOPICS, topics.LOCKSTEP_ACK, topics.CLOCK}
    args = ["--ros-args"]
    for name in sorted(names):
        args += ["-r", f"{name}:={prefix}{name}"]
    return args


class Replay:
    """The replayed nodes and the driver in one private rclpy context (see module docstring)."""

    def __init__(
        self,
        plan: ReplayPlan,
        writer: WeldBagWriter,
        params: dict[str, dict[str, Any]],
        *,
        ack_timeout_s: float = 10.0,
        log_level: str = "error",
    ) -> None:
        """Create the context, the driver and the nodes (nothing runs before :meth:`run`)."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from rosgraph_msgs.msg import Clock as ClockMsg

        from fpj_common.dds import use_fpj_dds_profiles
        from fpj_common.messages import message_class
        from fpj_interfaces.msg import LockstepAck
        from fpj_recording.weld_recorder_node import to_bag_qos

        self.plan, self.writer, self.ack_timeout_s = plan, writer, ack_timeout_s
        self.gate = ReplayGate(plan.nodes)
        self.context = Context()
        use_fpj_dds_profiles()
        prefix = f"/fpj_replay_{os.getpid()}"
        rclpy.init(args=[*_remaps(prefix), "--log-level", log_level], context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Any] = []
        try:
            self.driver = Node("fpj_replay", context=self.context)
            self.nodes.append(self.driver)
            self._clock_msg = ClockMsg
            self._pub_clock = self.driver.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK)
            self._pubs = {
                topic: self.driver.create_publisher(
                    message_class(plan.topic_types[topic]), topic, qos.profile_for(topic)
                )
                for topic in plan.inputs
            }
            for topic, msgtype in plan.topic_types.items():
                writer.add_topic(topic, msgtype, qos=[to_bag_qos(qos.profile_for(topic))])
            writer.add_topic(
                topics.LOCKSTEP_ACK,
                "fpj_interfaces/msg/LockstepAck",
                qos=[to_bag_qos(qos.LOCKSTEP)],
            )
            self.replayed: dict[str, list[tuple[int, bytes]]] = {t: [] for t in plan.outputs}
            for topic in plan.outputs:
                self.driver.create_subscription(
                    message_class(plan.topic_types[topic]),
                    topic,
                    self._output_callback(topic),
                    qos.profile_for(topic),
                    raw=True,
                )
            self.driver.create_subscription(
                LockstepAck, topics.LOCKSTEP_ACK, self._on_ack, qos.LOCKSTEP, raw=True
            )
            self._ack_type = LockstepAck
            for name in plan.nodes:  # creation order of fpj_studies.graph
                overrides = {"use_sim_time": True, **params.get(name, {})}
                node_type = _node_type(name)
                try:
                    node = node_type(
                        context=self.context,
                        parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
                    )
                except Exception as exc:  # invalid value, wrong type: the node refuses to start
                    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                    msg = f"{name} refused its parameters: {text}"
                    raise BagConfigError(msg) from None
                self.nodes.append(node)
                unknown = [k for k in overrides if not node.has_parameter(k)]
                if unknown:
                    msg = f"{name} has no parameter {', '.join(unknown)}"
                    raise BagConfigError(msg)
        except BaseException:
            for node in self.nodes:
                node.destroy_node()
            self.context.try_shutdown()
            raise
        for node in self.nodes:
            self.executor.add_node(node)
        self.now_ns = 0
        self._count_takes(prefix)

    # -- callbacks -------------------------------------------------------------------------
    def _output_callback(self, topic: str) -> Any:
        from rclpy.serialization import deserialize_message

        from fpj_common.messages import message_class

        command_type = message_class(self.plan.topic_types[topic])

        def on_message(data: bytes) -> None:
            self.replayed[topic].append((self.now_ns, data))
            self.writer.write(topic, self.now_ns, data)
            if topic in COMMAND_TOPICS:
                cmd = deserialize_message(data, command_type)
                self.gate.on_command(cmd.source, int(cmd.sequence))

        return on_message

    def _on_ack(self, data: bytes) -> None:
        from rclpy.serialization import deserialize_message

        ack = deserialize_message(data, self._ack_type)
        next_ns = ack.next_step.sec * 1_000_000_000 + ack.next_step.nanosec
        self.gate.on_ack(ack.participant, next_ns, int(ack.commands_sent))
        if ack.participant in self.plan.nodes:
            self.writer.write(topics.LOCKSTEP_ACK, self.now_ns, data)

    # -- driving -----------------------------------------------------------------------------
    def _count_takes(self, prefix: str) -> None:
        """Count what the replayed nodes take, per topic (their subscription callbacks)."""
        self.taken: dict[str, int] = {}
        self.readers: dict[str, int] = {}
        watched = {f"{prefix}{t}": t for t in (*self.plan.inputs, topics.CLOCK)}
        for node in self.nodes[1:]:
            for sub in node.subscriptions:
                topic = watched.get(sub.topic_name)
                if topic is None:
                    continue
                self.readers[topic] = self.readers.get(topic, 0) + 1
                self.taken.setdefault(topic, 0)
                sub.callback = self._counted(topic, sub.callback)
        self.expected = dict.fromkeys(self.taken, 0)

    def _counted(self, topic: str, callback: Any) -> Any:
        def take(*args: Any) -> Any:
            self.taken[topic] += 1
            return callback(*args)

        return take

    def _all_taken(self) -> bool:
        return all(self.taken[t] >= n for t, n in self.expected.items())

    def _publish(self, topic: str, data: bytes) -> None:
        self._pubs[topic].publish(data)
        self.expected[topic] = self.expected.get(topic, 0) + self.readers.get(topic, 0)

    def _spin_until(self, done: Any, timeout_s: float, what: Any) -> None:
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                raise ReplayError(what())
            self.executor.spin_once(timeout_sec=0.05)

    def _publish_clock(self, time_ns: int) -> None:
        sec, nanosec = divmod(time_ns, 1_000_000_000)
        clock = self._clock_msg()
        clock.clock.sec, clock.clock.nanosec = sec, nanosec
        self._pub_clock.publish(clock)
        self.expected[topics.CLOCK] = self.expected.get(topics.CLOCK, 0) + self.readers.get(
            topics.CLOCK, 0
        )

    def run(self) -> None:
        """Publish every tick in lock-step until the last one is acked.

        Per tick: the tick's inputs, until every replayed node took them; then ``/clock``,
        until every node took it, acked the tick (``next_step`` beyond it) and its counted
        commands arrived. Each step thus sees exactly its tick's messages, whatever order
        the executor takes them in.

        Raises:
            ReplayError: the nodes did not come up, or a node stopped acking.
        """
        wanted = {t: sum(t in NODES[n].inputs for n in self.plan.nodes) for t in self._pubs}

        def discovered() -> bool:
            matched = all(self._pubs[t].get_subscription_count() >= n for t, n in wanted.items())
            return matched and not self.gate.waiting_for(0)

        self._spin_until(discovered, 10.0, lambda: "the replayed nodes did not come up in 10 s")
        timeout = self.ack_timeout_s
        for tick in self.plan.ticks:
            for message in tick.messages:
                self._publish(message.topic, message.data)
                self.writer.write(message.topic, message.log_time_ns, message.data)
            at = f"sim time {tick.time_ns * 1e-9:.3f} s"
            self._spin_until(self._all_taken, timeout, lambda at=at: f"inputs at {at} not taken")
            self.now_ns = tick.time_ns
            self._publish_clock(tick.time_ns)
            self._spin_until(
                lambda: self._all_taken() and not self.gate.waiting_for(self.now_ns),
                timeout,
                lambda at=at: (
                    f"{', '.join(self.gate.waiting_for(self.now_ns))} did not ack {at} within "
                    f"{timeout:g} s of wall time"
                ),
            )
        # the outputs of the last step may still be in flight behind its ack
        until = time.monotonic() + 0.2
        while time.monotonic() < until:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        """Destroy the nodes and the context."""
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


def _node_type(name: str) -> Any:
    if name == participants.TJ_ESTIMATOR:
        from fpj_thermal.tj_estimator_node import TjEstimatorNode

        return TjEstimatorNode
    if name == participants.TEMPERATURE_MPC:
        from fpj_control.temperature_mpc_node import TemperatureMpcNode

        return TemperatureMpcNode
    from fpj_control.force_mpc_node import ForceMpcNode

    return ForceMpcNode


def _decoded(store: Any, msgtype: str, rows: Sequence[tuple[int, bytes]]) -> list[Any]:
    from fpj_recording.bag.recording import header_stamp_ns

    return [(header_stamp_ns(data), store.deserialize_cdr(data, msgtype)) for _, data in rows]


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-replay``."""
    parser = argparse.ArgumentParser(
        prog="fpj-replay",
        description="Re-run fpj nodes open-loop on a recorded weld bag, lock-step on its "
        "sensor, axis and status streams; record their outputs and diff them with the "
        "recorded ones (exit 0 identical, 1 different, 2 error).",
    )
    parser.add_argument("bag", help="recorded weld bag (folder, .mcap or .db3)")
    parser.add_argument(
        "--nodes",
        default=participants.TJ_ESTIMATOR,
        help=f"comma-separated nodes to re-run: {', '.join(NODES)} (default tj_estimator)",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE:NAME:=VALUE",
        help="a parameter of a replayed node (repeatable)",
    )
    parser.add_argument("-o", "--output", required=True, metavar="NEW_BAG", help="new bag folder")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument(
        "--tolerance",
        type=float,
        default=0.0,
        help="absolute difference still counted as equal (default 0: bit-identical)",
    )
    parser.add_argument("--allow-truncated", action="store_true", help="replay a truncated bag")
    parser.add_argument(
        "--ack-timeout", type=float, default=10.0, metavar="S", help="wall s per tick at most"
    )
    parser.add_argument("--verbose", action="store_true", help="the nodes' log output")
    return parser


def replay(args: argparse.Namespace) -> int:
    """Run one replay; returns the exit code (raises BagError on bad input)."""
    nodes = parse_nodes(args.nodes)
    params: dict[str, dict[str, Any]] = {}
    for text in args.param:
        node, name, value = parse_param(text, nodes)
        params.setdefault(node, {})[name] = value
    out = Path(args.output)
    if out.exists():
        msg = f"{out} exists already, not overwriting"
        raise BagConfigError(msg)
    if not (math.isfinite(args.ack_timeout) and args.ack_timeout > 0):
        msg = f"--ack-timeout must be > 0, got {args.ack_timeout}"
        raise BagConfigError(msg)
    with WeldBagReader(Path(args.bag), allow_truncated=args.allow_truncated) as reader:
        plan = build_plan(reader, nodes)
    if not plan.ticks:
        msg = f"{args.bag}: no machine ticks to replay"
        raise BagConfigError(msg)
    writer = WeldBagWriter(
        WeldBagConfig(out.parent, storage=args.storage),
        weld_id=plan.weld_id or out.name,
        job=plan.job,
    )
    writer.path = out  # the bag folder the user named (not <weld id>_<UTC start>)
    wall0 = time.monotonic()
    with writer:
        rep = Replay(
            plan,
            writer,
            params,
            ack_timeout_s=args.ack_timeout,
            log_level="info" if args.verbose else "fatal",
        )
        try:
            rep.run()
        finally:
            rep.close()
        for message in plan.passthrough:
            writer.write(message.topic, message.log_time_ns, message.data)
        outcome = dict(plan.outcome or {})
        outcome["replay_of"] = str(args.bag)
        outcome["replayed_nodes"] = ",".join(nodes)
        writer.close(outcome=outcome)
    wall = time.monotonic() - wall0
    store = fpj_typestore()
    recorded = {
        t: _decoded(store, plan.topic_types[t], [(m.log_time_ns, m.data) for m in msgs])
        for t, msgs in plan.recorded_outputs.items()
    }
    replayed = {t: _decoded(store, plan.topic_types[t], rows) for t, rows in rep.replayed.items()}
    diffs = diff_outputs(recorded, replayed, tolerance=args.tolerance)
    span = (plan.ticks[-1].time_ns - plan.ticks[0].time_ns) * 1e-9
    print(
        f"fpj-replay: {', '.join(nodes)} on {len(plan.ticks)} ticks ({span:.1f} s sim time) "
        f"in {wall:.1f} s wall; new bag {out}"
    )
    print(format_diff(diffs))
    for topic in plan.outputs:
        if topic not in plan.recorded_outputs:
            print(f"{topic}: not in the recorded bag, {len(rep.replayed[topic])} replayed")
    return EXIT_SAME if all(d.equal for d in diffs) else EXIT_DIFFERENT


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fpj-replay``; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return replay(args)
    except BagError as exc:
        print(f"fpj-replay: error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        print(f"fpj-replay: error:{where}: {exc.strerror or exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("fpj-replay: interrupted", file=sys.stderr)
    return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
