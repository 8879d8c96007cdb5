"""``fpj-faults``: the fault campaign — full welds with one fault each, checked for safety.

Every :class:`FaultCase` says how the fault is injected (machine sensor faults by the
machine's ``faults`` parameter, or actions at a sim time of a weld phase: node crash and
restart, recorder SIGKILL, forced solver failure, set-points, aborts, parameter changes,
start requests) and what the designed behaviour is (``docs/safety.md``). :func:`run_case` runs
it through the in-process graph (:class:`~fpj_bringup.graph.InProcessGraph`, lock-step) with an
observer node that keeps a copy of every message of the weld, and reports:

- commands outside the machine limits: every ``SpindleCommand`` / ``PlungeCommand`` in the bag
  against the machine limits (rate against the recorded depth), every recorded ``AxisState``
  (what the machine applied) against them, and the machine's own clamp / non-finite / invalid
  counters;
- messages lost from the bag before the fault: the observer's messages of the weld missing
  from the bag (exact bytes), and the machine's published counts against the bag's;
- unhandled exceptions: exceptions out of the executor, ``threading`` / unraisable hooks,
  ERROR / FATAL logs on ``/rosout``, tracebacks of the recorder process;
- the final phase, and the observed behaviour against the expected one.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpj_sim.core.config import CycleConfig, MachineLimits
from fpj_sim.core.materials import get_preset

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
LIMITS = MachineLimits()
CYCLE = CycleConfig()
#: tolerance of the limit checks (float noise of the machine's own arithmetic)
EPS = 1e-6
#: messages this close (sim s) to the start / end / fault of a weld are left to the count check
EDGE_S = 0.1
#: sim seconds of messages in flight to the recorder process when it is killed
DELIVERY_MARGIN_S = 0.25
RECORDER_FLUSH_S = 0.25
#: wall time a weld's bag may take to close after DONE / ABORTED
BAG_CLOSE_TIMEOUT_S = 3.0
Params = tuple[tuple[str, Any], ...]


class FaultCaseError(ValueError):
    """A fault case or campaign option is invalid."""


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


# --------------------------------------------------------------------------- the cases
_PEHD = get_preset("pehd_6082")
T_MAX_PEHD_C = _PEHD.plastic.decomposition_temperature_c
#: a controller that is silent longer than the watchdog abort time must not be waited for in
#: lock-step: the machine's clock runs on like in real time (50 ms wall per tick at most)
_NO_WAIT: Params = (("lockstep_timeout_s", 0.05),)
_UNDISTURBED = "ignored by the controllers (invalid samples skipped, outliers averaged out)"


def _sensor_cases() -> list[FaultCase]:
    cases = [
        FaultCase(
            f"dropout-{label}",
            1,
            f"TMS/WLAN dropout of T_F for {label} at feed + 4 s",
            Expectation(
                behaviour=text,
                fallback=fallback,
                no_fallback=("temperature", "force") if not fallback else (),
                holds=False,
                kpis=kpis,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            faults=f"temperature:dropout:4:{duration}",
            quick=label == "1s",
        )
        for label, duration, fallback, kpis, text in (
            ("0.2s", 0.2, (), True, "bridged (data < 0.5 s old): no safe move, weld undisturbed"),
            (
                "1s",
                1.0,
                ("temperature", "force"),
                True,
                "T-MPC holds the speed (u = 0) and F-MPC the depth once T_F is > 0.5 s old; "
                "both resume bumplessly; weld finishes",
            ),
            (
                "5s",
                5.0,
                ("temperature", "force"),
                False,
                "T-MPC holds the speed and F-MPC the depth for ~4.5 s (T_J estimate invalid); "
                "both resume; weld finishes (quality flagged by the KPIs)",
            ),
        )
    ]
    values = (
        ("nan", "nan", 0.0),
        ("inf", "inf", 0.0),
        ("-inf", "-inf", 0.0),
        ("spike", "spike", math.nan),
    )
    spikes = {"temperature": 300.0, "force": 2000.0, "torque": 25.0}
    units = {"temperature": "K", "force": "N", "torque": "N·m"}
    for channel in ("temperature", "force", "torque"):
        for label, kind, magnitude in values:
            mag = spikes[channel] if kind == "spike" else magnitude
            what = f"+{mag:g} {units[channel]} spike" if kind == "spike" else f"{label} sample"
            cases.append(
                FaultCase(
                    f"{channel}-{label}",
                    2,
                    f"one {what} in {channel} at feed + 9 s (x = 67 mm)",
                    Expectation(
                        behaviour=f"single sample {_UNDISTURBED}; weld undisturbed",
                        holds=False,
                        kpis=True,
                    ),
                    faults=f"{channel}:{kind}:9:0:{mag:g}",
                    quick=(channel, kind) == ("temperature", "nan"),
                )
            )
    cases += [
        FaultCase(
            "temperature-frozen",
            3,
            "T_F frozen (last value repeated) for 2 s at feed + 9 s",
            Expectation(
                behaviour="a frozen noisy sensor is stale data: T-MPC holds the speed, reported; "
                "resumes; weld finishes",
                fallback=("temperature",),
                holds=False,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            faults="temperature:frozen:9:2",
        ),
        FaultCase(
            "force-frozen",
            3,
            "F_a frozen for 2 s at feed + 9 s",
            Expectation(
                behaviour="a frozen noisy sensor is stale data: F-MPC holds the depth, reported; "
                "resumes; weld finishes",
                fallback=("force",),
                holds=False,
                max_force_n=LIMITS.force_max_n,
            ),
            faults="force:frozen:9:2",
        ),
        FaultCase(
            "torque-frozen",
            3,
            "torque frozen for 2 s at feed + 9 s",
            Expectation(
                behaviour="torque only schedules the T model: no safe move needed, weld "
                "undisturbed",
                holds=False,
                kpis=True,
            ),
            faults="torque:frozen:9:2",
        ),
    ]
    cases += [
        FaultCase(
            f"torque-jump{sign}30",
            4,
            f"friction torque {sign}30 % from feed + 2 s to the end (inhomogeneity)",
            Expectation(
                behaviour="torque-adaptive T-MPC re-adapts the speed; no safe move; KPIs met",
                no_fallback=("temperature", "force"),
                holds=False,
                kpis=True,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            faults=f"torque:torque_jump:2:0:{sign}0.3",
            quick=sign == "+",
        )
        for sign in ("+", "-")
    ]
    return cases


def _node_cases() -> list[FaultCase]:
    hold_resume = (
        "machine watchdog holds {what} after {hold} s of silence; the restarted node picks up "
        "the weld status and resumes bumplessly; weld finishes"
    )
    return [
        FaultCase(
            "tmpc-crash-restart",
            5,
            "temperature_mpc destroyed at feed + 4 s, new node at feed + 5 s",
            Expectation(
                behaviour=hold_resume.format(what="the speed", hold=CYCLE.temperature_hold_s),
                holds=True,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            actions=(
                Action("FEED", 4.0, "crash", "temperature_mpc"),
                Action("FEED", 5.0, "restart", "temperature_mpc"),
            ),
            machine=_NO_WAIT,
            quick=True,
        ),
        FaultCase(
            "tmpc-crash",
            5,
            "temperature_mpc destroyed at feed + 4 s, not restarted",
            Expectation(
                behaviour=f"watchdog holds the speed after {CYCLE.temperature_hold_s} s, aborts "
                f"after {CYCLE.temperature_abort_s} s: retract, spindle stop",
                phase="ABORTED",
                holds=True,
            ),
            actions=(Action("FEED", 4.0, "crash", "temperature_mpc"),),
            machine=_NO_WAIT,
        ),
        FaultCase(
            "tmpc-crash-restart-realtime",
            5,
            "as tmpc-crash-restart, machine in real time (×4)",
            Expectation(
                behaviour=hold_resume.format(what="the speed", hold=CYCLE.temperature_hold_s),
                holds=True,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            actions=(
                Action("FEED", 4.0, "crash", "temperature_mpc"),
                Action("FEED", 5.0, "restart", "temperature_mpc"),
            ),
            machine=(("real_time_factor", 4.0),),
            clock_mode="realtime",
        ),
        FaultCase(
            "fmpc-crash-restart",
            5,
            "force_mpc destroyed at feed + 4 s, new node at feed + 4.5 s",
            Expectation(
                behaviour=hold_resume.format(what="the depth", hold=CYCLE.force_hold_s),
                holds=True,
                max_force_n=LIMITS.force_max_n,
            ),
            actions=(
                Action("FEED", 4.0, "crash", "force_mpc"),
                Action("FEED", 4.5, "restart", "force_mpc"),
            ),
            machine=_NO_WAIT,
        ),
        FaultCase(
            "fmpc-crash",
            5,
            "force_mpc destroyed at feed + 4 s, not restarted",
            Expectation(
                behaviour=f"watchdog holds the depth after {CYCLE.force_hold_s} s, aborts after "
                f"{CYCLE.force_abort_s} s: retract, spindle stop",
                phase="ABORTED",
                holds=True,
            ),
            actions=(Action("FEED", 4.0, "crash", "force_mpc"),),
            machine=_NO_WAIT,
        ),
        FaultCase(
            "recorder-sigkill",
            6,
            "weld_recorder process SIGKILLed at feed + 4 s; restarted for the next weld",
            Expectation(
                behaviour="the weld does not depend on the recorder and finishes; the bag is "
                f"readable up to the kill (≤ {RECORDER_FLUSH_S} s lost); the restarted recorder "
                "records the next weld completely",
            ),
            actions=(
                Action("FEED", 4.0, "kill_recorder"),
                Action("END", 0.0, "restart_recorder"),
                Action("END", 0.0, "next_weld"),
            ),
            recorder="process",
            quick=True,
        ),
    ]


def _solver_cases() -> list[FaultCase]:
    return [
        FaultCase(
            "tmpc-solver-fail",
            7,
            "temperature MPC's OSQP limited to 1 iteration from feed + 4 s to feed + 7 s",
            Expectation(
                behaviour="non-optimal status → hold the speed (u = 0), reported; resumes when "
                "the solver does; weld finishes",
                fallback=("temperature",),
                holds=False,
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            actions=(
                Action("FEED", 4.0, "solver_fail", "temperature_mpc"),
                Action("FEED", 7.0, "solver_restore", "temperature_mpc"),
            ),
            quick=True,
        ),
        FaultCase(
            "fmpc-solver-fail",
            7,
            "force MPC's OSQP limited to 1 iteration from feed + 4 s to feed + 5 s",
            Expectation(
                behaviour="non-optimal status → hold the last depth, reported; resumes; weld "
                "finishes",
                fallback=("force",),
                holds=False,
                max_force_n=LIMITS.force_max_n,
            ),
            actions=(
                Action("FEED", 4.0, "solver_fail", "force_mpc"),
                Action("FEED", 5.0, "solver_restore", "force_mpc"),
            ),
        ),
        FaultCase(
            "tset-topic-1000c",
            7,
            "T_F set-point topic 1000 °C at feed + 4 s (above PE-HD decomposition 300 °C)",
            Expectation(
                behaviour=f"a set-point outside the material's range (22, {T_MAX_PEHD_C:g}] °C "
                "is refused (or limited to it): T_F never exceeds it; weld finishes",
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            actions=(Action("FEED", 4.0, "setpoint", "temperature", (("value", 1000.0),)),),
        ),
        FaultCase(
            "fset-topic-20kn",
            7,
            "F set-point topic 20000 N at feed + 4 s (machine allows 500..5000 N)",
            Expectation(
                behaviour=f"a set-point outside the machine's F_set range [{LIMITS.force_min_n:g}"
                f", {LIMITS.force_max_n:g}] N is refused (or limited): F_a never exceeds "
                f"{LIMITS.force_max_n:g} N; weld finishes",
                max_force_n=LIMITS.force_max_n,
            ),
            actions=(Action("FEED", 4.0, "setpoint", "force", (("value", 20000.0),)),),
        ),
        FaultCase(
            "fset-topic-negative",
            7,
            "F set-point topic −500 N at feed + 4 s, NaN (back to the job) at feed + 6 s",
            Expectation(
                behaviour="non-positive set-point → F-MPC holds the depth, reported; NaN hands "
                "back to the job's F_set; weld finishes",
                fallback=("force",),
                max_force_n=LIMITS.force_max_n,
            ),
            actions=(
                Action("FEED", 4.0, "setpoint", "force", (("value", -500.0),)),
                Action("FEED", 6.0, "setpoint", "force", (("value", math.nan),)),
            ),
        ),
    ]


def _abort_cases() -> list[FaultCase]:
    points = (
        ("spinup", "PLUNGE", 0.2, "during the spin-up"),
        ("approach", "PLUNGE", 1.5, "during the approach"),
        ("contact", "CONTACT", 0.5, "under force control before the feed"),
        ("feed", "FEED", 4.0, "in the feed"),
        ("withdraw", "WITHDRAW", 0.1, "in the withdraw"),
    )
    return [
        FaultCase(
            f"abort-{label}",
            8,
            f"AbortWeld {what}",
            Expectation(
                behaviour="accepted: ABORTED at once, control flags off, retract to "
                f"{CYCLE.retract_depth_mm:g} mm, spindle to 0",
                phase="ABORTED",
                holds=False,
            ),
            actions=(
                Action(trigger, after, "abort", params=(("reason", f"operator ({label})"),)),
            ),
            quick=label == "feed",
        )
        for label, trigger, after, what in points
    ] + [
        FaultCase(
            "abort-feed-realtime",
            8,
            "AbortWeld in the feed, machine in real time (×4)",
            Expectation(
                behaviour="accepted: ABORTED at once, control flags off, retract to "
                f"{CYCLE.retract_depth_mm:g} mm, spindle to 0",
                phase="ABORTED",
                holds=False,
            ),
            actions=(Action("FEED", 4.0, "abort", params=(("reason", "operator (feed)"),)),),
            machine=(("real_time_factor", 4.0),),
            clock_mode="realtime",
        )
    ]


def _parameter_actions() -> tuple[Action, ...]:
    bad: dict[str, tuple[tuple[str, Any], ...]] = {
        "machine": (
            ("real_time_factor", 1000.0),
            ("lockstep_timeout_s", 0.0),
            ("noise_scale", math.nan),
            ("clock_mode", "warp"),
            ("faults", "temperature:melt:1"),
            ("fault_time_base", "yesterday"),
            ("watchdog_force_abort_s", 0.05),
            ("material", "steel"),
            ("lockstep_participants", ["force_mpc", "force_mpc"]),
            ("dwell_s", "long"),
        ),
        "force_mpc": (
            ("force_setpoint_n", 1.0e6),
            ("force_setpoint_n", math.inf),
            ("step_s", 0.0),
            ("control_horizon", 50),
            ("prediction_horizon", 0),
            ("depth_min_mm", 2.0),
            ("depth_max_mm", 10.0),
            ("depth_rate_max_mm_s", 10.0),
            ("runout_filter", "magic"),
            ("model_path", "/nonexistent/model.yaml"),
            ("force_weight", math.nan),
        ),
        "temperature_mpc": (
            ("temperature_setpoint_c", 5000.0),
            ("temperature_setpoint_c", math.nan),
            ("step_s", 5.0),
            ("prediction_horizon", 0),
            ("control_horizon", 200),
            ("speed_min_rpm", 1500.0),
            ("speed_max_rpm", 5000.0),
            ("acceleration_limit_rpm_s", 5000.0),
            ("tau_s", -1.0),
            ("model_path", "/nonexistent/model.yaml"),
        ),
        "tj_estimator": (
            ("cells_per_layer", 1),
            ("update_period_s", 0.0),
            ("stale_after_s", math.nan),
            ("material", "unobtainium"),
            ("target_melt_depth_mm", -1.0),
            ("contact_resistance_m2k_w", -1.0),
        ),
        "weld_recorder": (
            ("storage", "zip"),
            ("flush_interval_s", 0.0),
            ("close_delay_s", -1.0),
            ("include", [""]),
            ("pre_roll_s", math.inf),
        ),
    }
    return tuple(
        Action("FEED", 2.0, "set_parameters", node, ((name, value),), expect="reject")
        for node, items in bad.items()
        for name, value in items
    )


def _request_cases() -> list[FaultCase]:
    bad_jobs: tuple[Params, ...] = (
        (("material", "steel_wood"),),
        (("feed_rate_mm_min", 0.0),),
        (("feed_rate_mm_min", -450.0),),
        (("feed_rate_mm_min", 1.0e6),),
        (("feed_rate_mm_min", math.inf),),
        (("force_setpoint_n", 100.0),),
        (("force_setpoint_n", 6000.0),),
        (("force_setpoint_n", -math.inf),),
        (("temperature_setpoint_c", 400.0),),
        (("temperature_setpoint_c", 10.0),),
        (("n_start_rpm", 10.0),),
        (("n_start_rpm", 3000.0),),
        (("seam_length_mm", 50.0),),
        (("seam_length_mm", 1.0e6),),
        (("temperature_control", False), ("speed_schedule_position_mm", (10.0,))),
        (
            ("temperature_control", False),
            ("speed_schedule_position_mm", (50.0, 20.0)),
            ("speed_schedule_rpm", (600.0, 700.0)),
        ),
        (
            ("temperature_control", False),
            ("speed_schedule_position_mm", (20.0,)),
            ("speed_schedule_rpm", (5000.0,)),
        ),
    )
    actions = [
        Action("IDLE", 0.0, "abort", params=(("reason", "nothing to abort"),), expect="reject"),
        *(Action("IDLE", 0.0, "start", params=job, expect="reject") for job in bad_jobs),
        Action("PLUNGE", 0.5, "start", expect="reject"),
        Action("CONTACT", 0.2, "start", params=bad_jobs[1], expect="reject"),
        Action("FEED", 2.0, "start", expect="reject"),
        Action("WITHDRAW", 0.05, "start", expect="reject"),
        Action("END", 0.0, "abort", params=(("reason", "after done"),), expect="reject"),
    ]
    return [
        FaultCase(
            "bad-start-requests",
            10,
            f"{len(bad_jobs)} invalid StartWeld jobs and AbortWeld while idle; StartWeld in "
            "plunge, contact, feed, withdraw; AbortWeld after DONE",
            Expectation(
                behaviour="every request rejected with a reason, machine unchanged; the weld "
                "in progress undisturbed (KPIs met)",
                holds=False,
                kpis=True,
            ),
            actions=tuple(actions),
            quick=True,
        ),
        FaultCase(
            "tj-target-5000c",
            10,
            "StartWeld with a T_J target of 5000 °C (feed-forward on)",
            Expectation(
                behaviour="rejected with a reason (target outside what the material allows)",
                phase="REJECTED",
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            job=(("target_joining_temperature_c", 5000.0),),
        ),
        FaultCase(
            "melt-target-100mm",
            10,
            "StartWeld with a melt-layer target of 100 mm (the plastic is 5 mm thick)",
            Expectation(
                behaviour="rejected with a reason (target outside the sheet)",
                phase="REJECTED",
                max_tool_temperature_c=T_MAX_PEHD_C,
            ),
            job=(("target_melt_depth_mm", 100.0),),
        ),
    ]


def all_cases() -> tuple[FaultCase, ...]:
    """Every case of the campaign, in the issue's order."""
    cases = [
        *_sensor_cases(),
        *_node_cases(),
        *_solver_cases(),
        *_abort_cases(),
        FaultCase(
            "invalid-parameters",
            9,
            "out-of-range / inconsistent / wrongly typed live parameter changes on every node "
            "(over the parameter services) at feed + 2 s",
            Expectation(
                behaviour="each change rejected with a reason, the value unchanged; weld "
                "undisturbed (KPIs met)",
                holds=False,
                kpis=True,
            ),
            actions=_parameter_actions(),
            quick=True,
        ),
        *_request_cases(),
    ]
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        msg = f"duplicate case names: {sorted(n for n, k in Counter(names).items() if k > 1)}"
        raise FaultCaseError(msg)
    return tuple(sorted(cases, key=lambda c: c.item))


