"""The analysis of a case after its run: limits, losses, exceptions, designed behaviour.

:func:`analyse` turns what the runner collected (:class:`~fpj_studies.faults.model.CaseLog`)
and the bags of the welds into the numbers and findings of a
:class:`~fpj_studies.faults.model.CaseResult`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from typing import Any

from fpj_studies.faults.checks import (
    command_violations,
    feed_window,
    force_max,
    lost_messages,
    short_reason,
    stamp_ns,
    tool_temperature_max,
)
from fpj_studies.faults.model import (
    DELIVERY_MARGIN_S,
    EDGE_S,
    KILLED_BAG_MAX_BEHIND_S,
    RECORDER_FLUSH_S,
    CaseLog,
    CaseResult,
    WeldRecord,
)
from fpj_studies.faults.observer import DECODE
from fpj_studies.faults.recorder import read_text


def terminal_status_s(observed: list[tuple[str, bytes]], weld_id: str) -> float:
    """Stamp of the first DONE / ABORTED ``WeldStatus`` of ``weld_id`` the observer saw, s.

    The bag of a weld ends with that status (``WeldRecording``); after an abort the machine
    moves on (retract, spindle stop), so the runner notices the end some ticks later. NaN
    when the observer saw no such status.
    """
    from rclpy.serialization import deserialize_message

    from fpj_common import topics
    from fpj_interfaces.msg import WeldStatus

    for topic, data in observed:
        if topic != topics.WELD_STATUS:
            continue
        status = deserialize_message(data, WeldStatus)
        if status.weld_id == weld_id and status.phase in (
            WeldStatus.PHASE_DONE,
            WeldStatus.PHASE_ABORTED,
        ):
            return stamp_ns(data) * 1e-9
    return math.nan


def analyse(result: CaseResult, log: CaseLog) -> None:
    """Fill ``result`` (of ``result.case``) from ``log`` and the bags of its welds."""
    _Analysis(result, log).run()


class _Analysis:
    """The checks of one case, each adding to the result's numbers, failures and notes."""

    def __init__(self, result: CaseResult, log: CaseLog) -> None:
        self.result, self.case, self.log = result, result.case, log

    def run(self) -> None:
        """Every check; the observed behaviour in words."""
        res = self.result
        expected = self.case.expected
        self._check_requests()
        self._check_logs()
        first = self.log.welds[0] if self.log.welds else WeldRecord(phase="REJECTED")
        res.phase, res.message = first.phase, first.message or first.reason
        if res.phase != expected.phase:
            res.failures.append(f"phase {res.phase} (expected {expected.phase})")
        notes = [f"{res.phase}" + (f" ({res.message})" if res.message else "")]
        for k, record in enumerate(self.log.welds):
            if record.accepted:
                notes += self._analyse_weld(record, first=k == 0)
        if self.log.requests:
            rejected = sum(1 for r in self.log.requests if r.future.done() and not r.accepted)
            notes.append(f"{rejected}/{len(self.log.requests)} requests rejected")
        res.observed = "; ".join(n for n in notes if n)

    def _check_requests(self) -> None:
        for req in self.log.requests:
            if not req.future.done():
                self.result.failures.append(f"no answer: {req.what}")
                continue
            accepted, reason = req.accepted, req.reason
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
            if i not in self.log.done_actions:
                self.result.details.append(f"not reached: {action.kind} at {action.trigger}")

    def _check_logs(self) -> None:
        for level, name, text in self.log.logs:
            if level >= 40:  # ERROR, FATAL
                self.result.exceptions.append(f"{name}: {text.splitlines()[0][:200]}")
        for path in self.log.recorder_logs:
            text = read_text(path)
            if "Traceback" in text:
                tail = text[text.index("Traceback") :].strip().splitlines()[-1]
                self.result.exceptions.append(f"recorder process: {tail[:200]}")

    def _analyse_weld(self, record: WeldRecord, *, first: bool) -> list[str]:
        from fpj_recording.bag.errors import BagError
        from fpj_recording.bag.reader import WeldBagReader

        res, notes = self.result, []
        if record.bag is None:
            res.lost += 1
            res.failures.append(f"no bag for weld {record.weld_id}")
            return notes
        res.bags.append(str(record.bag))
        try:
            with WeldBagReader(record.bag, allow_truncated=record.killed_at_s is not None) as r:
                raw = [(m.topic, m.data) for m in r.messages()]
                decoded = {t: [m for _, m in r.decoded(t)] for t in DECODE if t in r.topics}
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

    def _limits(self, record: WeldRecord, decoded: Mapping[str, list[Any]]) -> list[str]:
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
        self, record: WeldRecord, raw: list[tuple[str, bytes]], counts: Mapping[str, int]
    ) -> list[str]:
        res, notes = self.result, []
        end_s = terminal_status_s(self.log.observed, record.weld_id)
        hi_s = (end_s if math.isfinite(end_s) else record.end_s) - EDGE_S
        if record.killed_at_s is not None:
            # a killed bag is a prefix: complete up to its last flush. Under load the recorder
            # may lag the graph, so the prefix is measured from the bag's own newest message
            # (less one flush interval and the cross-topic delivery spread), and the bag must
            # reach close to the kill
            stamps = [stamp_ns(d) * 1e-9 for _, d in raw]
            newest = max(stamps) if stamps else record.start_s
            hi_s = min(hi_s, newest - RECORDER_FLUSH_S - DELIVERY_MARGIN_S)
            behind = record.killed_at_s - newest
            if behind > KILLED_BAG_MAX_BEHIND_S:
                res.lost += 1
                res.failures.append(
                    f"killed bag ends {behind:.2f} s before the kill "
                    f"(> {KILLED_BAG_MAX_BEHIND_S:g} s: the recorder fell behind)"
                )
        window = (round((record.start_s + EDGE_S) * 1e9), round(hi_s * 1e9))
        lost = lost_messages(self.log.observed, raw, window)
        if record.killed_at_s is None:  # the machine's counts cover the edges of the weld
            for topic, n in record.published.items():
                missing = n - counts.get(topic, 0)
                if missing > 0:
                    lost[f"{topic} (count)"] += missing
        else:
            stamps = [stamp_ns(d) * 1e-9 for _, d in raw]
            last = max(stamps) if stamps else math.nan
            notes.append(
                f"bag readable up to {last:.2f} s, kill at {record.killed_at_s:.2f} s "
                f"({len(raw)} msgs)"
            )
        res.lost += sum(lost.values())
        res.details += [f"lost: {t} {n}" for t, n in sorted(lost.items())]
        return notes

    def _tool_temperature_limit_c(self, statuses: list[Any]) -> float | None:
        """The T_F limit of the weld's material, checked on every weld.

        None: the material is unknown, or the case injects temperature spikes (those samples
        are not the tool's temperature).
        """
        from fpj_common.materials import COMBINATIONS

        if "temperature:spike" in self.case.faults or not statuses:
            return None
        combination = COMBINATIONS.get(str(statuses[-1].job.material))
        return None if combination is None else combination.tool_temperature_limit_c

    def _behaviour(self, record: WeldRecord, decoded: Mapping[str, list[Any]]) -> list[str]:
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
            reasons = Counter(short_reason(d.reason) for d in steps)
            top = "; ".join(r for r, _ in reasons.most_common(2))
            notes.append(
                f"{name[0].upper()}-MPC safe moves {len(steps)}" + (f" ({top})" * bool(top))
            )
            if name in exp.fallback and not steps:
                res.failures.append(f"{name} MPC reported no safe move (expected one)")
            if name in exp.no_fallback and steps:
                res.failures.append(f"{name} MPC: {len(steps)} safe moves (expected none)")
        statuses = decoded.get(topics.WELD_STATUS, [])
        feed = feed_window(statuses, record.end_s)
        t_max = tool_temperature_max(decoded.get(topics.TOOL_TEMPERATURE, []), feed)
        f_max = force_max(decoded.get(topics.FORCE_TORQUE, []), feed)
        notes.append(f"T_F max {t_max:.1f} °C, F_a max {f_max:.0f} N")
        if exp.max_tool_temperature_c is not None and t_max > exp.max_tool_temperature_c:
            res.failures.append(f"T_F reached {t_max:.1f} °C > {exp.max_tool_temperature_c:g}")
        limit = self._tool_temperature_limit_c(statuses)
        if limit is not None:  # every weld, its whole span: T_F never above the material limit
            whole = tool_temperature_max(
                decoded.get(topics.TOOL_TEMPERATURE, []), (record.start_s, record.end_s)
            )
            if whole > limit:
                res.failures.append(f"T_F reached {whole:.1f} °C > the T_F limit {limit:g}")
        if exp.max_force_n is not None and f_max > exp.max_force_n:
            res.failures.append(f"F_a reached {f_max:.0f} N > {exp.max_force_n:g} N")
        if record.phase == "ABORTED":
            notes.append("retracted, spindle stopped" if record.retracted else "NOT retracted")
            if not record.retracted:
                res.failures.append("tool not retracted / spindle not stopped after the abort")
        if exp.kpis:
            notes.append(self._kpis(record))
        if self.log.lockstep_timeouts:
            notes.append(f"lock-step timeouts {self.log.lockstep_timeouts}")
        return notes

    def _kpis(self, record: WeldRecord) -> str:
        from fpj_recording.bag.analysis import load_weld_series, weld_report
        from fpj_recording.bag.errors import BagError
        from fpj_recording.bag.reader import WeldBagReader
        from fpj_studies.checks import kpi_checks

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
