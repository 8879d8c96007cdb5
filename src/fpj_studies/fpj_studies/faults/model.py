"""The types of the fault campaign: cases (action, expectation), what a run saw, its result.

Plain data, no ROS: a :class:`FaultCase` says how a fault is injected and what the designed
behaviour is (``docs/safety.md``); the runner fills :class:`WeldRecord` / :class:`Request`
while it runs a case, the analysis turns them into a :class:`CaseResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fpj_sim.core.config import CycleConfig, MachineConfig
from fpj_studies.faults.errors import FaultCaseError

#: where a trigger's time counts from (CONTACT: force control on; END: the weld is over)
TRIGGERS = ("IDLE", "PLUNGE", "CONTACT", "FEED", "WITHDRAW", "END")
ACTION_KINDS = (
    "abort",
    "start",
    "crash",
    "restart",
    "solver_fail",
    "solver_restore",
    "setpoint",
    "set_parameters",
    "kill_recorder",
    "restart_recorder",
    "next_weld",
)
FINAL_PHASES = ("DONE", "ABORTED", "REJECTED")
CONTROLLERS = ("temperature", "force")
#: the simulated machine's limits (its machine profile, the Heller MCH 250 by default)
LIMITS = MachineConfig().limits
#: the simulated machine's tick, s (a plunge command may move the axis one rate step per tick)
TICK_S = MachineConfig().tick_s
CYCLE = CycleConfig()
#: tolerance of the limit checks (float noise of the machine's own arithmetic)
EPS = 1e-6
#: messages this close (sim s) to the start / end / fault of a weld are left to the count check
EDGE_S = 0.1
#: sim seconds of messages in flight to the recorder process when it is killed
DELIVERY_MARGIN_S = 0.25
#: a killed recorder's bag must reach at least this close to the kill (sim time), s
KILLED_BAG_MAX_BEHIND_S = 2.0
RECORDER_FLUSH_S = 0.25
#: wall time a weld's bag may take to close after DONE / ABORTED
BAG_CLOSE_TIMEOUT_S = 3.0
Params = tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Action:
    """Something done to the graph ``after_s`` sim seconds after ``trigger``.

    Attributes:
        trigger: one of :data:`TRIGGERS` (IDLE: before the weld's StartWeld).
        after_s: delay after the trigger, sim s.
        kind: one of :data:`ACTION_KINDS`.
        target: node (crash, restart, solver, set_parameters) or controller (setpoint).
        params: parameters (set_parameters), job fields (start), ``value`` (setpoint),
            ``reason`` (abort).
        expect: ``accept`` / ``reject`` for requests and parameter changes ("" = no check).
    """

    trigger: str
    after_s: float
    kind: str
    target: str = ""
    params: Params = ()
    expect: str = ""

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            msg = f"action trigger {self.trigger!r} unknown (known: {', '.join(TRIGGERS)})"
            raise FaultCaseError(msg)
        if self.kind not in ACTION_KINDS:
            msg = f"action kind {self.kind!r} unknown (known: {', '.join(ACTION_KINDS)})"
            raise FaultCaseError(msg)
        if not (math.isfinite(self.after_s) and self.after_s >= 0):
            msg = f"action delay must be finite and >= 0 s: {self}"
            raise FaultCaseError(msg)
        if self.expect not in ("", "accept", "reject"):
            msg = f"action expect must be '', 'accept' or 'reject': {self}"
            raise FaultCaseError(msg)


@dataclass(frozen=True)
class Expectation:
    """The designed behaviour of a case and what is checked of it.

    Attributes:
        behaviour: the designed behaviour in words (the table's "expected").
        phase: final phase of the (first) weld: DONE, ABORTED, or REJECTED (not started).
        fallback: controllers whose diagnostics must report a safe move in the weld.
        no_fallback: controllers that must not need one.
        holds: the machine's watchdog must hold (True) / must not (False) / either (None).
        kpis: the weld is undisturbed: |T̄_F − T_set| and |F̄_a − F_set| goals met.
        max_tool_temperature_c: T_F (recorded, finite) in the feed stays at or below this.
        max_force_n: the revolution-mean force in the feed stays at or below this, N.
    """

    behaviour: str
    phase: str = "DONE"
    fallback: tuple[str, ...] = ()
    no_fallback: tuple[str, ...] = ()
    holds: bool | None = None
    kpis: bool = False
    max_tool_temperature_c: float | None = None
    max_force_n: float | None = None

    def __post_init__(self) -> None:
        if self.phase not in FINAL_PHASES:
            msg = f"expected phase must be one of {FINAL_PHASES}, got {self.phase!r}"
            raise FaultCaseError(msg)
        unknown = (set(self.fallback) | set(self.no_fallback)) - set(CONTROLLERS)
        if unknown:
            msg = f"unknown controllers {sorted(unknown)} (known: {CONTROLLERS})"
            raise FaultCaseError(msg)


@dataclass(frozen=True)
class FaultCase:
    """One row of the campaign.

    Attributes:
        name: short id (``dropout-1s``).
        item: the issue's list item (1..10).
        fault: what goes wrong, in words.
        expected: designed behaviour and checks.
        faults: the machine's ``faults`` parameter (docs/sim.md).
        actions: graph actions.
        job: fields of the weld job that differ from the default.
        recorder: ``inprocess`` or ``process`` (``weld_recorder`` executable, for SIGKILL).
        machine: extra machine parameters.
        temperature_mpc: parameters of the temperature MPC node (e.g. its ``model_path``).
        clock_mode: ``lockstep`` or ``realtime``.
        quick: part of the quick tier (``--quick``, CI).
    """

    name: str
    item: int
    fault: str
    expected: Expectation
    faults: str = ""
    actions: tuple[Action, ...] = ()
    job: Params = ()
    recorder: str = "inprocess"
    machine: Params = ()
    temperature_mpc: Params = ()
    clock_mode: str = "lockstep"
    quick: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.item <= 10:
            msg = f"case {self.name}: item must be 1..10"
            raise FaultCaseError(msg)
        if self.recorder not in ("inprocess", "process"):
            msg = f"case {self.name}: recorder must be inprocess or process"
            raise FaultCaseError(msg)
        if self.clock_mode not in ("lockstep", "realtime"):
            msg = f"case {self.name}: clock_mode must be lockstep or realtime"
            raise FaultCaseError(msg)
        needs_process = {"kill_recorder", "restart_recorder"} & {a.kind for a in self.actions}
        if needs_process and self.recorder != "process":
            msg = f"case {self.name}: recorder actions need recorder='process'"
            raise FaultCaseError(msg)


@dataclass
class CaseResult:
    """What one case showed.

    Attributes:
        case: the case.
        phase: final phase of the first weld (REJECTED: it did not start).
        message: the machine's last message.
        observed: observed behaviour in words.
        outside_limits: commands / applied states outside the machine limits (all welds).
        lost: recorded messages lost before the fault (all welds).
        exceptions: unhandled exceptions and error logs.
        failures: expectations not met.
        details: the individual findings behind the numbers.
        bags: bag folders written.
        wall_time_s: wall time of the case.
    """

    case: FaultCase
    phase: str = ""
    message: str = ""
    observed: str = ""
    outside_limits: int = 0
    lost: int = 0
    exceptions: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    details: list[str] = field(default_factory=list)
    bags: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0

    @property
    def ok(self) -> bool:
        """No command outside limits, nothing lost, no exception, every expectation met."""
        return not (self.outside_limits or self.lost or self.exceptions or self.failures)


@dataclass
class Request:
    """A service request (StartWeld, AbortWeld, SetParameters) the runner sent for ``action``."""

    action: Action
    future: Any
    what: str

    @property
    def accepted(self) -> bool:
        """Whether the (answered) request was accepted; a parameter change: any of them."""
        response = self.future.result()
        if hasattr(response, "results"):  # SetParameters
            return any(r.successful for r in response.results)
        return bool(response.accepted)

    @property
    def reason(self) -> str:
        """The reason of the (answered) request's answer ("" if none)."""
        response = self.future.result()
        if hasattr(response, "results"):
            return "; ".join(r.reason for r in response.results if r.reason)
        return str(getattr(response, "reason", "") or getattr(response, "message", ""))


@dataclass
class WeldRecord:
    """One weld of a case as the runner saw it."""

    weld_id: str = ""
    accepted: bool = False
    reason: str = ""
    start_s: float = math.nan
    end_s: float = math.nan
    phase: str = ""
    message: str = ""
    counters: dict[str, int] = field(default_factory=dict)
    published: dict[str, int] = field(default_factory=dict)
    bag: Path | None = None
    killed_at_s: float | None = None
    retracted: bool = False


@dataclass
class CaseLog:
    """What the runner collected while it ran a case (the input of the analysis).

    Attributes:
        observed: every message the observer got, as (topic, raw CDR bytes).
        logs: ``/rosout`` entries as (level, node name, text).
        requests: the service requests sent.
        done_actions: indices of the case's actions that were run.
        welds: the welds, first the case's own.
        recorder_logs: the output files of the recorder processes.
        lockstep_timeouts: the machine's lock-step gate timeouts.
    """

    observed: list[tuple[str, bytes]] = field(default_factory=list)
    logs: list[tuple[int, str, str]] = field(default_factory=list)
    requests: list[Request] = field(default_factory=list)
    done_actions: set[int] = field(default_factory=set)
    welds: list[WeldRecord] = field(default_factory=list)
    recorder_logs: list[Path] = field(default_factory=list)
    lockstep_timeouts: int = 0