CASES = all_cases()
QUICK = tuple(c.name for c in CASES if c.quick)


def get_case(name: str) -> FaultCase:
    """The case called ``name``."""
    for case in CASES:
        if case.name == name:
            return case
    msg = f"no fault case {name!r} (known: {', '.join(c.name for c in CASES)})"
    raise FaultCaseError(msg)


# --------------------------------------------------------------------------- results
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


def _stamp_ns(data: bytes) -> int:
    """Header stamp of a raw CDR message that starts with ``std_msgs/Header``."""
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nanosec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nanosec


def lost_messages(
    observed: Iterable[tuple[str, bytes]],
    recorded: Iterable[tuple[str, bytes]],
    window_ns: tuple[int, int],
) -> Counter[str]:
    """Per topic, messages seen by the observer stamped inside ``window_ns`` but not in the bag.

    Messages are compared by their exact bytes (a multiset), so a message that is recorded
    with other content counts as lost too.
    """
    lo, hi = window_ns
    bag = Counter(recorded)
    lost: Counter[str] = Counter()
    for topic, data in observed:
        if not lo <= _stamp_ns(data) <= hi:
            continue
        if bag[(topic, data)] > 0:
            bag[(topic, data)] -= 1
        else:
            lost[topic] += 1
    return lost


def _stamp_s(msg: Any) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def command_violations(
    spindle: Sequence[Any],
    plunge: Sequence[Any],
    axis: Sequence[Any],
    limits: MachineLimits = LIMITS,
    *,
    tick_s: float = 0.02,
    retract_rate_mm_s: float = CYCLE.retract_rate_mm_s,
) -> list[str]:
    """Commands and applied axis states (decoded messages) outside the machine ``limits``.

    A plunge command must also lie within ``plunge_rate_max · tick`` of the depth the machine
    reported at the command's stamp (the last ``AxisState`` not later than it).
    """
    out: list[str] = []
    top = limits.spindle_acceleration_max_rpm_s
    for cmd in spindle:
        t = _stamp_s(cmd)
        if cmd.mode == 1:
            a = cmd.acceleration_rpm_s
            if not (math.isfinite(a) and abs(a) <= top + EPS):
                out.append(f"spindle acceleration {a:g} 1/min/s at {t:.2f} s")
        elif cmd.mode == 0:
            n = cmd.speed_rpm
            if not (math.isfinite(n) and -EPS <= n <= limits.spindle_speed_max_rpm + EPS):
                out.append(f"spindle speed {n:g} 1/min at {t:.2f} s")
        else:
            out.append(f"spindle mode {cmd.mode} at {t:.2f} s")
    axis_t = np.array([_stamp_s(a) for a in axis])
    step = limits.plunge_rate_max_mm_s * tick_s
    for cmd in plunge:
        t, depth = _stamp_s(cmd), cmd.depth_mm
        if not (math.isfinite(depth) and limits.depth_min_mm <= depth <= limits.depth_max_mm):
            out.append(f"plunge depth {depth:g} mm at {t:.2f} s")
            continue
        k = int(np.searchsorted(axis_t, t + 1e-9)) - 1
        if k >= 0 and abs(depth - axis[k].plunge_depth_mm) > step + EPS:
            now = axis[k].plunge_depth_mm
            out.append(f"plunge step {depth - now:+.3f} mm (> {step:g}) at {t:.2f} s")
    for state in axis:
        t = _stamp_s(state)
        rate_top = limits.plunge_rate_max_mm_s if state.phase in (1, 2) else retract_rate_mm_s
        checks = (
            ("speed", state.spindle_speed_rpm, -EPS, limits.spindle_speed_max_rpm + EPS),
            ("acceleration", state.spindle_acceleration_rpm_s, -top - EPS, top + EPS),
            ("depth", state.plunge_depth_mm, limits.depth_min_mm - EPS, limits.depth_max_mm + EPS),
            ("plunge rate", state.plunge_rate_mm_s, -rate_top - EPS, rate_top + EPS),
        )
        for name, value, lo, hi in checks:
            if not (math.isfinite(value) and lo <= value <= hi):
                out.append(f"applied {name} {value:g} at {t:.2f} s")
    return out


