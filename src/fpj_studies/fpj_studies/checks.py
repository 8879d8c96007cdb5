"""Goals a recorded weld is checked against (the in-process test, the main job, the campaign).

- |T̄_F − T_set| within a tolerance (2 K for PE-HD / 6082, 3 K for the other materials);
- |F̄_a − F_set| ≤ 25 N;
- σ_F no worse than the run-out causes: the run-out is periodic in one revolution, so the
  force averaged over a revolution holds what the controller adds; it may add at most 5 % to
  σ_F: σ_F ≤ 1.05·σ_runout with σ_runout² = σ_F² − σ_rev²;
- no command clamped by the machine, the weld DONE with every phase reached;
- no T_F sample of the whole weld above the material's T_F limit (the material database);
- with the T_J feed-forward on: the T_J (2 K) or melt-depth (5 %) target reached, T̄_F measured
  against the set-point the feed-forward gave;
- every message the machine published is in the bag.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from fpj_common.materials import COMBINATIONS
from fpj_recording.bag.analysis import WeldReport

FORCE_GOAL_N = 25.0
RUNOUT_SIGMA_FACTOR = 1.05
ALL_PHASES = ("PLUNGE", "FEED", "WITHDRAW", "DONE")


def temperature_goal_k(material: str) -> float:
    """Tolerance of |T̄_F − T_set|: 2 K on the controllers' own material, else 3 K."""
    return 2.0 if material == "pehd_6082" else 3.0


def runout_sigma_ratio(sigma_force_n: float, sigma_revolution_average_n: float) -> float:
    """σ_F / σ_runout with σ_runout² = σ_F² − σ_rev² (1.0 = the run-out alone)."""
    runout_sq = sigma_force_n**2 - sigma_revolution_average_n**2
    return sigma_force_n / math.sqrt(runout_sq) if runout_sq > 0 else math.inf


def clamped_commands(report: WeldReport) -> int:
    """Spindle and plunge commands the machine clamped to its limits in this weld."""
    counters = report.clamps
    return counters.get("spindle_commands_clamped", 0) + counters.get("plunge_commands_clamped", 0)


@dataclass(frozen=True)
class Check:
    """One goal: met or not, and the numbers behind it."""

    ok: bool
    detail: str


def kpi_checks(report: WeldReport) -> dict[str, Check]:
    """The KPI goals of one weld report (NaN values never meet a goal)."""
    t_err = report.tool_temperature_c.mean - report.temperature_setpoint_c
    t_tol = temperature_goal_k(report.material)
    f_err = report.axial_force_n.mean - report.force_setpoint_n
    ratio = runout_sigma_ratio(
        report.axial_force_n.std, report.axial_force_revolution_average_n.std
    )
    clamps = sum(
        report.clamps.get(k, 0) for k in ("spindle_commands_clamped", "plunge_commands_clamped")
    )
    missing = [p for p in ALL_PHASES if p not in report.phases_reached]
    checks = _feedforward_checks(report)
    combination = COMBINATIONS.get(report.material)
    if combination is not None:
        limit, t_max = combination.tool_temperature_limit_c, report.tool_temperature_max_c
        checks["tf_limit"] = Check(
            t_max <= limit, f"T_F max {t_max:.1f} °C (≤ the T_F limit {limit:g} °C)"
        )
    return checks | {
        "temperature": Check(abs(t_err) <= t_tol, f"T̄_F − T_set = {t_err:+.2f} K (≤ {t_tol:g})"),
        "force": Check(abs(f_err) <= FORCE_GOAL_N, f"F̄_a − F_set = {f_err:+.1f} N (≤ 25)"),
        "sigma_force": Check(
            ratio <= RUNOUT_SIGMA_FACTOR,
            f"σ_F = {report.axial_force_n.std:.1f} N, σ_F/σ_runout = {ratio:.3f} (≤ 1.05)",
        ),
        "clamps": Check(clamps == 0, f"{clamps} commands clamped"),
        "phases": Check(
            not missing and report.final_phase == "DONE",
            f"reached {' → '.join(report.phases_reached)}",
        ),
    }


def _feedforward_checks(report: WeldReport) -> dict[str, Check]:
    """With a T_J or melt-depth target (feed-forward on): the target reached within 2 K / 5 %."""
    checks = {}
    tj_target, melt_target = report.target_joining_temperature_c, report.target_melt_depth_mm
    if math.isfinite(tj_target):
        err = report.joining_temperature_c.mean - tj_target
        checks["tj_target"] = Check(abs(err) <= 2.0, f"T̄_J − target = {err:+.2f} K (≤ 2)")
    if math.isfinite(melt_target):
        err = report.melt_layer_thickness_mm.mean - melt_target
        ok = abs(err) <= 0.05 * melt_target
        checks["melt_target"] = Check(ok, f"melt − target = {err:+.3f} mm (≤ 5 %)")
    return checks


def recording_check(published: Mapping[str, int], recorded: Mapping[str, int]) -> Check:
    """Every message the machine published on a topic is in the bag."""
    lost = {t: n - recorded.get(t, 0) for t, n in published.items() if recorded.get(t, 0) < n}
    if lost:
        return Check(False, "lost: " + ", ".join(f"{t} {n}" for t, n in sorted(lost.items())))
    return Check(True, f"{sum(published.values())} machine messages, all recorded")
