"""Weld jobs: defaults for NaN fields, validation with a readable reason."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

from fpj_sim.core.config import MachineLimits
from fpj_sim.core.materials import PRESETS, MaterialPreset

DEFAULT_FEED_RATE_MM_MIN = 450.0
DEFAULT_N_START_RPM = 500.0
DEFAULT_SEAM_LENGTH_MM = 200.0


@dataclass(frozen=True)
class WeldJobSpec:
    """A weld job as the core sees it (``WeldJob.msg``); NaN means "default".

    Not validated on construction: a bad job is a request to reject with a reason
    (:func:`validate_job`), not a programming error.
    """

    material: str = "pehd_6082"
    feed_rate_mm_min: float = math.nan
    force_setpoint_n: float = math.nan
    temperature_setpoint_c: float = math.nan
    n_start_rpm: float = math.nan
    seam_length_mm: float = math.nan
    seed: int = 0
    temperature_control: bool = True
    speed_schedule_position_mm: tuple[float, ...] = ()
    speed_schedule_rpm: tuple[float, ...] = ()
    weld_id: str = ""
    target_joining_temperature_c: float = math.nan
    target_melt_depth_mm: float = math.nan


def resolve_job(job: WeldJobSpec) -> WeldJobSpec:
    """``job`` with NaN fields replaced by the defaults (material preset, 450 mm/min, ...).

    An unknown material keeps its NaNs (validation rejects it anyway).
    """
    preset = PRESETS.get(job.material)
    if preset is None:
        return job

    def pick(value: float, default: float) -> float:
        return default if math.isnan(value) else value

    return replace(
        job,
        feed_rate_mm_min=pick(job.feed_rate_mm_min, DEFAULT_FEED_RATE_MM_MIN),
        force_setpoint_n=pick(job.force_setpoint_n, preset.default_force_setpoint_n),
        temperature_setpoint_c=pick(
            job.temperature_setpoint_c, preset.default_temperature_setpoint_c
        ),
        n_start_rpm=pick(job.n_start_rpm, DEFAULT_N_START_RPM),
        seam_length_mm=pick(job.seam_length_mm, DEFAULT_SEAM_LENGTH_MM),
    )


def validate_job(job: WeldJobSpec, limits: MachineLimits) -> str:
    """Why the resolved ``job`` cannot run on a machine with ``limits`` ("" when it can).

    Checks, in this order: material, feed rate, force set-point, temperature set-point,
    n_start, seam length, speed schedule.
    """
    preset = PRESETS.get(job.material)
    if preset is None:
        return f"unknown material {job.material!r} (known: {', '.join(sorted(PRESETS))})"
    v = job.feed_rate_mm_min
    if not (math.isfinite(v) and 0 < v <= limits.feed_rate_max_mm_min):
        return (
            f"feed rate {v} mm/min outside the machine's range "
            f"(0, {limits.feed_rate_max_mm_min:g}] mm/min"
        )
    force = job.force_setpoint_n
    if not (math.isfinite(force) and limits.force_min_n <= force <= limits.force_max_n):
        return (
            f"force set-point {force} N outside the machine's range "
            f"[{limits.force_min_n:g}, {limits.force_max_n:g}] N"
        )
    if not preset.temperature_setpoint_allowed(job.temperature_setpoint_c):
        low, high = preset.temperature_setpoint_range_c
        return (
            f"temperature set-point {job.temperature_setpoint_c} degC outside what "
            f"{preset.plastic.layer.name} allows ({low:g}, {high:g}] degC "
            "(above ambient, below decomposition)"
        )
    n_start = job.n_start_rpm
    if not (
        math.isfinite(n_start)
        and limits.n_start_min_rpm <= n_start <= limits.spindle_speed_max_rpm
    ):
        return (
            f"n_start {n_start} 1/min outside the spindle's range "
            f"[{limits.n_start_min_rpm:g}, {limits.spindle_speed_max_rpm:g}] 1/min"
        )
    seam = job.seam_length_mm
    if not (math.isfinite(seam) and limits.seam_length_min_mm < seam <= limits.seam_length_max_mm):
        return (
            f"seam length {seam} mm must be > {limits.seam_length_min_mm:g} mm "
            f"(60 mm run-in + 10 mm run-out) and <= {limits.seam_length_max_mm:g} mm"
        )
    return _target_problem(job, preset) or _schedule_problem(job, limits)


def _target_problem(job: WeldJobSpec, preset: MaterialPreset) -> str:
    """Why the T_J / melt-depth targets of the feed-forward are impossible ("" when not).

    T_J lies below T_F (the aluminium sheet conducts it down), so a T_J target must lie in
    the plastic's T_F range too; a melt layer must be thinner than the plastic part; at most
    one target may be set.
    """
    tj, melt = job.target_joining_temperature_c, job.target_melt_depth_mm
    if math.isfinite(tj) and math.isfinite(melt):
        return "set either a T_J target or a melt-depth target, not both"
    if math.isinf(tj) or (math.isfinite(tj) and not preset.temperature_setpoint_allowed(tj)):
        low, high = preset.temperature_setpoint_range_c
        return (
            f"T_J target {tj} degC outside what {preset.plastic.layer.name} allows "
            f"({low:g}, {high:g}] degC"
        )
    thickness = preset.plastic.layer.thickness_mm
    if math.isinf(melt) or (math.isfinite(melt) and not 0.0 < melt < thickness):
        return (
            f"melt-depth target {melt} mm must be > 0 and below the plastic's thickness "
            f"{thickness:g} mm"
        )
    return ""


def _schedule_problem(job: WeldJobSpec, limits: MachineLimits) -> str:
    positions, speeds = job.speed_schedule_position_mm, job.speed_schedule_rpm
    if len(positions) != len(speeds):
        return f"speed schedule has {len(positions)} positions but {len(speeds)} speeds"
    if not all(math.isfinite(p) and 0 <= p <= job.seam_length_mm for p in positions):
        return f"speed schedule positions must lie on the seam [0, {job.seam_length_mm:g}] mm"
    if any(b <= a for a, b in itertools.pairwise(positions)):
        return "speed schedule positions must increase"
    top = limits.spindle_speed_max_rpm
    if not all(math.isfinite(n) and limits.n_start_min_rpm <= n <= top for n in speeds):
        return f"speed schedule speeds must lie in [{limits.n_start_min_rpm:g}, {top:g}] 1/min"
    return ""


def scheduled_speed_rpm(job: WeldJobSpec, seam_position_mm: float) -> float:
    """The open-loop speed of a system-identification job at ``seam_position_mm``, 1/min."""
    speed = job.n_start_rpm
    for position, rpm in zip(job.speed_schedule_position_mm, job.speed_schedule_rpm, strict=True):
        if seam_position_mm >= position:
            speed = rpm
    return speed
