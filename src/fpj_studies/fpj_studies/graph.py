"""The whole fpj graph in one process: every node on one executor, no launch, no subprocess.

:class:`InProcessGraph` creates the machine, the force MPC, the temperature MPC, the T_J
estimator and the weld recorder in a private rclpy context, starts welds through the machine's
``StartWeld`` service and spins until the weld is DONE / ABORTED and its bag is closed. Without
bags (``record_bags=False``, large studies) there is no recorder: the weld's machine messages
are kept in memory as the machine publishes them (``fpj_recording.bag.memory.MemoryWeldLog``)
and the run ends with the weld's terminal status. The output folder is checked before any node
starts; a weld whose bag the recorder reports (on ``/diagnostics``) as not recorded or
truncated ends the wait with a :class:`GraphError` once the weld is over (never a wait for a
bag that will not come). In lock-step mode the run is deterministic for a seed and as fast as
the graph allows.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from fpj_common import participants, qos, topics
from fpj_common.dds import use_fpj_dds_profiles
from fpj_common.jobs import WeldJobSpec
from fpj_common.phases import FINISHED, PHASE_NAMES
from fpj_control.core.profiles import CONTROLLER_PROFILES, DEFAULT_PROFILE, start_sequence
from fpj_control.force_mpc_node import ForceMpcNode
from fpj_control.mpc_node import PROFILE_PARAM
from fpj_control.temperature_mpc_node import TemperatureMpcNode
from fpj_interfaces.srv import StartWeld
from fpj_recording.bag.memory import MemoryWeldLog
from fpj_recording.bag.recording import (
    BAG_NOT_RECORDED,
    BAG_TRUNCATED,
    BagState,
    output_dir_problem,
)
from fpj_recording.weld_recorder_node import WeldRecorder, bag_state_from_msg
from fpj_sim import conversions
from fpj_sim.machine_node import MachineNode
from fpj_studies.errors import GraphError
from fpj_thermal.tj_estimator_node import TjEstimatorNode

#: name of each participating node (their lock-step name is their node name)
PARTICIPANTS = participants.LOCKSTEP_PARTICIPANTS
ParamValues = Mapping[str, Any]


def checked_temperature_model(profile: str, path: Path) -> Path:
    """``path`` resolved, once the temperature MPC of ``profile`` would accept it.

    For the node's ``model_path`` parameter: the file must be a temperature model that the
    profile takes (the paper profile refuses a model with the slow mode).

    Raises:
        GraphError: otherwise, one line.
    """
    from fpj_control.core.profiles import temperature_config
    from fpj_control.core.temperature_model import load_temperature_model
    from fpj_control.errors import ControlError

    try:
        temperature_config(profile, model=load_temperature_model(path))
    except (ControlError, OSError) as exc:
        msg = f"temperature model {str(path)!r} for profile {profile!r}: {exc}"
        raise GraphError(msg) from None
    return path.resolve()


@dataclass(frozen=True)
class GraphOptions:
    """How to run the graph.

    Attributes:
        output_dir: folder of the weld bags (unused without bags).
        record_bags: run the weld recorder and write a bag per weld; ``False`` keeps each
            weld's machine messages in memory instead (:attr:`WeldRun.log`).
        clock_mode: ``lockstep`` (deterministic, as fast as possible) or ``realtime``.
        real_time_factor: sim seconds per wall second in realtime mode.
        storage: bag storage, ``mcap`` or ``sqlite3``.
        machine, force_mpc, temperature_mpc, tj_estimator, recorder: extra parameters of
            each node (override the defaults and what the options set).
        domain_id: ROS domain of the private context (``None``: ``ROS_DOMAIN_ID``).
        weld_timeout_s: longest wall time of one weld.
        executor: ``events`` (rclpy's C++ events executor, about twice as fast) or
            ``single`` (the classic SingleThreadedExecutor); both give the same weld.
        log_level: level of the nodes' log output (``debug`` .. ``fatal``).
        controller_profile: the ``controller_profile`` of both MPC nodes, ``fpj`` or
            ``paper`` (``core/profiles.py``; a node's own parameters override it), and the
            machine's start sequence that profile asks for (``start_sequence``; ``machine``
            overrides it).
    """

    output_dir: Path | None
    record_bags: bool = True
    clock_mode: str = "lockstep"
    real_time_factor: float = 1.0
    storage: str = "mcap"
    machine: ParamValues = field(default_factory=dict)
    force_mpc: ParamValues = field(default_factory=dict)
    temperature_mpc: ParamValues = field(default_factory=dict)
    tj_estimator: ParamValues = field(default_factory=dict)
    recorder: ParamValues = field(default_factory=dict)
    domain_id: int | None = None
    weld_timeout_s: float = 900.0
    executor: str = "events"
    log_level: str = "warn"
    controller_profile: str = DEFAULT_PROFILE

    def __post_init__(self) -> None:
        if self.clock_mode not in ("lockstep", "realtime"):
            msg = f"clock_mode must be lockstep or realtime, got {self.clock_mode!r}"
            raise GraphError(msg)
        if self.log_level not in ("debug", "info", "warn", "error", "fatal"):
            msg = f"log_level must be debug, info, warn, error or fatal, got {self.log_level!r}"
            raise GraphError(msg)
        if self.executor not in ("events", "single"):
            msg = f"executor must be events or single, got {self.executor!r}"
            raise GraphError(msg)
        if self.record_bags and self.output_dir is None:
            msg = "output_dir is needed to record bags"
            raise GraphError(msg)
        if self.controller_profile not in CONTROLLER_PROFILES:
            choices = " or ".join(CONTROLLER_PROFILES)
            msg = f"controller_profile must be {choices}, got {self.controller_profile!r}"
            raise GraphError(msg)
        if not (math.isfinite(self.real_time_factor) and self.real_time_factor > 0):
            msg = f"real_time_factor must be > 0, got {self.real_time_factor}"
            raise GraphError(msg)


@dataclass(frozen=True)
class Progress:
    """What the runner reports while a weld runs."""

    sim_time_s: float
    phase: str
    seam_fraction: float
    tool_temperature_c: float
    axial_force_n: float
    spindle_speed_rpm: float


@dataclass(frozen=True)
class WeldRun:
    """Outcome of one weld run through the graph."""

    weld_id: str
    phase: str
    message: str
    bag_path: Path | None
    sim_time_s: float
    wall_time_s: float
    published: Mapping[str, int]
    log: MemoryWeldLog | None = None


def _overrides(defaults: ParamValues, extra: ParamValues) -> list[Parameter]:
    values = {**defaults, **extra}
    return [Parameter(name, value=value) for name, value in values.items()]


def machine_parameters(options: GraphOptions) -> ParamValues:
    """The machine node's parameters of a graph.

    Its clock, the profile's start sequence (``fpj_control.core.profiles.start_sequence``),
    then ``options.machine`` over them.
    """
    return {
        "clock_mode": options.clock_mode,
        "real_time_factor": options.real_time_factor,
        "lockstep_participants": list(PARTICIPANTS),
        "feed_start_band_k": start_sequence(options.controller_profile).feed_start_band_k,
        **options.machine,
    }


#: wall time discovery settles after every endpoint is matched, before a weld starts, s
_SETTLE_S = 0.3


class InProcessGraph:
    """All fpj nodes in one process on one single-threaded executor."""

    def __init__(self, options: GraphOptions) -> None:
        """Create the context and the nodes (nothing runs until :meth:`run_weld`).

        Raises:
            GraphError: the output folder cannot take bags, or a node refused its parameters.
        """
        folder = options.output_dir if options.record_bags else None
        if folder is not None and (problem := output_dir_problem(folder)):
            raise GraphError(problem)
        self.options = options
        #: the recorder's last report per weld id (from /diagnostics)
        self.bag_states: dict[str, BagState] = {}
        self.context = Context()
        use_fpj_dds_profiles()
        rclpy.init(
            args=["--ros-args", "--log-level", options.log_level],
            context=self.context,
            domain_id=options.domain_id,
        )
        self.executor = (
            EventsExecutor(context=self.context)
            if options.executor == "events"
            else SingleThreadedExecutor(context=self.context)
        )
        sim = {"use_sim_time": True}
        mpc = {**sim, PROFILE_PARAM.name: options.controller_profile}
        try:
            self.machine = MachineNode(
                context=self.context,
                parameter_overrides=_overrides({}, machine_parameters(options)),
            )
            self.force_mpc = ForceMpcNode(
                context=self.context, parameter_overrides=_overrides(mpc, options.force_mpc)
            )
            self.temperature_mpc = TemperatureMpcNode(
                context=self.context,
                parameter_overrides=_overrides(mpc, options.temperature_mpc),
            )
            self.tj_estimator = TjEstimatorNode(
                context=self.context, parameter_overrides=_overrides(sim, options.tj_estimator)
            )
            self.recorder = (
                WeldRecorder(
                    context=self.context,
                    parameter_overrides=_overrides(
                        {
                            **sim,
                            "output_dir": str(options.output_dir),
                            "storage": options.storage,
                            "close_delay_s": 0.3,
                        },
                        options.recorder,
                    ),
                )
                if options.record_bags
                else None
            )
            self._client_node = Node("fpj_runner", context=self.context)
            self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        except ValueError as exc:  # a node refused its parameters (every fpj error is one)
            self.context.try_shutdown()
            raise GraphError(str(exc)) from None
        except BaseException:
            self.context.try_shutdown()
            raise
        nodes = (self.machine, self.force_mpc, self.temperature_mpc, self.tj_estimator)
        recorder = () if self.recorder is None else (self.recorder,)
        self.nodes: Sequence[Node] = (*nodes, *recorder, self._client_node)
        self._client_node.create_subscription(
            DiagnosticArray, topics.RECORDER_DIAGNOSTICS, self._on_diagnostics, qos.DIAGNOSTICS
        )
        for node in self.nodes:
            self.executor.add_node(node)
        self._start = self._client_node.create_client(StartWeld, topics.START_WELD)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        state = bag_state_from_msg(msg)
        if state is not None:
            self.bag_states[state.weld_id] = state

    def __enter__(self) -> InProcessGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Destroy the nodes (an open bag is closed as interrupted) and the context."""
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Spin the executor until ``done()`` or ``timeout_s`` of wall time.

        ``done`` is polled by a 5 ms wall timer, so the executor's own loop runs in between
        (far faster than returning to Python after every callback).
        """
        if done():
            return True
        future = Future()

        def poll() -> None:
            if done() and not future.done():
                future.set_result(True)

        timer = self._client_node.create_timer(0.005, poll, clock=self._steady)
        try:
            self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        finally:
            self._client_node.destroy_timer(timer)
        return done()

    def _wait_for_recorder(self, timeout_s: float = 10.0) -> None:
        """Until the recorder subscribes to every fpj topic that has a publisher now."""
        recorder = self.recorder
        if recorder is None:
            return
        wanted = {
            name
            for name, _types in self._client_node.get_topic_names_and_types()
            if name in topics.WELD_TOPICS
        }

        def ready() -> bool:
            recorder.discover()
            subscribed = {name for name, sub in recorder._subs.items() if sub is not None}
            return wanted <= subscribed

        if not self.spin_until(ready, timeout_s):
            msg = f"the recorder did not subscribe to {sorted(wanted)} within {timeout_s} s"
            raise GraphError(msg)
        # both halves of discovery, counted from this process's own endpoints (the graph
        # cache of rmw may lag behind them): every writer has matched every reader of its
        # topic in the graph, every reader every writer (a message sent before its reader is
        # matched is lost to that reader, be it the recorder or a node)
        writers = [pub for n in self.nodes for pub in n.publishers]
        readers = [sub for n in self.nodes for sub in n.subscriptions]
        n_writers = Counter(pub.topic_name for pub in writers)
        n_readers = Counter(sub.topic_name for sub in readers)

        def matched() -> bool:
            return all(
                pub.get_subscription_count() >= n_readers[pub.topic_name] for pub in writers
            ) and all(sub.get_publisher_count() >= n_writers[sub.topic_name] for sub in readers)

        if not self.spin_until(matched, timeout_s):
            late = sorted(
                {
                    p.topic_name
                    for p in writers
                    if p.get_subscription_count() < n_readers[p.topic_name]
                }
                | {
                    s.topic_name
                    for s in readers
                    if s.get_publisher_count() < n_writers[s.topic_name]
                }
            )
            msg = f"discovery did not match the graph's endpoints within {timeout_s} s: {late}"
            raise GraphError(msg)
        # matched is not enough: without the settle time, 10 of 13 bags of an 80 mm weld
        # lacked the first 0.15-0.8 s of the weld on every machine topic (the campaign's goal
        # "recorded" and the replay test catch that)
        until = time.monotonic() + _SETTLE_S
        self.spin_until(lambda: time.monotonic() > until, 2 * _SETTLE_S)

    def run_weld(
        self, job: WeldJobSpec, *, progress: Callable[[Progress], None] | None = None
    ) -> WeldRun:
        """Start ``job``, spin until it is DONE / ABORTED and its bag is closed.

        Raises:
            GraphError: the machine rejected the job, or the weld timed out.
        """
        if not self.spin_until(self._start.service_is_ready, 10.0):
            msg = "the machine's start_weld service is not available"
            raise GraphError(msg)
        self._wait_for_recorder()
        closed = self.recorder.closed_bags if self.recorder is not None else []
        bags_before = len(closed)
        self.bag_states.pop(job.weld_id, None)  # of an earlier weld of the same id
        log = None if self.recorder is not None else MemoryWeldLog(job.weld_id)
        listener = None if log is None else self._log_listener(log)
        if listener is not None:
            self.machine.message_listeners.append(listener)
        try:
            request = StartWeld.Request(job=conversions.job_to_msg(job))
            future = self._start.call_async(request)
            if not self.spin_until(future.done, 10.0):
                msg = "start_weld did not answer within 10 s"
                raise GraphError(msg)
            response = future.result()
            if not response.accepted:
                msg = f"the machine rejected the job: {response.reason}"
                raise GraphError(msg)
            return self._spin_weld(response.weld_id, closed, bags_before, log, progress)
        finally:
            if listener is not None:
                self.machine.message_listeners.remove(listener)

    def _log_listener(self, log: MemoryWeldLog) -> Callable[[str, Any], None]:
        clock = self.machine.get_clock()

        def listen(topic: str, msg: Any) -> None:
            log.add(topic, clock.now().nanoseconds, msg)

        return listen

    def _spin_weld(
        self,
        weld_id: str,
        closed: Sequence[str],
        bags_before: int,
        log: MemoryWeldLog | None,
        progress: Callable[[Progress], None] | None,
    ) -> WeldRun:
        """Spin until the accepted weld ``weld_id`` has ended and its bag (or log) is done."""
        wall0 = time.monotonic()
        sim0 = self.machine.machine.time_s
        next_report = [0.0]
        reported: list[Progress] = []
        ended: list[tuple[float, float]] = []  # (sim, wall) when the weld ended

        def report() -> None:  # a line per change (the end state only once)
            now = self._progress()
            if progress is not None and (not reported or now != reported[-1]):
                reported.append(now)
                progress(now)

        def finished() -> bool:
            sim = self.machine.machine
            if time.monotonic() >= next_report[0]:
                next_report[0] = time.monotonic() + 0.5
                report()
            this_weld = sim.weld_id == weld_id and not sim.running
            if not ended and this_weld and sim.phase in FINISHED:
                ended.append((sim.time_s, time.monotonic()))
            if log is not None:
                return bool(ended) and log.complete
            return bool(ended) and (len(closed) > bags_before or self._bag_failed(weld_id))

        if not self.spin_until(finished, self.options.weld_timeout_s):
            msg = f"weld {weld_id} did not finish within {self.options.weld_timeout_s} s"
            raise GraphError(msg)
        report()
        if log is None and len(closed) == bags_before:
            state = self.bag_states[weld_id]
            msg = f"weld {weld_id} ran but its bag is {state.state}: {state.reason}"
            raise GraphError(msg)
        status = self.machine.machine.status()
        return WeldRun(
            weld_id=weld_id,
            phase=PHASE_NAMES[status.phase],
            message=status.message,
            bag_path=Path(closed[-1]) if log is None else None,
            sim_time_s=ended[0][0] - sim0,
            wall_time_s=ended[0][1] - wall0,
            published=dict(self.machine.published),
            log=log,
        )

    def _bag_failed(self, weld_id: str) -> bool:
        """The recorder reported the weld's bag as not recorded or left truncated."""
        state = self.bag_states.get(weld_id)
        return state is not None and state.state in (BAG_NOT_RECORDED, BAG_TRUNCATED)

    def _progress(self) -> Progress:
        sim, tick = self.machine.machine, self.machine.last_tick
        if tick is None:
            nan = math.nan
            return Progress(sim.time_s, PHASE_NAMES[sim.phase], nan, nan, nan, nan)
        axis = tick.axis
        seam = axis.seam_length_mm
        return Progress(
            sim_time_s=tick.time_s,
            phase=PHASE_NAMES[axis.phase],
            seam_fraction=axis.seam_position_mm / seam if seam > 0 else math.nan,
            tool_temperature_c=tick.tool_temperature_c,
            axial_force_n=float(tick.force_torque.axial_force_n.mean()),
            spindle_speed_rpm=axis.spindle_speed_rpm,
        )
