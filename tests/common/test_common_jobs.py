"""The weld job contract: set-point range and T_J / melt-depth reachability per material."""

from __future__ import annotations

import math

import pytest

from fpj_common.jobs import WeldJobSpec, resolve_job, target_problem, validate_job
from fpj_common.machine_profile import default_machine_profile
from fpj_common.materials import COMBINATIONS, get_combination
from fpj_sim.core.machine import MachineSim
from fpj_thermal.core.feedforward import required_tool_temperature_c

LIMITS = default_machine_profile()


@pytest.mark.parametrize("name", sorted(COMBINATIONS))
def test_setpoints_above_the_range_are_rejected_naming_the_limit(name: str) -> None:
    """Issue 14 item 2: T_set at the old top (decomposition) left no room for overshoot."""
    c = get_combination(name)
    top = c.temperature_setpoint_range_c[1]
    ok = resolve_job(WeldJobSpec(material=name, temperature_setpoint_c=top))
    assert validate_job(ok, LIMITS) == ""
    for t_set in (top + 0.5, c.plastic.decomposition_temperature_c):
        job = resolve_job(WeldJobSpec(material=name, temperature_setpoint_c=t_set))
        reason = validate_job(job, LIMITS)
        assert f"({c.temperature_setpoint_range_c[0]:g}, {top:g}] degC" in reason
        assert f"T_F limit {c.tool_temperature_limit_c:g} degC" in reason


def test_unreachable_melt_target_is_rejected_naming_target_need_and_limit() -> None:
    """The issue's command: PE-HD, 525 mm/min, melt depth 0.6 mm needs T_F ≈ 316 °C."""
    job = resolve_job(WeldJobSpec(feed_rate_mm_min=525.0, target_melt_depth_mm=0.6))
    assert validate_job(job, LIMITS) == ""  # without the process model: not checked
    reason = validate_job(job, LIMITS, required_tool_temperature=required_tool_temperature_c)
    assert "melt-depth target 0.6 mm unreachable at 525 mm/min" in reason
    needed = float(reason.split("needs T_F ")[1].split(" degC")[0])
    assert 310.0 < needed < 325.0
    assert "highest set-point 275 degC" in reason and "T_F limit 290 degC" in reason
    lower = resolve_job(WeldJobSpec(feed_rate_mm_min=525.0, target_melt_depth_mm=0.45))
    assert validate_job(lower, LIMITS, required_tool_temperature=required_tool_temperature_c) == ""
    assert required_tool_temperature_c("pehd_6082", "melt_layer_thickness", 0.45, 525.0) < 275.0


def test_unreachable_tj_target_is_rejected_and_a_reachable_one_accepted() -> None:
    pehd = get_combination("pehd_6082")
    model = required_tool_temperature_c
    # T_J lies a little below T_F: 274.9 degC needs more than the 275 degC top at 750 mm/min
    reason = target_problem(
        pehd, 274.9, math.nan, feed_rate_mm_min=750.0, required_tool_temperature=model
    )
    assert "T_J target 274.9 degC unreachable at 750 mm/min" in reason
    assert (
        target_problem(
            pehd, 230.0, math.nan, feed_rate_mm_min=450.0, required_tool_temperature=model
        )
        == ""
    )


def test_machine_startweld_uses_the_process_model() -> None:
    machine = MachineSim(required_tool_temperature=required_tool_temperature_c)
    job = WeldJobSpec(feed_rate_mm_min=525.0, target_melt_depth_mm=0.6)
    result = machine.start(job)
    assert not result.accepted and "needs T_F" in result.reason and not machine.running
    assert machine.start(WeldJobSpec(feed_rate_mm_min=525.0, target_melt_depth_mm=0.45)).accepted


def test_machine_reports_setpoints_beyond_the_range() -> None:
    machine = MachineSim()
    assert machine.observe_temperature_setpoint(1000.0, source="x") == ""  # no weld: ignored
    assert machine.start(WeldJobSpec(seam_length_mm=100.0)).accepted
    machine.advance()
    assert machine.observe_temperature_setpoint(250.0, source="x") == ""
    reason = machine.observe_temperature_setpoint(1000.0, source="x")
    assert "clamped to 275" in reason
    machine.observe_temperature_setpoint(1000.0, source="x")
    note = "target unreachable: ..."
    assert machine.observe_temperature_setpoint(275.0, source="ff", clamp_reason=note) == note
    status = machine.status()
    assert status.counters.setpoints_clamped == 3
    assert status.message == f"set-point from ff: {note}"
    assert machine.totals.setpoints_clamped == 3
