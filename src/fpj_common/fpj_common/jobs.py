"""The weld job contract (``WeldJob.msg``): defaults for NaN fields, validation with a reason.

Any StartWeld server (the simulated machine, a real machine's driver) resolves a job with
:func:`resolve_job` and refuses it when :func:`validate_job` names a reason. The material
checks use the material database (:mod:`fpj_common.materials`); the machine's own ranges come
in as :class:`MachineRanges` (a machine profile, :mod:`fpj_common.machine_profile`); whether a
T_J / melt-depth target is reachable below the material's T_F limit needs a process model,
which comes in as a :data:`RequiredToolTemperature` function (fpj_thermal's feed-forward
provides one).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

from fpj_common.materials import COMBINATIONS, MaterialCombination
from fpj_common.weld_ids import weld_id_problem

DEFAULT_FEED_RATE_MM_MIN = 450.0
DEFAULT_N_START_RPM = 500.0
DEFAULT_SEAM_LENGTH_MM = 200.0


class MachineRanges(Protocol):
    """The machine limits a job is checked against (a machine profile's)."""

    @property
    def feed_rate_max_mm_min(self) -> float:
        """Fastest feed, mm/min."""
        ...

    @property
    def force_min_n(self) -> float:
        """Smallest F_set, N."""
        ...

    @property
    def force_max_n(self) -> float:
        """Largest F_set, N."""
        ...

    @property
    def n_start_min_rpm(self) -> float:
        """Smallest n_start, 1/min."""
        ...

    @property
    def spindle_speed_max_rpm(self) -> float:
        """Highest spindle speed, 1/min."""
        ...

    @property
    def seam_length_min_mm(self) -> float:
        """Seams must be longer than this, mm."""
        ...

    @property
    def seam_length_max_mm(self) -> float:
        """Longest seam, mm."""
        ...


#: ``(material, quantity, target, feed_rate_mm_min) -> T_F`` the target needs, degC (inf:
#: beyond any T_F the model searched); quantity is "joining_temperature" (T_J, degC) or
#: "melt_layer_thickness" (mm). Raises ``ValueError`` when it cannot tell.
RequiredToolTemperature = Callable[[str, str, float, float], float]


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
    preset = COMBINATIONS.get(job.material)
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


def validate_job(
    job: WeldJobSpec,
    limits: MachineRanges,
    *,
    required_tool_temperature: RequiredToolTemperature | None = None,
) -> str:
    """Why the resolved ``job`` cannot run on a machine with ``limits`` ("" when it can).

    Checks, in this order: weld id (:func:`fpj_common.weld_ids.weld_id_problem`), material,
    feed rate, force set-point, temperature set-point, n_start, seam length, the T_J /
    melt-depth target (:func:`target_problem`, with its reachability at the job's feed rate
    when ``required_tool_temperature`` is given), speed schedule.
    """
    if reason := weld_id_problem(job.weld_id):
        return reason
    preset = COMBINATIONS.get(job.material)
    if preset is None:
        return f"unknown material {job.material!r} (known: {', '.join(sorted(COMBINATIONS))})"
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
        return (
            f"temperature set-point {job.temperature_setpoint_c} degC outside the range: "
            f"{preset.limits_text()}"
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
    problem = target_problem(
        preset,
        job.target_joining_temperature_c,
        job.target_melt_depth_mm,
        feed_rate_mm_min=job.feed_rate_mm_min,
        required_tool_temperature=required_tool_temperature,
    )
    return problem or _schedule_problem(job, limits)


def target_problem(
    preset: MaterialCombination,
    target_joining_temperature_c: float,
    target_melt_depth_mm: float,
    *,
    feed_rate_mm_min: float = math.nan,
    required_tool_temperature: RequiredToolTemperature | None = None,
) -> str:
    """Why the T_J / melt-depth targets of the feed-forward are impossible ("" when not).

    NaN means "no target". T_J lies below T_F (the aluminium sheet conducts it down), so a
    T_J target must lie in the material's T_F set-point range too; a melt layer must be
    thinner than the plastic part; at most one target may be set. With a feed rate and
    ``required_tool_temperature``, the target must also be reachable at that feed rate with
    a T_F set-point in the range: the reason then names the target, the T_F it needs and the
    limit. StartWeld and the tj_estimator's parameters use this same check.
    """
    tj, melt = target_joining_temperature_c, target_melt_depth_mm
    if math.isfinite(tj) and math.isfinite(melt):
        return "set either a T_J target or a melt-depth target, not both"
    if math.isinf(tj) or (math.isfinite(tj) and not preset.temperature_setpoint_allowed(tj)):
        return f"T_J target {tj} degC outside the range: {preset.limits_text()}"
    thickness = preset.plastic_thickness_mm
    if math.isinf(melt) or (math.isfinite(melt) and not 0.0 < melt < thickness):
        return (
            f"melt-depth target {melt} mm must be > 0 and below the plastic's thickness "
            f"{thickness:g} mm"
        )
    if math.isfinite(tj):
        quantity, target, what = "joining_temperature", tj, f"T_J target {tj:g} degC"
    elif math.isfinite(melt):
        quantity, target, what = "melt_layer_thickness", melt, f"melt-depth target {melt:g} mm"
    else:
        return ""
    if required_tool_temperature is None or not math.isfinite(feed_rate_mm_min):
        return ""
    try:
        needed = required_tool_temperature(preset.name, quantity, target, feed_rate_mm_min)
    except ValueError as exc:
        return f"{what} cannot be checked: {exc}"
    high = preset.temperature_setpoint_range_c[1]
    if needed > high:
        need = f"{needed:.1f} degC" if math.isfinite(needed) else "more than the model covers"
        return (
            f"{what} unreachable at {feed_rate_mm_min:g} mm/min: it needs T_F {need}, "
            f"above the highest set-point {high:g} degC (T_F limit "
            f"{preset.tool_temperature_limit_c:g} degC = {preset.plastic.name} decomposition "
            f"{preset.plastic.decomposition_temperature_c:g} degC less the margin)"
        )
    return ""


def _schedule_problem(job: WeldJobSpec, limits: MachineRanges) -> str:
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
