"""Runs one fault case through the in-process graph: set-up, actions, welds, then analysis.

:func:`run_case` builds an :class:`~fpj_studies.graph.InProcessGraph` (lock-step or real time),
adds the :class:`~fpj_studies.faults.observer.FaultAgent`, optionally swaps the in-process
recorder for a ``weld_recorder`` process, runs the case's actions when their trigger phase
plus delay is reached, spins until the weld is over and its bag closed, and hands what it
collected to :func:`~fpj_studies.faults.analysis.analyse`.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from fpj_common import participants
from fpj_studies.faults.analysis import analyse
from fpj_studies.faults.checks import same_value
from fpj_studies.faults.errors import FaultCaseError
from fpj_studies.faults.model import (
    BAG_CLOSE_TIMEOUT_S,
    Action,
    CaseLog,
    CaseResult,
    FaultCase,
    Request,
    WeldRecord,
)
from fpj_studies.faults.observer import TOPIC_TYPES, ExceptionHooks, FaultAgent
from fpj_studies.faults.recorder import RecorderProcess, read_text


class CaseRunner:
    """Runs one :class:`FaultCase` through the in-process graph (see :func:`run_case`)."""

    def __init__(
        self,
        case: FaultCase,
        output_dir: Path,
        *,
        domain_id: int | None = None,
        seam_length_mm: float = 200.0,
        controller_profile: str = "fpj",
    ) -> None:
        """Prepare (nothing runs until :meth:`run`)."""
        self.case = case
        self.output_dir = output_dir
        self.domain_id = domain_id
        self.seam_length_mm = seam_length_mm
        self.controller_profile = controller_profile
        self.result = CaseResult(case)
        self.log = CaseLog()
        self._recorder = RecorderProcess(
            output_dir / "bags", output_dir, self.log.recorder_logs, domain_id=domain_id
        )
        self._phase_start: dict[str, float] = {}
        self._recorder_endpoints: set[bytes] = set()
        self._crashed_at: float | None = None
        #: (node, parameter, value before the rejected change)
        self._param_before: list[tuple[str, str, Any]] = []

    @property
    def _sim(self) -> Any:
        """The machine simulation of the graph."""
        return self.graph.machine.machine

    # ------------------------------------------------------------------ set-up
    def _options(self) -> Any:
        from fpj_studies.graph import GraphOptions

        return GraphOptions(
            output_dir=self.output_dir / "bags",
            clock_mode=self.case.clock_mode,
            machine={"faults": self.case.faults, **dict(self.case.machine)},
            temperature_mpc=dict(self.case.temperature_mpc),
            domain_id=self.domain_id,
            weld_timeout_s=300.0,
            controller_profile=self.controller_profile,
        )

    def _job_for(self, k: int) -> Any:
        """The job of the case's ``k``-th weld (1: the case's own, then ``<name>-<k>``)."""
        from fpj_common.jobs import WeldJobSpec

        fields = {"weld_id": self.case.name, "seam_length_mm": self.seam_length_mm}
        fields.update(dict(self.case.job))
        job = WeldJobSpec(**fields)
        return dataclasses.replace(job, weld_id=f"{job.weld_id}-{k}") if k > 1 else job

    def _add_node(self, node: Any) -> None:
        """Add ``node`` to the graph (spun by its executor, destroyed by ``graph.close()``)."""
        graph = self.graph
        graph.executor.add_node(node)
        graph.nodes = (*graph.nodes, node)

    def _remove_node(self, node: Any, *, drain_s: float = 0.0) -> None:
        """Take ``node`` out of the graph and destroy it.

        Args:
            node: a node of the graph.
            drain_s: wall time to spin between removing and destroying it (lets the executor
                drop the node's queued events).
        """
        graph = self.graph
        graph.executor.remove_node(node)
        if drain_s:
            self._spin(lambda: False, drain_s)
        node.destroy_node()
        graph.nodes = tuple(n for n in graph.nodes if n is not node)

    def _build_agent(self) -> None:
        targets = (a.target for a in self.case.actions if a.kind == "set_parameters")
        self.agent = FaultAgent(
            self.graph.context, self.log.observed, self.log.logs, parameter_targets=targets
        )
        self._add_node(self.agent.node)

    def _wait_recorder_ready(self, timeout_s: float = 20.0) -> None:
        """Until the recorder subscribes to every fpj topic that has a publisher."""
        from fpj_studies.errors import GraphError

        stale = set(self._recorder_endpoints)  # a killed recorder stays in the graph a while

        def ready() -> bool:
            if self.case.recorder == "inprocess":
                self.graph.recorder.discover()
            found = self.agent.recorder_endpoints(stale)
            if found is None:
                return False
            self._recorder_endpoints = found
            return True

        if not self.graph.spin_until(ready, timeout_s):
            msg = f"the recorder did not subscribe to every topic within {timeout_s} s"
            raise GraphError(msg)
        # every writer of this process has matched every reader of its topic (a recorder in
        # a process of its own takes longer to match under load), then discovery's other half
        node = self.agent.node
        writers = [
            pub for n in self.graph.nodes for pub in n.publishers if pub.topic_name in TOPIC_TYPES
        ]

        def matched() -> bool:
            return all(
                pub.get_subscription_count() >= node.count_subscribers(pub.topic_name)
                for pub in writers
            )

        if not self.graph.spin_until(matched, timeout_s):
            msg = f"the weld topics' writers did not match their readers within {timeout_s} s"
            raise GraphError(msg)
        until = time.monotonic() + 0.5  # let discovery match readers and writers
        self.graph.spin_until(lambda: time.monotonic() > until, 2.0)

    def _warm_up_parameter_clients(self) -> None:
        """Until every parameter client got an answer.

        A request sent before the service's reply path is matched can go unanswered.
        """
        for name, client in self.agent.parameter_clients.items():
            for _ in range(10):
                self._spin(client.services_are_ready, 10.0)
                future = client.get_parameters(["use_sim_time"])
                if self._spin(future.done, 1.0):
                    break
            else:
                msg = f"the parameter services of {name} do not answer"
                raise FaultCaseError(msg)

    # ------------------------------------------------------------------ actions
    def _due(self) -> list[tuple[int, Action]]:
        now = self._sim.time_s
        due = []
        for i, action in enumerate(self.case.actions):
            if i in self.log.done_actions or action.trigger in ("IDLE", "END"):
                continue
            start = self._phase_start.get(action.trigger)
            if start is not None and now >= start + action.after_s - 1e-9:
                due.append((i, action))
        return due

    def _take(self, trigger: str) -> Iterator[Action]:
        """The actions of ``trigger`` (IDLE, END) in order, each marked done as it is taken."""
        for i, action in enumerate(self.case.actions):
            if action.trigger == trigger:
                self.log.done_actions.add(i)
                yield action

    def _track_phases(self, weld_id: str) -> None:
        sim = self._sim
        if sim.weld_id != weld_id:
            return  # accepted, not begun yet (starts are aligned to whole sim seconds)
        names = {1: "PLUNGE", 2: "FEED", 3: "WITHDRAW"}
        name = names.get(int(sim.phase))
        if name and name not in self._phase_start:
            self._phase_start[name] = sim.time_s - sim.status().phase_elapsed_s
        if sim.force_control_active and "CONTACT" not in self._phase_start:
            self._phase_start["CONTACT"] = sim.time_s

    def _run_action(self, action: Action) -> None:
        handler = getattr(self, f"_do_{action.kind}")
        handler(action)

    def _request(self, action: Action, future: Any, what: str) -> None:
        self.log.requests.append(Request(action, future, what))

    def _do_abort(self, action: Action) -> None:
        reason = str(dict(action.params).get("reason", "fault campaign"))
        self._request(action, self.agent.abort_weld(reason), f"abort ({reason})")

    def _do_start(self, action: Action) -> None:
        from fpj_common.jobs import WeldJobSpec

        job = WeldJobSpec(**{"seam_length_mm": self.seam_length_mm, **dict(action.params)})
        what = ", ".join(f"{k}={v}" for k, v in action.params) or "a valid job"
        self._request(action, self.agent.start_weld(job), f"start ({what})")

    def _node_factory(self, name: str) -> tuple[type, dict[str, Any]]:
        from fpj_control.force_mpc_node import ForceMpcNode
        from fpj_control.temperature_mpc_node import TemperatureMpcNode

        options = self.graph.options
        classes = {
            participants.TEMPERATURE_MPC: (TemperatureMpcNode, options.temperature_mpc),
            participants.FORCE_MPC: (ForceMpcNode, options.force_mpc),
        }
        if name not in classes:
            msg = f"cannot crash / restart node {name!r} (known: {', '.join(classes)})"
            raise FaultCaseError(msg)
        cls, extra = classes[name]
        profile = {"controller_profile": options.controller_profile}
        return cls, {"use_sim_time": True, **profile, **extra}

    def _do_crash(self, action: Action) -> None:
        self._node_factory(action.target)
        self._remove_node(getattr(self.graph, action.target), drain_s=0.05)
        self._crashed_at = time.monotonic()
        self.result.details.append(f"{action.target} destroyed at {self._sim.time_s:.2f} s")

    def _do_restart(self, action: Action) -> None:
        from rclpy.parameter import Parameter

        cls, params = self._node_factory(action.target)
        node = cls(
            context=self.graph.context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        setattr(self.graph, action.target, node)
        self._add_node(node)
        self.result.details.append(f"new {action.target} at {self._sim.time_s:.2f} s")

    def _controller(self, node: Any, *, max_iter: int | None) -> None:
        config = node.settings.controller
        if max_iter is not None:
            config = dataclasses.replace(config, max_iter=max_iter, qp_iter_limit=max_iter)
        node.controller = type(node.controller)(config)
        node.active = False  # the next active step restarts it bumplessly

    def _do_solver_fail(self, action: Action) -> None:
        self._controller(getattr(self.graph, action.target), max_iter=1)

    def _do_solver_restore(self, action: Action) -> None:
        self._controller(getattr(self.graph, action.target), max_iter=None)

    def _do_setpoint(self, action: Action) -> None:
        value = float(dict(action.params)["value"])
        self.agent.publish_setpoint(action.target, value, time_s=self._sim.time_s)

    def _do_set_parameters(self, action: Action) -> None:
        from rclpy.parameter import Parameter

        client = self.agent.parameter_clients[action.target]
        node = self._graph_node(action.target)
        for name, _ in action.params:
            self._param_before.append((action.target, name, node.get_parameter(name).value))
        params = [Parameter(name, value=value) for name, value in action.params]
        future = client.set_parameters(params)
        what = ", ".join(f"{action.target}.{k}={v!r}" for k, v in action.params)
        self._request(action, future, what)
        # one at a time: a burst beyond the service queue depth (10) would drop requests
        self._spin(future.done, 5.0)

    def _graph_node(self, name: str) -> Any:
        graph = self.graph
        nodes = {
            participants.MACHINE: graph.machine,
            participants.FORCE_MPC: graph.force_mpc,
            participants.TEMPERATURE_MPC: graph.temperature_mpc,
            participants.TJ_ESTIMATOR: graph.tj_estimator,
            participants.WELD_RECORDER: graph.recorder,
        }
        if name not in nodes:
            msg = f"unknown node {name!r} (known: {', '.join(nodes)})"
            raise FaultCaseError(msg)
        return nodes[name]

    def _check_parameters_unchanged(self) -> None:
        for node_name, name, before in self._param_before:
            after = self._graph_node(node_name).get_parameter(name).value
            if not same_value(before, after):
                self.result.failures.append(
                    f"{node_name}.{name} changed from {before!r} to {after!r}"
                )

    def _do_kill_recorder(self, action: Action) -> None:
        record = self.log.welds[-1]
        record.killed_at_s = self._sim.time_s
        if not self._recorder.kill():
            self.result.failures.append("recorder process was not running at the kill")
        self.result.details.append(f"recorder SIGKILLed at {record.killed_at_s:.2f} s")

    def _do_restart_recorder(self, action: Action) -> None:
        """Restart the recorder once the killed one has left the graph.

        While a killed reader is still matched (until its participant's lease expires, 3 s
        with the fpj DDS profile), a reader of a new process may receive nothing from the same
        writers (``fpj_common.dds``), so the restart waits for the lease, as an operator's
        restart procedure must.
        """
        from fpj_common.dds import LEASE_DURATION_S

        killed, t0 = self._recorder_endpoints, time.monotonic()
        timeout_s = 2 * LEASE_DURATION_S + 2.0
        if not self.graph.spin_until(lambda: not self.agent.endpoints_in_graph(killed), timeout_s):
            self.result.failures.append(
                f"the killed recorder was still in the graph {timeout_s:g} s later "
                "(is the fpj DDS profile, FASTRTPS_DEFAULT_PROFILES_FILE, in effect?)"
            )
        self.result.details.append(
            f"killed recorder left the graph after {time.monotonic() - t0:.1f} s; restarted"
        )
        self._recorder.start()
        self._wait_recorder_ready()

    def _do_next_weld(self, action: Action) -> None:
        self._weld(self._job_for(len(self.log.welds) + 1), actions=False)

    # ------------------------------------------------------------------ spinning
    def _spin(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Spin until ``done()``; exceptions out of callbacks are recorded, spinning goes on."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if self.graph.spin_until(done, deadline - time.monotonic()):
                    return True
            except Exception as exc:  # an unhandled callback exception is data
                text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
                if self._harness_artefact(exc):
                    self.result.details.append(f"executor (harness crash artefact): {text}")
                    continue
                self.result.exceptions.append(f"executor: {text}")
                if len(self.result.exceptions) > 20:
                    return False
        return done()

    def _harness_artefact(self, exc: Exception) -> bool:
        """An event of a node this runner destroyed, still queued in the executor."""
        recent = self._crashed_at is not None and time.monotonic() - self._crashed_at < 1.0
        return recent and "destruction was requested" in str(exc)

    def _settle_requests(self, timeout_s: float = 10.0) -> None:
        self._spin(lambda: all(r.future.done() for r in self.log.requests), timeout_s)

    def _weld(self, job: Any, *, actions: bool) -> WeldRecord:
        """Start ``job``, run the triggered actions, spin until the weld is over."""
        from fpj_studies.graph import PHASE_NAMES

        graph, record = self.graph, WeldRecord()
        self.log.welds.append(record)
        bags_before = set(self._bag_dirs())
        closed_before = len(graph.recorder.closed_bags) if self.case.recorder == "inprocess" else 0
        future = self.agent.start_weld(job)
        if not self._spin(future.done, 10.0):
            self.result.failures.append("StartWeld did not answer within 10 s")
            return record
        response = future.result()
        record.accepted, record.reason, record.weld_id = (
            response.accepted,
            response.reason,
            response.weld_id,
        )
        if not response.accepted:
            record.phase = "REJECTED"
            return record
        sim = self._sim
        self._phase_start = {}

        def ended() -> bool:
            self._track_phases(record.weld_id)
            if sim.weld_id != record.weld_id or sim.phase not in (4, 5):
                return False
            if math.isnan(record.end_s):
                record.start_s = self._phase_start.get("PLUNGE", math.nan)
                record.end_s = sim.time_s
                close_by[0] = time.monotonic() + BAG_CLOSE_TIMEOUT_S
                record.counters = dataclasses.asdict(sim.status().counters)
                record.published = dict(graph.machine.published)
                record.phase, record.message = PHASE_NAMES[sim.phase], sim.message
            if time.monotonic() > close_by[0]:
                close_by[0] = math.inf
                self.result.failures.append(
                    f"bag of {record.weld_id} not closed {BAG_CLOSE_TIMEOUT_S:g} s after "
                    f"{record.phase} (no {record.phase} status published?)"
                )
                return True
            return close_by[0] == math.inf or self._bag_closed(bags_before, closed_before, record)

        close_by = [math.inf]
        deadline = time.monotonic() + graph.options.weld_timeout_s
        while time.monotonic() < deadline:
            self._spin(
                lambda: bool(actions and self._due()) or ended(), deadline - time.monotonic()
            )
            for i, action in self._due() if actions else []:
                self.log.done_actions.add(i)
                self._run_action(action)
            if ended():
                break
        else:
            self.result.failures.append(f"weld {record.weld_id} did not end in time")
        # the machine's own safe moves continue after DONE / ABORTED: wait for them
        cyc = self._sim.config.cycle
        record.retracted = self._spin(
            lambda: (
                sim.axis_depth_mm <= cyc.retract_depth_mm + 1e-9 and sim.spindle_speed_rpm <= 0.0
            ),
            3.0,
        )
        new = self._new_bags(bags_before)
        record.bag = new[-1] if new else None
        return record

    def _bag_dirs(self) -> list[Path]:
        root = self.output_dir / "bags"
        return sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []

    def _new_bags(self, before: set[Path]) -> list[Path]:
        return [p for p in self._bag_dirs() if p not in before]

    def _bag_closed(self, before: set[Path], closed_before: int, record: WeldRecord) -> bool:
        if self.case.recorder == "inprocess":
            return len(self.graph.recorder.closed_bags) > closed_before
        if record.killed_at_s is not None or not self._recorder.active:
            return True
        new = self._new_bags(before)
        meta = read_text(new[-1] / "metadata.yaml") if new else ""
        return re.search(r"fpj\.complete: '?true", meta) is not None

    # ------------------------------------------------------------------ the run
    def run(self) -> CaseResult:
        """Run the case; never raises for what the fault does (it is reported)."""
        from fpj_studies.graph import InProcessGraph

        t0 = time.monotonic()
        self.output_dir.mkdir(parents=True, exist_ok=True)
        with ExceptionHooks(self.result.exceptions):
            self.graph = InProcessGraph(self._options())
            try:
                self._build_agent()
                if self.case.recorder == "process":
                    self._remove_node(self.graph.recorder)
                    self._recorder.start()
                self._spin(self.agent.services_ready, 10)
                self._wait_recorder_ready()
                self._warm_up_parameter_clients()
                self._run_idle_actions()
                self._weld(self._job_for(1), actions=True)
                for action in self._take("END"):
                    self._run_action(action)
                self._settle_requests()
                self._check_parameters_unchanged()
                self._spin(lambda: False, 0.3)  # late /rosout messages
            finally:
                self._recorder.stop()
                self.graph.close()
        self.log.lockstep_timeouts = self.graph.machine.gate.timeouts
        analyse(self.result, self.log)
        self.result.wall_time_s = time.monotonic() - t0
        return self.result

    def _run_idle_actions(self) -> None:
        for action in self._take("IDLE"):
            self._run_action(action)
            self._settle_requests()
            accepted = [r for r in self.log.requests if r.future.done() and r.accepted]
            if accepted and self._sim.running:
                # a bad job was accepted: end it so the case's own weld can run
                self.result.failures.append(f"accepted while idle: {accepted[-1].what}")
                self._sim.abort("fault campaign: wrongly accepted job")
                self._spin(lambda: not self._sim.running, 20.0)


def run_case(
    case: FaultCase,
    output_dir: Path,
    *,
    domain_id: int | None = None,
    seam_length_mm: float = 200.0,
    controller_profile: str = "fpj",
) -> CaseResult:
    """Run one case in this process (its own graph) and report what it showed.

    Args:
        case: the case.
        output_dir: folder of the case's bags and recorder logs.
        domain_id: ROS domain (``None``: ``ROS_DOMAIN_ID``).
        seam_length_mm: seam of the welds (fault times count from the feed start).
        controller_profile: both MPCs' profile (``fpj`` or ``paper``, docs/control.md).
    """
    runner = CaseRunner(
        case,
        output_dir,
        domain_id=domain_id,
        seam_length_mm=seam_length_mm,
        controller_profile=controller_profile,
    )
    try:
        return runner.run()
    except Exception as exc:  # a case that cannot run is a failing row
        runner.result.failures.append(f"case did not run: {type(exc).__name__}: {exc}")
        runner.result.details.append(traceback.format_exc())
        return runner.result