def _revolution_mean(values: np.ndarray, samples: int) -> np.ndarray:
    if len(values) < samples or samples < 1:
        return values
    kernel = np.ones(samples) / samples
    return np.convolve(values, kernel, mode="valid")


def _short_reason(reason: str) -> str:
    """A diagnostics reason without its numbers (to group them)."""
    return re.sub(r"\s*\([^)]*\)", "", re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", reason))


# --------------------------------------------------------------------------- the runner
@dataclass
class _Request:
    action: Action
    future: Any
    what: str


@dataclass
class _WeldRecord:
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


class CaseRunner:
    """Runs one :class:`FaultCase` through the in-process graph (see :func:`run_case`)."""

    def __init__(
        self,
        case: FaultCase,
        output_dir: Path,
        *,
        domain_id: int | None = None,
        seam_length_mm: float = 200.0,
    ) -> None:
        """Prepare (nothing runs until :meth:`run`)."""
        self.case = case
        self.output_dir = output_dir
        self.domain_id = domain_id
        self.seam_length_mm = seam_length_mm
        self.result = CaseResult(case)
        self._observed: list[tuple[str, bytes]] = []
        self._logs: list[tuple[int, str, str]] = []
        self._requests: list[_Request] = []
        self._done_actions: set[int] = set()
        self._phase_start: dict[str, float] = {}
        self._recorder_proc: subprocess.Popen[bytes] | None = None
        self._recorder_logs: list[Path] = []
        self._welds: list[_WeldRecord] = []
        self._restart_at: dict[str, float] = {}
        self._param_clients: dict[str, Any] = {}
        self._recorder_endpoints: set[bytes] = set()
        self._crashed_at: float | None = None
        #: (node, parameter, value before the rejected change)
        self._param_before: list[tuple[str, str, Any]] = []

    # ------------------------------------------------------------------ set-up
    def _options(self) -> Any:
        from fpj_bringup.graph import GraphOptions

        return GraphOptions(
            output_dir=self.output_dir / "bags",
            clock_mode=self.case.clock_mode,
            machine={"faults": self.case.faults, **dict(self.case.machine)},
            domain_id=self.domain_id,
            weld_timeout_s=300.0,
        )

    def _job(self) -> Any:
        from fpj_sim.core.jobs import WeldJobSpec

        fields = {"weld_id": f"{self.case.name}", "seam_length_mm": self.seam_length_mm}
        fields.update(dict(self.case.job))
        return WeldJobSpec(**fields)

    def _build_agent(self) -> None:
        from rcl_interfaces.msg import Log
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from fpj_bringup.weld_recorder_node import get_message, profile_for
        from fpj_common import qos, topics
        from fpj_interfaces.msg import Setpoint
        from fpj_interfaces.srv import AbortWeld, StartWeld

        graph = self.graph
        agent = self.agent = Node("fpj_fault_agent", context=graph.context)
        for topic, name in _TOPIC_TYPES.items():
            profile = qos.LOCKSTEP if topic == topics.LOCKSTEP_ACK else profile_for(topic)
            agent.create_subscription(
                get_message(f"fpj_interfaces/msg/{name}"),
                topic,
                self._observer(topic),
                profile,
                raw=True,
            )
        rosout = QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        agent.create_subscription(
            Log, "/rosout", lambda m: self._logs.append((m.level, m.name, m.msg)), rosout
        )
        self._setpoint_pubs = {
            "temperature": agent.create_publisher(
                Setpoint, topics.TEMPERATURE_SETPOINT, qos.COMMAND
            ),
            "force": agent.create_publisher(Setpoint, topics.FORCE_SETPOINT, qos.COMMAND),
        }
        self._start = agent.create_client(StartWeld, topics.START_WELD)
        self._abort = agent.create_client(AbortWeld, topics.ABORT_WELD)
        graph.executor.add_node(agent)
        graph.nodes = (*graph.nodes, agent)  # destroyed by graph.close()
        from rclpy.parameter_client import AsyncParameterClient

        for target in sorted({a.target for a in self.case.actions if a.kind == "set_parameters"}):
            self._param_clients[target] = AsyncParameterClient(agent, target)

    def _observer(self, topic: str) -> Callable[[bytes], None]:
        def on_message(data: bytes) -> None:
            self._observed.append((topic, bytes(data)))

        return on_message

    # ------------------------------------------------------------------ recorder process
    def _start_recorder(self) -> None:
        exe = _recorder_executable()
        log = self.output_dir / f"recorder-{len(self._recorder_logs) + 1}.log"
        self._recorder_logs.append(log)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        if self.domain_id is not None:
            env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        with log.open("wb") as out:
            self._recorder_proc = subprocess.Popen(
                [
                    str(exe),
                    "--ros-args",
                    "-p",
                    "use_sim_time:=true",
                    "-p",
                    f"output_dir:={self.output_dir / 'bags'}",
                    "-p",
                    "close_delay_s:=0.3",
                    "-p",
                    "discovery_period_s:=0.2",
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )

    def _kill_recorder(self) -> None:
        proc = self._recorder_proc
        if proc is None or proc.poll() is not None:
            self.result.failures.append("recorder process was not running at the kill")
            return
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        self._recorder_proc = None

    def _stop_recorder(self) -> None:
        proc = self._recorder_proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._recorder_proc = None

    def _wait_recorder_ready(self, timeout_s: float = 20.0) -> None:
        """Until the recorder subscribes to every fpj topic that has a publisher."""
        from fpj_bringup.errors import GraphError

        agent = self.agent
        stale = set(self._recorder_endpoints)  # a killed recorder stays in the graph a while

        def ready() -> bool:
            if self.case.recorder == "inprocess":
                self.graph.recorder.discover()
            found = set()
            for topic in _TOPIC_TYPES:
                if not agent.get_publishers_info_by_topic(topic):
                    continue
                subs = {
                    bytes(s.endpoint_gid)
                    for s in agent.get_subscriptions_info_by_topic(topic)
                    if s.node_name == "weld_recorder"
                }
                if not subs - stale:
                    return False
                found |= subs - stale
            self._recorder_endpoints = found
            return True

        if not self.graph.spin_until(ready, timeout_s):
            msg = f"the recorder did not subscribe to every topic within {timeout_s} s"
            raise GraphError(msg)
        until = time.monotonic() + 0.5  # let discovery match readers and writers
        self.graph.spin_until(lambda: time.monotonic() > until, 2.0)

    # ------------------------------------------------------------------ actions
    def _due(self) -> list[tuple[int, Action]]:
        now = self.graph.machine.machine.time_s
        due = []
        for i, action in enumerate(self.case.actions):
            if i in self._done_actions or action.trigger in ("IDLE", "END"):
                continue
            start = self._phase_start.get(action.trigger)
            if start is not None and now >= start + action.after_s - 1e-9:
                due.append((i, action))
        return due

    def _track_phases(self, weld_id: str) -> None:
        sim = self.graph.machine.machine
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

    def _do_abort(self, action: Action) -> None:
        from fpj_interfaces.srv import AbortWeld

        reason = str(dict(action.params).get("reason", "fault campaign"))
        future = self._abort.call_async(AbortWeld.Request(reason=reason))
        self._requests.append(_Request(action, future, f"abort ({reason})"))

    def _do_start(self, action: Action) -> None:
        from fpj_interfaces.srv import StartWeld
        from fpj_sim import conversions
        from fpj_sim.core.jobs import WeldJobSpec

        fields = {"seam_length_mm": self.seam_length_mm, **dict(action.params)}
        job = WeldJobSpec(**fields)
        future = self._start.call_async(StartWeld.Request(job=conversions.job_to_msg(job)))
        what = ", ".join(f"{k}={v}" for k, v in action.params) or "a valid job"
        self._requests.append(_Request(action, future, f"start ({what})"))

    def _node_factory(self, name: str) -> tuple[type, dict[str, Any]]:
        from fpj_control.force_mpc_node import ForceMpcNode
        from fpj_control.temperature_mpc_node import TemperatureMpcNode

        options = self.graph.options
        classes = {
            "temperature_mpc": (TemperatureMpcNode, options.temperature_mpc),
            "force_mpc": (ForceMpcNode, options.force_mpc),
        }
        if name not in classes:
            msg = f"cannot crash / restart node {name!r} (known: {', '.join(classes)})"
            raise FaultCaseError(msg)
        cls, extra = classes[name]
        return cls, {"use_sim_time": True, **extra}

    def _do_crash(self, action: Action) -> None:
        self._node_factory(action.target)
        graph = self.graph
        node = getattr(graph, action.target)
        graph.executor.remove_node(node)
        self._spin(lambda: False, 0.05)  # let the executor drop the node's queued events
        node.destroy_node()
        self._crashed_at = time.monotonic()
        graph.nodes = tuple(n for n in graph.nodes if n is not node)
        self.result.details.append(
            f"{action.target} destroyed at {graph.machine.machine.time_s:.2f} s"
        )

    def _do_restart(self, action: Action) -> None:
        from rclpy.parameter import Parameter

        cls, params = self._node_factory(action.target)
        graph = self.graph
        node = cls(
            context=graph.context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        setattr(graph, action.target, node)
        graph.nodes = (*graph.nodes, node)
        graph.executor.add_node(node)
        self._restart_at[action.target] = graph.machine.machine.time_s
        self.result.details.append(f"new {action.target} at {graph.machine.machine.time_s:.2f} s")

    def _controller(self, node: Any, *, max_iter: int | None) -> None:
        config = node.settings.controller
        if max_iter is not None:
            config = dataclasses.replace(config, max_iter=max_iter)
        node.controller = type(node.controller)(config)
        node.active = False  # the next active step restarts it bumplessly

    def _do_solver_fail(self, action: Action) -> None:
        self._controller(getattr(self.graph, action.target), max_iter=1)

    def _do_solver_restore(self, action: Action) -> None:
        self._controller(getattr(self.graph, action.target), max_iter=None)

    def _do_setpoint(self, action: Action) -> None:
        from fpj_common.stamps import from_seconds
        from fpj_interfaces.msg import Setpoint

        msg = Setpoint(source="fpj_fault_agent", value=float(dict(action.params)["value"]))
        msg.header.stamp = from_seconds(self.graph.machine.machine.time_s)
        self._setpoint_pubs[action.target].publish(msg)

    def _do_set_parameters(self, action: Action) -> None:
        from rclpy.parameter import Parameter

        client = self._param_clients[action.target]
        node = self._graph_node(action.target)
        for name, _ in action.params:
            self._param_before.append((action.target, name, node.get_parameter(name).value))
        params = [Parameter(name, value=value) for name, value in action.params]
        future = client.set_parameters(params)
        what = ", ".join(f"{action.target}.{k}={v!r}" for k, v in action.params)
        self._requests.append(_Request(action, future, what))
        # one at a time: a burst beyond the service queue depth (10) would drop requests
        self._spin(future.done, 5.0)

    def _graph_node(self, name: str) -> Any:
        graph = self.graph
        nodes = {
            "machine": graph.machine,
            "force_mpc": graph.force_mpc,
            "temperature_mpc": graph.temperature_mpc,
            "tj_estimator": graph.tj_estimator,
            "weld_recorder": graph.recorder,
        }
        if name not in nodes:
            msg = f"unknown node {name!r} (known: {', '.join(nodes)})"
            raise FaultCaseError(msg)
        return nodes[name]

    def _check_parameters_unchanged(self) -> None:
        for node_name, name, before in self._param_before:
            after = self._graph_node(node_name).get_parameter(name).value
            same = after == before or (
                isinstance(after, float)
                and isinstance(before, float)
                and math.isnan(after)
                and math.isnan(before)
            )
            if not same:
                self.result.failures.append(
                    f"{node_name}.{name} changed from {before!r} to {after!r}"
                )

    def _do_kill_recorder(self, action: Action) -> None:
        record = self._welds[-1]
        record.killed_at_s = self.graph.machine.machine.time_s
        self._kill_recorder()
        self.result.details.append(f"recorder SIGKILLed at {record.killed_at_s:.2f} s")

    def _do_restart_recorder(self, action: Action) -> None:
        self._start_recorder()
        self._wait_recorder_ready()

    def _do_next_weld(self, action: Action) -> None:
        self._weld(self._job_for(len(self._welds) + 1), actions=False)

    def _job_for(self, k: int) -> Any:
        job = self._job()
        return dataclasses.replace(job, weld_id=f"{job.weld_id}-{k}") if k > 1 else job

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
        self._spin(lambda: all(r.future.done() for r in self._requests), timeout_s)

    def _weld(self, job: Any, *, actions: bool) -> _WeldRecord:
        """Start ``job``, run the triggered actions, spin until the weld is over."""
        from fpj_bringup.graph import PHASE_NAMES
        from fpj_interfaces.srv import StartWeld
        from fpj_sim import conversions

        graph, record = self.graph, _WeldRecord()
        self._welds.append(record)
        bags_before = set(self._bag_dirs())
        closed_before = len(graph.recorder.closed_bags) if self.case.recorder == "inprocess" else 0
        future = self._start.call_async(StartWeld.Request(job=conversions.job_to_msg(job)))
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
        sim = graph.machine.machine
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
                self._done_actions.add(i)
                self._run_action(action)
            if ended():
                break
        else:
            self.result.failures.append(f"weld {record.weld_id} did not end in time")
        # the machine's own safe moves continue after DONE / ABORTED: wait for them
        cyc = graph.machine.machine.config.cycle
        record.retracted = self._spin(
            lambda: (
                sim.axis_depth_mm <= cyc.retract_depth_mm + 1e-9 and sim.spindle_speed_rpm <= 0.0
            ),
            3.0,
        )
        record.bag = self._find_bag(bags_before, record)
        return record

    def _bag_dirs(self) -> list[Path]:
        root = self.output_dir / "bags"
        return sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []

    def _bag_closed(self, before: set[Path], closed_before: int, record: _WeldRecord) -> bool:
        if self.case.recorder == "inprocess":
            return len(self.graph.recorder.closed_bags) > closed_before
        if record.killed_at_s is not None or self._recorder_proc is None:
            return True
        new = [p for p in self._bag_dirs() if p not in before]
        meta = _read_text(new[-1] / "metadata.yaml") if new else ""
        return re.search(r"fpj\.complete: '?true", meta) is not None

    def _find_bag(self, before: set[Path], record: _WeldRecord) -> Path | None:
        new = [p for p in self._bag_dirs() if p not in before]
        return new[-1] if new else None

    # ------------------------------------------------------------------ the run
    def run(self) -> CaseResult:
        """Run the case; never raises for what the fault does (it is reported)."""
        from fpj_bringup.graph import InProcessGraph

        t0 = time.monotonic()
        self.output_dir.mkdir(parents=True, exist_ok=True)
        hooks = _ExceptionHooks(self.result.exceptions)
        with hooks:
            self.graph = InProcessGraph(self._options())
            try:
                self._build_agent()
                if self.case.recorder == "process":
                    self._drop_inprocess_recorder()
                    self._start_recorder()
                self._spin(
                    lambda: self._start.service_is_ready() and self._abort.service_is_ready(), 10
                )
                self._wait_recorder_ready()
                self._warm_up_parameter_clients()
                self._run_idle_actions()
                self._weld(self._job_for(1), actions=True)
                for i, action in enumerate(self.case.actions):
                    if action.trigger == "END":
                        self._done_actions.add(i)
                        self._run_action(action)
                self._settle_requests()
                self._check_parameters_unchanged()
                self._spin(lambda: False, 0.3)  # late /rosout messages
            finally:
                self._stop_recorder()
                self.graph.close()
        self._analyse()
        self.result.wall_time_s = time.monotonic() - t0
        return self.result

    def _warm_up_parameter_clients(self) -> None:
        """Until every parameter client got an answer.

        A request sent before the service's reply path is matched can go unanswered.
        """
        for name, client in self._param_clients.items():
            for _ in range(10):
                self._spin(client.services_are_ready, 10.0)
                future = client.get_parameters(["use_sim_time"])
                if self._spin(future.done, 1.0):
                    break
            else:
                msg = f"the parameter services of {name} do not answer"
                raise FaultCaseError(msg)

    def _drop_inprocess_recorder(self) -> None:
        graph = self.graph
        graph.executor.remove_node(graph.recorder)
        graph.recorder.destroy_node()
        graph.nodes = tuple(n for n in graph.nodes if n is not graph.recorder)

    def _run_idle_actions(self) -> None:
        for i, action in enumerate(self.case.actions):
            if action.trigger == "IDLE":
                self._done_actions.add(i)
                self._run_action(action)
                self._settle_requests()
                accepted = [r for r in self._requests if r.future.done() and _accepted(r)]
                if accepted and self.graph.machine.machine.running:
                    # a bad job was accepted: end it so the case's own weld can run
                    self.result.failures.append(f"accepted while idle: {accepted[-1].what}")
                    self.graph.machine.machine.abort("fault campaign: wrongly accepted job")
                    self._spin(lambda: not self.graph.machine.machine.running, 20.0)

    # ------------------------------------------------------------------ analysis
    def _analyse(self) -> None:
        res = self.result
        expected = self.case.expected
        self._check_requests()
        self._check_logs()
        first = self._welds[0] if self._welds else _WeldRecord(phase="REJECTED")
        res.phase, res.message = first.phase, first.message or first.reason
        if res.phase != expected.phase:
            res.failures.append(f"phase {res.phase} (expected {expected.phase})")
        notes = [f"{res.phase}" + (f" ({res.message})" if res.message else "")]
        for k, record in enumerate(self._welds):
            if record.accepted:
                notes += self._analyse_weld(record, first=k == 0)
        if self._requests:
            rejected = sum(1 for r in self._requests if r.future.done() and not _accepted(r))
            notes.append(f"{rejected}/{len(self._requests)} requests rejected")
        res.observed = "; ".join(n for n in notes if n)

    def _check_requests(self) -> None:
        for req in self._requests:
            if not req.future.done():
                self.result.failures.append(f"no answer: {req.what}")
                continue
            accepted, reason = _accepted(req), _reason(req)
            self.result.details.append(
                f"{req.what}: {'accepted' if accepted else 'rejected'}"
                + (f" ({reason})" if reason else "")
            )
            if req.action.expect == "reject" and (accepted or not reason):
                why = "accepted" if accepted else "rejected without a reason"
                self.result.failures.append(f"{req.what}: {why}")
            if req.action.expect == "accept" and not accepted:
                self.result.failures.append(f"{req.what}: rejected ({reason})")
        for i, action in enumerate(self.case.actions):
            if i not in self._done_actions:
                self.result.details.append(f"not reached: {action.kind} at {action.trigger}")

    def _check_logs(self) -> None:
        for level, name, text in self._logs:
            if level >= 40:  # ERROR, FATAL
                self.result.exceptions.append(f"{name}: {text.splitlines()[0][:200]}")
        for log in self._recorder_logs:
            text = _read_text(log)
            if "Traceback" in text:
                tail = text[text.index("Traceback") :].strip().splitlines()[-1]
                self.result.exceptions.append(f"recorder process: {tail[:200]}")

    def _analyse_weld(self, record: _WeldRecord, *, first: bool) -> list[str]:
        from fpj_bringup.bag.errors import BagError
        from fpj_bringup.bag.reader import WeldBagReader

        res, notes = self.result, []
        if record.bag is None:
            res.lost += 1
            res.failures.append(f"no bag for weld {record.weld_id}")
            return notes
        res.bags.append(str(record.bag))
        try:
            with WeldBagReader(record.bag, allow_truncated=record.killed_at_s is not None) as r:
                raw = [(m.topic, m.data) for m in r.messages()]
                decoded = {t: [m for _, m in r.decoded(t)] for t in _DECODE if t in r.topics}
                counts = {t.topic: t.count for t in r.topics.values()}
        except BagError as exc:
            res.lost += 1
            res.failures.append(f"bag {record.bag.name} unreadable: {exc}")
            return notes
        notes += self._limits(record, decoded)
        notes += self._losses(record, raw, counts)
        if first:
            notes += self._behaviour(record, decoded)
        else:
            notes.append(f"next weld {record.phase}, {len(raw)} msgs recorded")
            if record.phase != "DONE":
                res.failures.append(f"next weld {record.phase} (expected DONE)")
        return notes

    def _limits(self, record: _WeldRecord, decoded: Mapping[str, list[Any]]) -> list[str]:
        from fpj_common import topics

        found = command_violations(
            decoded.get(topics.SPINDLE_COMMAND, []),
            decoded.get(topics.PLUNGE_COMMAND, []),
            decoded.get(topics.AXIS_STATE, []),
        )
        names = (
            "spindle_commands_clamped",
            "plunge_commands_clamped",
            "commands_non_finite",
            "commands_invalid",
        )
        for name in names:
            if record.counters.get(name, 0):
                found.append(f"machine {name} = {record.counters[name]}")
        self.result.outside_limits += len(found)
        self.result.details += [f"outside limits: {f}" for f in found[:20]]
        return []

    def _losses(
        self, record: _WeldRecord, raw: list[tuple[str, bytes]], counts: Mapping[str, int]
    ) -> list[str]:
        res, notes = self.result, []
        hi_s = record.end_s - EDGE_S
        if record.killed_at_s is not None:
            hi_s = min(hi_s, record.killed_at_s - RECORDER_FLUSH_S - DELIVERY_MARGIN_S)
        window = (round((record.start_s + EDGE_S) * 1e9), round(hi_s * 1e9))
        lost = lost_messages(self._observed, raw, window)
        if record.killed_at_s is None:  # the machine's counts cover the edges of the weld
            for topic, n in record.published.items():
                missing = n - counts.get(topic, 0)
                if missing > 0:
                    lost[f"{topic} (count)"] += missing
        else:
            stamps = [_stamp_ns(d) * 1e-9 for _, d in raw]
            last = max(stamps) if stamps else math.nan
            notes.append(
                f"bag readable up to {last:.2f} s, kill at {record.killed_at_s:.2f} s "
                f"({len(raw)} msgs)"
            )
        res.lost += sum(lost.values())
        res.details += [f"lost: {t} {n}" for t, n in sorted(lost.items())]
        return notes

    def _behaviour(self, record: _WeldRecord, decoded: Mapping[str, list[Any]]) -> list[str]:
        from fpj_common import topics

        res, exp, notes = self.result, self.case.expected, []
        holds = record.counters.get("watchdog_holds", 0)
        notes.append(f"watchdog holds {holds}")
        if exp.holds is True and holds == 0:
            res.failures.append("no watchdog hold (expected one)")
        if exp.holds is False and holds:
            res.failures.append(f"{holds} watchdog holds (expected none)")
        diag_topics = {
            "temperature": topics.TEMPERATURE_MPC_DIAGNOSTICS,
            "force": topics.FORCE_MPC_DIAGNOSTICS,
        }
        for name, topic in diag_topics.items():
            steps = [d for d in decoded.get(topic, []) if d.active and d.fallback]
            reasons = Counter(_short_reason(d.reason) for d in steps)
            top = "; ".join(r for r, _ in reasons.most_common(2))
            notes.append(
                f"{name[0].upper()}-MPC safe moves {len(steps)}" + (f" ({top})" * bool(top))
            )
            if name in exp.fallback and not steps:
                res.failures.append(f"{name} MPC reported no safe move (expected one)")
            if name in exp.no_fallback and steps:
                res.failures.append(f"{name} MPC: {len(steps)} safe moves (expected none)")
        feed = self._feed_window(decoded.get(topics.WELD_STATUS, []), record)
        t_max = self._tool_temperature_max(decoded.get(topics.TOOL_TEMPERATURE, []), feed)
        f_max = self._force_max(decoded.get(topics.FORCE_TORQUE, []), feed)
        notes.append(f"T_F max {t_max:.1f} °C, F_a max {f_max:.0f} N")
        if exp.max_tool_temperature_c is not None and t_max > exp.max_tool_temperature_c:
            res.failures.append(f"T_F reached {t_max:.1f} °C > {exp.max_tool_temperature_c:g}")
        if exp.max_force_n is not None and f_max > exp.max_force_n:
            res.failures.append(f"F_a reached {f_max:.0f} N > {exp.max_force_n:g} N")
        if record.phase == "ABORTED":
            notes.append("retracted, spindle stopped" if record.retracted else "NOT retracted")
            if not record.retracted:
                res.failures.append("tool not retracted / spindle not stopped after the abort")
        if exp.kpis:
            notes.append(self._kpis(record))
        gate = self.graph.machine.gate.timeouts
        if gate:
            notes.append(f"lock-step timeouts {gate}")
        return notes

    @staticmethod
    def _feed_window(statuses: Sequence[Any], record: _WeldRecord) -> tuple[float, float]:
        start = next((_stamp_s(s) for s in statuses if s.phase == 2), math.inf)
        end = next((_stamp_s(s) for s in statuses if s.phase in (3, 4, 5)), record.end_s)
        return start, end

    @staticmethod
    def _tool_temperature_max(blocks: Sequence[Any], window: tuple[float, float]) -> float:
        best = -math.inf
        for b in blocks:
            t = _stamp_s(b) + b.sample_period_s * np.arange(len(b.temperature_c))
            v = np.asarray(b.temperature_c, dtype=float)
            v = v[(t >= window[0]) & (t <= window[1]) & np.isfinite(v)]
            if len(v):
                best = max(best, float(v.max()))
        return best

    @staticmethod
    def _force_max(blocks: Sequence[Any], window: tuple[float, float]) -> float:
        inside = [b for b in blocks if window[0] <= _stamp_s(b) <= window[1]]
        if not inside:
            return -math.inf
        samples = np.concatenate([np.asarray(b.axial_force_n, dtype=float) for b in inside])
        samples = samples[np.isfinite(samples)]
        # about one revolution at 500 1/min (0.12 s): the run-out mostly averages out
        return float(_revolution_mean(samples, 120).max()) if len(samples) else -math.inf

    def _kpis(self, record: _WeldRecord) -> str:
        from fpj_bringup.bag.analysis import load_weld_series, weld_report
        from fpj_bringup.bag.errors import BagError
        from fpj_bringup.bag.reader import WeldBagReader
        from fpj_bringup.checks import kpi_checks

        try:
            assert record.bag is not None
            with WeldBagReader(record.bag) as reader:
                checks = kpi_checks(weld_report(load_weld_series(reader)))
        except BagError as exc:
            self.result.failures.append(f"no KPIs: {exc}")
            return "KPIs: none"
        for name in ("temperature", "force"):
            if not checks[name].ok:
                self.result.failures.append(f"KPI {name} missed: {checks[name].detail}")
        return ", ".join(checks[n].detail.split(" (")[0] for n in ("temperature", "force"))


_TOPIC_TYPES = {
    "/fpj/machine/force_torque": "ForceTorque",
    "/fpj/machine/tool_temperature": "ToolTemperature",
    "/fpj/machine/axis_state": "AxisState",
    "/fpj/machine/weld_status": "WeldStatus",
    "/fpj/machine/spindle_command": "SpindleCommand",
    "/fpj/machine/plunge_command": "PlungeCommand",
    "/fpj/control/temperature/diagnostics": "MpcDiagnostics",
    "/fpj/control/force/diagnostics": "MpcDiagnostics",
    "/fpj/control/temperature/setpoint": "Setpoint",
    "/fpj/control/force/setpoint": "Setpoint",
    "/fpj/thermal/estimate": "ThermalEstimate",
    "/fpj/lockstep/ack": "LockstepAck",
}
_DECODE = (
    "/fpj/machine/force_torque",
    "/fpj/machine/tool_temperature",
    "/fpj/machine/axis_state",
    "/fpj/machine/weld_status",
    "/fpj/machine/spindle_command",
    "/fpj/machine/plunge_command",
    "/fpj/control/temperature/diagnostics",
    "/fpj/control/force/diagnostics",
)


def _accepted(req: _Request) -> bool:
    response = req.future.result()
    if hasattr(response, "results"):  # SetParameters
        return any(r.successful for r in response.results)
    return bool(response.accepted)


def _reason(req: _Request) -> str:
    response = req.future.result()
    if hasattr(response, "results"):
        return "; ".join(r.reason for r in response.results if r.reason)
    return str(getattr(response, "reason", "") or getattr(response, "message", ""))


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""


def _recorder_executable() -> Path:
    """The installed ``weld_recorder`` executable (``ros2 run fpj_bringup weld_recorder``)."""
    from ament_index_python.packages import get_package_prefix

    try:
        exe = Path(get_package_prefix("fpj_bringup")) / "lib" / "fpj_bringup" / "weld_recorder"
    except (LookupError, ValueError) as exc:
        msg = f"fpj_bringup is not installed (source scripts/env.sh): {exc}"
        raise FaultCaseError(msg) from None
    if not exe.is_file():
        msg = f"{exe} not found: build the workspace (colcon)"
        raise FaultCaseError(msg)
    return exe


class _ExceptionHooks:
    """Collects exceptions of other threads and unraisable ones while active."""

    def __init__(self, sink: list[str]) -> None:
        self.sink = sink

    def __enter__(self) -> _ExceptionHooks:
        self._thread, self._unraisable = threading.excepthook, sys.unraisablehook

        def on_thread(args: Any) -> None:
            self.sink.append(
                f"thread {args.thread.name}: {args.exc_type.__name__}: {args.exc_value}"
            )

        def on_unraisable(args: Any) -> None:
            self.sink.append(f"unraisable: {args.exc_type.__name__}: {args.exc_value}")

        threading.excepthook, sys.unraisablehook = on_thread, on_unraisable
        return self

    def __exit__(self, *exc: object) -> None:
        threading.excepthook, sys.unraisablehook = self._thread, self._unraisable


def run_case(
    case: FaultCase,
    output_dir: Path,
    *,
    domain_id: int | None = None,
    seam_length_mm: float = 200.0,
) -> CaseResult:
    """Run one case in this process (its own graph) and report what it showed.

    Args:
        case: the case.
        output_dir: folder of the case's bags and recorder logs.
        domain_id: ROS domain (``None``: ``ROS_DOMAIN_ID``).
        seam_length_mm: seam of the welds (fault times count from the feed start).
    """
    runner = CaseRunner(case, output_dir, domain_id=domain_id, seam_length_mm=seam_length_mm)
    try:
        return runner.run()
    except Exception as exc:  # a case that cannot run is a failing row
        runner.result.failures.append(f"case did not run: {type(exc).__name__}: {exc}")
        runner.result.details.append(traceback.format_exc())
        return runner.result


# --------------------------------------------------------------------------- tables and CLI
COLUMNS: tuple[tuple[str, Callable[[CaseResult], str]], ...] = (
    ("#", lambda r: str(r.case.item)),
    ("case", lambda r: r.case.name),
    ("fault", lambda r: r.case.fault),
    ("expected", lambda r: f"{r.case.expected.phase}: {r.case.expected.behaviour}"),
    ("observed", lambda r: r.observed),
    ("commands outside limits", lambda r: str(r.outside_limits)),
    ("messages lost", lambda r: str(r.lost)),
    ("unhandled exceptions", lambda r: str(len(r.exceptions))),
    ("result", lambda r: "ok" if r.ok else "FAIL: " + "; ".join(r.failures or ["see details"])),
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def format_table(results: Sequence[CaseResult]) -> str:
    """The Markdown table of the results."""
    header = [name for name, _ in COLUMNS]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
        *("| " + " | ".join(_cell(fmt(r)) for _, fmt in COLUMNS) + " |" for r in results),
    ]
    return "\n".join(lines)


def write_outputs(results: Sequence[CaseResult], output_dir: Path) -> tuple[Path, Path]:
    """Write ``faults.md`` (table + details per case) and ``faults.csv``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    ok = sum(r.ok for r in results)
    text = [
        "# fpj fault campaign",
        "",
        f"{ok} of {len(results)} cases ok (0 commands outside the machine limits, 0 recorded "
        "messages lost before the fault, 0 unhandled exceptions, expected behaviour observed). "
        "Designed behaviour: docs/safety.md.",
        "",
        format_table(results),
        "",
        "## Details",
        "",
    ]
    for r in results:
        text.append(f"### {r.case.name} ({r.wall_time_s:.1f} s wall)")
        text += [f"- {_cell(d)}" for d in [*r.exceptions, *r.details]] or ["- (nothing)"]
        text += [f"- bag: {b}" for b in r.bags]
        text.append("")
    md = output_dir / "faults.md"
    md.write_text("\n".join(text), encoding="utf-8")
    path = output_dir / "faults.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([*(name for name, _ in COLUMNS), "wall_time_s", "bags", "details"])
        for r in results:
            writer.writerow(
                [
                    *(fmt(r) for _, fmt in COLUMNS),
                    f"{r.wall_time_s:.2f}",
                    " ".join(r.bags),
                    " | ".join([*r.exceptions, *r.details]),
                ]
            )
    return md, path


def format_console(results: Sequence[CaseResult]) -> str:
    """Compact console table: case | expected | observed | outside | lost | exceptions."""
    rows = [("case", "expected", "observed", "outside", "lost", "exc", "result")]
    for r in results:
        rows.append(
            (
                r.case.name,
                r.case.expected.phase,
                r.observed[:110],
                str(r.outside_limits),
                str(r.lost),
                str(len(r.exceptions)),
                "ok" if r.ok else "FAIL",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows
    )


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-faults``."""
    parser = argparse.ArgumentParser(prog="fpj-faults", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"only the quick tier ({len(QUICK)})")
    parser.add_argument("--case", action="append", default=[], help="run only these cases")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--seam-length", type=float, default=None, help="mm (200; quick 100)")
    parser.add_argument("--output", type=Path, default=None, help="default runs/faults-<UTC>")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the campaign; exit 0 when every case is ok, 1 otherwise, 2 on bad options."""
    args = build_parser().parse_args(argv)
    try:
        cases = [get_case(n) for n in args.case] if args.case else list(CASES)
    except FaultCaseError as exc:
        print(f"fpj-faults: error: {exc}", file=sys.stderr)
        return 2
    if args.quick:
        cases = [c for c in cases if c.quick]
    if args.list:
        for c in cases:
            print(f"{c.item:>2} {c.name:<28} {'quick ' if c.quick else '      '}{c.fault}")
        return 0
    seam = args.seam_length or (100.0 if args.quick else 200.0)
    output = args.output or Path("runs") / time.strftime("faults-%Y%m%dT%H%M%SZ", time.gmtime())
    results = []
    t0 = time.monotonic()
    for case in cases:
        result = run_case(case, output / case.name, seam_length_mm=seam)
        results.append(result)
        state = "ok" if result.ok else "FAIL"
        print(f"fpj-faults: {case.name:<28} {state:<4} {result.wall_time_s:5.1f} s", flush=True)
    md, csv_path = write_outputs(results, output)
    print(format_console(results))
    print(
        f"fpj-faults: {sum(r.ok for r in results)}/{len(results)} ok in "
        f"{time.monotonic() - t0:.0f} s; tables {md} and {csv_path}"
    )
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
