"""``fpj-faults``: the fault campaign — full welds with one fault each, checked for safety.

Every :class:`FaultCase` says how the fault is injected (machine sensor faults by the
machine's ``faults`` parameter, or actions at a sim time of a weld phase: node crash and
restart, recorder SIGKILL, forced solver failure, set-points, aborts, parameter changes,
start requests) and what the designed behaviour is (``docs/safety.md``). :func:`run_case` runs
it through the in-process graph (:class:`~fpj_studies.graph.InProcessGraph`, lock-step) with an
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

Modules: :mod:`~fpj_studies.faults.model` (the types), :mod:`~fpj_studies.faults.cases` (the
case table), :mod:`~fpj_studies.faults.checks` (pure checks), :mod:`~fpj_studies.faults.observer`
(the campaign's node, exception hooks), :mod:`~fpj_studies.faults.recorder` (the recorder
process), :mod:`~fpj_studies.faults.runner` (:func:`run_case`),
:mod:`~fpj_studies.faults.analysis` (the checks after a run), :mod:`~fpj_studies.faults.report`
(tables), :mod:`~fpj_studies.faults.cli` (``fpj-faults``, ``python -m fpj_studies.faults``).
"""

from __future__ import annotations

from fpj_studies.faults.cases import CASES, QUICK, T_MAX_PEHD_C, all_cases, get_case
from fpj_studies.faults.checks import command_violations, lost_messages
from fpj_studies.faults.cli import build_parser, main
from fpj_studies.faults.errors import FaultCaseError
from fpj_studies.faults.model import (
    ACTION_KINDS,
    BAG_CLOSE_TIMEOUT_S,
    CONTROLLERS,
    CYCLE,
    DELIVERY_MARGIN_S,
    EDGE_S,
    EPS,
    FINAL_PHASES,
    LIMITS,
    RECORDER_FLUSH_S,
    TRIGGERS,
    Action,
    CaseResult,
    Expectation,
    FaultCase,
    Params,
)
from fpj_studies.faults.report import COLUMNS, format_console, format_table, write_outputs
from fpj_studies.faults.runner import CaseRunner, run_case

__all__ = [
    "ACTION_KINDS",
    "BAG_CLOSE_TIMEOUT_S",
    "CASES",
    "COLUMNS",
    "CONTROLLERS",
    "CYCLE",
    "DELIVERY_MARGIN_S",
    "EDGE_S",
    "EPS",
    "FINAL_PHASES",
    "LIMITS",
    "QUICK",
    "RECORDER_FLUSH_S",
    "TRIGGERS",
    "T_MAX_PEHD_C",
    "Action",
    "CaseResult",
    "CaseRunner",
    "Expectation",
    "FaultCase",
    "FaultCaseError",
    "Params",
    "all_cases",
    "build_parser",
    "command_violations",
    "format_console",
    "format_table",
    "get_case",
    "lost_messages",
    "main",
    "run_case",
    "write_outputs",
]
