"""Weld cycle: job validation, phases, abort, watchdog, clamping and counters."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fpj_common.jobs import WeldJobSpec, resolve_job
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.faults import parse_faults
from fpj_sim.core.machine import (
    FEED_START_TMS_SILENT_S,
    CommandOutcome,
    MachineSim,
    Phase,
    SpindleMode,
)
from fpj_sim.core.scripted import ScriptedController, advance_until, run_until_end
from fpj_sim.errors import ConfigError

SHORT = WeldJobSpec(seam_length_mm=80.0, feed_rate_mm_min=600.0, seed=1)
TICK_S = MachineConfig().tick_s  # machine tick, s
TICKS_PER_S = round(1.0 / TICK_S)


@pytest.mark.parametrize(
    ("job", "reason"),
    [
        (WeldJobSpec(material="steel"), "unknown material 'steel'"),
        (WeldJobSpec(feed_rate_mm_min=0.0), "feed rate 0.0 mm/min outside"),
        (WeldJobSpec(feed_rate_mm_min=-10.0), "feed rate -10.0 mm/min outside"),
        (WeldJobSpec(feed_rate_mm_min=5000.0), "feed rate 5000.0 mm/min outside"),
        (WeldJobSpec(feed_rate_mm_min=math.inf), "feed rate inf mm/min outside"),
        (WeldJobSpec(temperature_setpoint_c=20.0), "above ambient, below decomposition"),
        (WeldJobSpec(temperature_setpoint_c=350.0), "PE-HD allows"),
        (WeldJobSpec(material="ppscf_2024", temperature_setpoint_c=500.0), "PPS-CF allows"),
        (WeldJobSpec(force_setpoint_n=100.0), "force set-point 100.0 N outside"),
        (WeldJobSpec(force_setpoint_n=9000.0), "force set-point 9000.0 N outside"),
        (WeldJobSpec(seam_length_mm=70.0), "seam length 70.0 mm must be > 70"),
        (WeldJobSpec(seam_length_mm=20.0), "seam length 20.0 mm must be > 70"),
        (WeldJobSpec(n_start_rpm=0.0), "n_start 0.0 1/min outside"),
        (WeldJobSpec(target_joining_temperature_c=5000.0), "T_J target 5000.0 degC outside"),
        (WeldJobSpec(target_melt_depth_mm=100.0), "below the plastic's thickness 5 mm"),
        (WeldJobSpec(target_melt_depth_mm=-1.0), "melt-depth target -1.0 mm must be > 0"),
        (
            WeldJobSpec(target_joining_temperature_c=230.0, target_melt_depth_mm=0.5),
            "not both",
        ),
        (
            WeldJobSpec(speed_schedule_position_mm=(100.0,), speed_schedule_rpm=()),
            "1 positions but 0 speeds",
        ),
        (
            WeldJobSpec(speed_schedule_position_mm=(100.0,), speed_schedule_rpm=(5000.0,)),
            "speeds must lie in",
        ),
    ],
)
def test_bad_jobs_rejected_with_reason_machine_unchanged(job: WeldJobSpec, reason: str) -> None:
    machine = MachineSim()
    result = machine.start(job)
    assert not result.accepted
    assert reason in result.reason
    assert machine.phase == Phase.IDLE and machine.weld_id == ""
    machine.advance()
    assert machine.phase == Phase.IDLE


def test_nan_fields_take_the_defaults() -> None:
    job = resolve_job(WeldJobSpec(material="ppscf_2024"))
    assert (job.feed_rate_mm_min, job.force_setpoint_n, job.temperature_setpoint_c) == (
        450.0,
        2500.0,
        300.0,
    )
    assert (job.n_start_rpm, job.seam_length_mm) == (500.0, 200.0)


def test_start_while_running_is_rejected() -> None:
    machine = MachineSim()
    first = machine.start(SHORT)
    assert first.accepted and first.weld_id == "weld-0001"
    machine.advance()
    second = machine.start(SHORT)
    assert not second.accepted
    assert "weld 'weld-0001' is running (plunge)" in second.reason
    assert machine.weld_id == "weld-0001"


def test_scripted_closed_loop_runs_every_phase_to_done() -> None:
    machine = MachineSim()
    assert machine.start(SHORT).accepted
    outputs = run_until_end(machine, ScriptedController(2000.0, speed_rpm=350.0), max_time_s=60)
    phases = [s.phase for out in outputs for s in out.statuses]
    changes = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert changes == [Phase.PLUNGE, Phase.FEED, Phase.WITHDRAW, Phase.DONE]
    last = outputs[-1]
    assert last.axis.seam_position_mm == pytest.approx(80.0)
    assert last.axis.spindle_speed_rpm == 0.0
    assert last.axis.plunge_depth_mm == pytest.approx(-2.0)
    counters = machine.status().counters
    assert counters.plunge_commands_clamped == 0 and counters.spindle_commands_clamped == 0
    assert counters.watchdog_holds == 0
    feed = [o for o in outputs if o.axis.phase == Phase.FEED]
    assert {o.axis.feed_rate_mm_min for o in feed} == {600.0}
    statuses = [s for o in outputs for s in o.statuses]
    plunge = [s for s in statuses if s.phase == Phase.PLUNGE]
    assert not plunge[0].force_control_active and plunge[-1].force_control_active
    assert all(s.temperature_control_active for s in statuses if s.phase == Phase.FEED)
    assert not any(s.force_control_active for s in statuses if s.phase >= Phase.WITHDRAW)


def test_flags_at_contact_and_feed_and_status_rate() -> None:
    machine = MachineSim()
    machine.start(SHORT)
    ctrl = ScriptedController(2000.0)
    advance_until(machine, ctrl, Phase.FEED)
    status = machine.status()
    assert status.contact and status.force_control_active and status.temperature_control_active
    stamps = []
    for _ in range(TICKS_PER_S):  # 1 s of feed: 10 periodic statuses
        ctrl.command(machine)
        out = machine.advance()
        ctrl.observe(out)
        stamps += [s.stamp_s for s in out.statuses]
    assert len(stamps) == 10
    assert np.allclose(np.diff(stamps), 0.1)


@pytest.mark.parametrize("phase", [Phase.PLUNGE, Phase.FEED, Phase.WITHDRAW])
def test_abort_in_each_phase_retracts_and_stops(phase: Phase) -> None:
    machine = MachineSim()
    machine.start(SHORT)
    ctrl = ScriptedController(2000.0)
    advance_until(machine, ctrl, phase)
    assert machine.abort("operator").accepted
    assert machine.phase == Phase.ABORTED
    assert not machine.force_control_active and not machine.temperature_control_active
    out = machine.advance()
    assert out.warnings == ("aborted: operator",) and "aborted: operator" in out.events
    for _ in range(2 * TICKS_PER_S):  # 2 s to retract and stop
        out = machine.advance()
        assert out.warnings == ()
    assert out.axis.plunge_depth_mm == pytest.approx(-2.0)
    assert out.axis.spindle_speed_rpm == 0.0
    assert machine.status().message == "aborted: operator"
    assert not machine.abort("again").accepted
    assert machine.start(SHORT).accepted  # a new weld after an abort


def test_commands_are_clamped_counted_or_ignored() -> None:
    machine = MachineSim()
    machine.start(SHORT)
    assert machine.command_plunge(0.5) == CommandOutcome.INACTIVE  # before contact
    ctrl = ScriptedController(2000.0)
    advance_until(machine, ctrl, Phase.FEED)
    depth = machine.axis_depth_mm
    assert machine.command_plunge(depth + 0.01) == CommandOutcome.APPLIED
    assert machine.command_plunge(depth + 0.5) == CommandOutcome.CLAMPED  # rate
    assert machine.command_plunge(9.0) == CommandOutcome.CLAMPED  # depth range
    assert machine.command_plunge(math.nan) == CommandOutcome.NON_FINITE
    assert machine.command_spindle(SpindleMode.SPEED, speed_rpm=9000.0) == CommandOutcome.CLAMPED
    assert (
        machine.command_spindle(SpindleMode.ACCELERATION, acceleration_rpm_s=-5000.0)
        == CommandOutcome.CLAMPED
    )
    assert (
        machine.command_spindle(SpindleMode.ACCELERATION, acceleration_rpm_s=math.inf)
        == CommandOutcome.NON_FINITE
    )
    assert machine.command_spindle(7, speed_rpm=100.0) == CommandOutcome.INVALID
    counters = machine.status().counters
    assert counters.plunge_commands_clamped == 2
    assert counters.spindle_commands_clamped == 2
    assert counters.commands_non_finite == 2
    assert counters.commands_ignored_inactive == 1
    assert counters.commands_invalid == 1
    # clamped acceleration is applied at the limit: 1000 1/min/s for one tick
    before = machine.spindle_speed_rpm
    machine.advance()
    assert machine.spindle_speed_rpm == pytest.approx(before - 1000.0 * TICK_S)
    # clamped depth: the axis moves towards 1.5 mm at 2 mm/s, never beyond the range
    machine.command_plunge(9.0)
    start = machine.axis_depth_mm
    out = machine.advance()
    assert out.axis.plunge_depth_mm == pytest.approx(start + 2.0 * TICK_S)
    assert out.axis.plunge_rate_mm_s == pytest.approx(2.0)


def test_watchdog_holds_then_aborts_when_force_controller_silent() -> None:
    machine = MachineSim()
    machine.start(SHORT)
    ctrl = ScriptedController(2000.0)
    advance_until(machine, ctrl, Phase.FEED)
    machine.command_plunge(machine.axis_depth_mm + 0.03)
    depths, warnings = [], []
    for _ in range(round(1.2 * TICKS_PER_S)):  # spindle keeps commanding, force ctrl silent
        machine.command_spindle(SpindleMode.SPEED, speed_rpm=300.0)
        out = machine.advance()
        depths.append(out.axis.plunge_depth_mm)
        warnings += out.warnings
        if machine.phase == Phase.ABORTED:
            break
    status = machine.status()
    assert status.counters.watchdog_holds == 1
    assert status.phase == Phase.ABORTED
    assert "force controller silent" in status.message
    assert [w for w in warnings if "silent" in w or "aborted" in w] == warnings
    assert len(warnings) == 2  # the hold, then the abort: the node logs both as warnings
    # the silence is seen at the start of the first tick past 1 s and stamped at its end
    silent_s = status.stamp_s - (out.time_s - len(depths) * TICK_S)
    assert 1.0 <= silent_s <= 1.0 + 2 * TICK_S + 1e-9


def test_watchdog_hold_of_speed_then_resume() -> None:
    machine = MachineSim()
    machine.start(SHORT)
    ctrl = ScriptedController(2000.0, speed_rpm=300.0)
    advance_until(machine, ctrl, Phase.FEED)
    machine.command_spindle(SpindleMode.ACCELERATION, acceleration_rpm_s=100.0)
    speeds = []
    for _ in range(round(0.8 * TICKS_PER_S)):  # 0.8 s without spindle commands, force loop on
        if machine.force_control_active:
            machine.command_plunge(machine.axis_depth_mm)
        speeds.append(machine.advance().axis.spindle_speed_rpm)
    assert machine.status().counters.watchdog_holds == 1
    assert machine.phase == Phase.FEED
    held = speeds[-round(0.2 * TICKS_PER_S) :]  # the last 0.2 s
    assert max(held) == min(held)  # held after 0.3 s of silence
    assert machine.command_spindle(SpindleMode.SPEED, speed_rpm=320.0) == CommandOutcome.APPLIED


def test_system_identification_job_follows_the_speed_schedule() -> None:
    job = WeldJobSpec(
        feed_rate_mm_min=600.0,
        seam_length_mm=100.0,
        force_setpoint_n=1750.0,
        temperature_control=False,
        speed_schedule_position_mm=(30.0, 60.0),
        speed_schedule_rpm=(1000.0, 700.0),
    )
    machine = MachineSim()
    machine.start(job)
    ctrl = ScriptedController(1750.0)
    outputs = run_until_end(machine, ctrl, max_time_s=60)
    feed = [o.axis for o in outputs if o.axis.phase == Phase.FEED]
    assert not any(s.temperature_control_active for o in outputs for s in o.statuses)
    before = [a.spindle_speed_rpm for a in feed if a.seam_position_mm < 30.0]
    middle = [a.spindle_speed_rpm for a in feed if 40.0 <= a.seam_position_mm < 60.0]
    after = [a.spindle_speed_rpm for a in feed if a.seam_position_mm >= 70.0]
    assert set(before) == {500.0} and set(middle) == {1000.0} and set(after) == {700.0}
    assert machine.phase == Phase.DONE
    assert machine.status().counters.watchdog_holds == 0


def _gated(band_k: float, max_wait_s: float = 20.0) -> MachineConfig:
    base = MachineConfig()
    cycle = replace(base.cycle, feed_start_band_k=band_k, feed_start_max_wait_s=max_wait_s)
    return replace(base, cycle=cycle)


def _feed_start(
    config: MachineConfig, job: WeldJobSpec, warnings: list[str] | None = None
) -> tuple[float, list[tuple[float, float]], list[str]]:
    """Sim time of the first FEED tick, (tick time, newest valid TMS sample) up to it, events.

    ``warnings`` collects the events the machine marks as warnings.
    """
    machine = MachineSim(config)
    assert machine.start(job).accepted
    ctrl = ScriptedController(resolve_job(job).force_setpoint_n)
    latest, seen, events = -math.inf, [], []
    for _ in range(60 * TICKS_PER_S):
        ctrl.command(machine)
        out = machine.advance()
        ctrl.observe(out)
        events += out.events
        if warnings is not None:
            warnings += out.warnings
        for block in out.temperature_blocks:
            valid = block.temperature_c[np.isfinite(block.temperature_c)]
            latest = float(valid[-1]) if len(valid) else latest
        seen.append((out.time_s, latest))
        if out.axis.phase == Phase.FEED:  # the tick whose samples started the feed
            return out.time_s, seen, events
    raise AssertionError("the feed did not start within 60 s")


GATED_JOB = WeldJobSpec(seam_length_mm=80.0, feed_rate_mm_min=750.0, seed=3)


def test_temperature_gated_feed_start_waits_for_the_tms_reading() -> None:
    """The feed starts at the first tick whose newest TMS sample reaches T_set − band."""
    threshold_c = resolve_job(GATED_JOB).temperature_setpoint_c - 50.0
    plain_s, _, _ = _feed_start(MachineConfig(), GATED_JOB)
    warnings: list[str] = []
    gated_s, seen, events = _feed_start(_gated(50.0), GATED_JOB, warnings)
    assert warnings == []  # a gate that opened as planned is no warning
    assert gated_s > plain_s + 2.0  # the tool heats on the spot at n_start first
    assert all(t_c < threshold_c for _, t_c in seen[:-1])
    assert seen[-1][1] >= threshold_c
    assert any("the feed waits for T_F >= 190.0 degC" in e for e in events)
    assert not any("without" in e for e in events)


def test_gated_feed_starts_anyway_after_the_longest_wait() -> None:
    job = replace(GATED_JOB, n_start_rpm=150.0)  # heats far too slowly for 190 degC in 2 s
    plain_s, _, _ = _feed_start(MachineConfig(), job)
    warnings: list[str] = []
    gated_s, seen, events = _feed_start(_gated(50.0, max_wait_s=2.0), job, warnings)
    assert [w for w in warnings if "feed started without T_F >= 190.0 degC" in w] == warnings
    assert len(warnings) == 1  # the node logs it at warning level
    assert gated_s == pytest.approx(plain_s + 2.0, abs=1.5 * TICK_S)
    assert seen[-1][1] < 190.0
    assert any("feed started without T_F >= 190.0 degC" in e for e in events)


def test_gated_start_does_not_heat_the_spot_blind_in_a_tms_drop_out() -> None:
    """No valid TMS sample for 0.5 s while the feed waits: the feed starts at once."""
    plain_s, _, _ = _feed_start(MachineConfig(), GATED_JOB)
    gated_s, _, _ = _feed_start(_gated(50.0), GATED_JOB)
    drop_s = plain_s + 0.5  # weld time = sim time: the first weld starts at t = 0
    config = replace(
        _gated(50.0), faults=parse_faults(f"temperature:dropout:{drop_s}:20", time_base="weld")
    )
    started_s, seen, events = _feed_start(config, GATED_JOB)
    assert drop_s + FEED_START_TMS_SILENT_S <= started_s <= drop_s + FEED_START_TMS_SILENT_S + 0.2
    assert started_s < gated_s - 1.0
    assert seen[-1][1] < 190.0
    assert any("no valid TMS sample for 0.5 s" in e for e in events)


def test_gate_is_off_for_jobs_without_temperature_control() -> None:
    job = replace(GATED_JOB, temperature_control=False)
    assert _feed_start(_gated(50.0), job)[0] == _feed_start(MachineConfig(), job)[0]


@pytest.mark.parametrize("field", ["dwell_s", "feed_start_band_k", "feed_start_max_wait_s"])
def test_negative_waits_are_rejected(field: str) -> None:
    with pytest.raises(ConfigError, match="waits >= 0"):
        replace(MachineConfig().cycle, **{field: -1.0})
