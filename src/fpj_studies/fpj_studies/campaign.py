"""``fpj-campaign``: the paper's validation grids (Tables 4–6) on the simulated machine.

Every row is one full weld through the in-process graph (lock-step, recorded) per controller
profile: ``paper`` (the paper's controller) and ``fpj`` (ours), on the same plant with the
same seed, so both see the same disturbance realisation. The controllers keep the PE-HD /
EN AW-6082-T6 model for all three material combinations (the model uncertainty of section
6.2). Welds run in parallel on the weld engine (:mod:`fpj_studies.engine`: Dask
workers, each with a ROS domain of its own). The result is a table of the paper's measured
values, the paper profile and our profile side by side (``campaign.md``) and one CSV line per
(table, material, feed rate, T_set, profile) (``campaign.csv``), with the goals of
:mod:`fpj_studies.checks` checked per weld
(|T̄_F − T_set| ≤ 2 K on Table 4, ≤ 3 K on Tables 5–6; |F̄_a − F_set| ≤ 25 N; σ_F no worse
than the run-out causes; no clamp; weld DONE) and the comparison of the two profiles.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from fpj_common.jobs import WeldJobSpec
from fpj_control.core.profiles import CONTROLLER_PROFILES
from fpj_recording.bag.recording import output_dir_problem
from fpj_studies.checks import (
    FORCE_GOAL_N,
    RUNOUT_SIGMA_FACTOR,
    clamped_commands,
    kpi_checks,
    recording_check,
    runout_sigma_ratio,
)
from fpj_studies.engine import EngineOptions, WeldEngine
from fpj_studies.errors import CampaignError, GraphError, StudiesError
from fpj_tools.argtypes import seed_int

if TYPE_CHECKING:
    from fpj_recording.bag.analysis import WeldSeries

#: the profiles of a campaign, in the order of the side-by-side table
CAMPAIGN_PROFILES = ("paper", "fpj")
#: the averaging interval of the second T_F spread, s (sensor noise averages out in it)
AVERAGE_INTERVAL_S = 1.0

#: (table, material, F_set N, v mm/min, T_set °C, paper T̄_F, σ_TF, F̄_a, σ_Fa)
PAPER_ROWS: tuple[tuple[str, str, float, float, float, float, float, float, float], ...] = (
    ("4", "pehd_6082", 2000, 150, 220, 221.7, 0.86, 2011.4, 256.9),
    ("4", "pehd_6082", 2000, 150, 240, 241.6, 0.79, 2008.9, 295.4),
    ("4", "pehd_6082", 2000, 150, 260, 261.8, 2.19, 2010.7, 312.6),
    ("4", "pehd_6082", 2000, 225, 220, 222.4, 1.02, 2013.4, 201.4),
    ("4", "pehd_6082", 2000, 225, 240, 242.5, 0.82, 2020.7, 257.6),
    ("4", "pehd_6082", 2000, 225, 260, 262.5, 1.22, 2019.4, 325.2),
    ("4", "pehd_6082", 2000, 450, 220, 221.2, 2.08, 1998.6, 186.9),
    ("4", "pehd_6082", 2000, 450, 240, 241.3, 3.22, 2012.6, 224.9),
    ("4", "pehd_6082", 2000, 450, 260, 258.4, 4.50, 2003.3, 220.6),
    ("4", "pehd_6082", 2000, 600, 220, 219.2, 3.23, 1973.1, 260.8),
    ("4", "pehd_6082", 2000, 600, 240, 236.9, 5.30, 2001.1, 261.3),
    ("4", "pehd_6082", 2000, 600, 260, 255.0, 6.84, 1983.8, 279.8),
    ("4", "pehd_6082", 2000, 675, 220, 217.4, 3.57, 1997.1, 196.8),
    ("4", "pehd_6082", 2000, 675, 240, 249.6, 5.31, 1999.0, 227.7),
    ("4", "pehd_6082", 2000, 675, 260, 254.5, 5.05, 1987.6, 231.4),
    ("4", "pehd_6082", 2000, 750, 220, 216.3, 3.88, 2002.5, 219.1),
    ("4", "pehd_6082", 2000, 750, 240, 234.1, 5.40, 1983.2, 229.0),
    ("4", "pehd_6082", 2000, 750, 260, 251.3, 8.44, 2004.2, 249.4),
    ("5", "pa6gf30_6082", 2000, 225, 260, 263.0, 1.52, 1991.3, 423.5),
    ("5", "pa6gf30_6082", 2000, 225, 290, 292.6, 2.40, 2025.5, 211.7),
    ("5", "pa6gf30_6082", 2000, 240, 260, 263.6, 2.34, 2010.6, 391.9),
    ("5", "pa6gf30_6082", 2000, 240, 290, 291.8, 1.84, 2014.8, 218.5),
    ("5", "pa6gf30_6082", 2000, 400, 260, 261.2, 4.21, 2009.9, 254.3),
    ("5", "pa6gf30_6082", 2000, 400, 290, 289.6, 7.00, 1997.4, 220.1),
    ("5", "pa6gf30_6082", 2000, 560, 260, 255.5, 4.72, 2001.5, 234.4),
    ("5", "pa6gf30_6082", 2000, 560, 290, 286.9, 8.49, 2046.9, 274.1),
    ("5", "pa6gf30_6082", 2000, 600, 260, 253.5, 4.94, 1974.6, 248.2),
    ("5", "pa6gf30_6082", 2000, 600, 290, 284.1, 7.86, 1999.6, 297.1),
    ("6", "ppscf_2024", 2500, 300, 300, 306.8, 11.0, 2510.8, 296.9),
    ("6", "ppscf_2024", 2500, 300, 340, 346.1, 15.2, 2515.9, 246.7),
    ("6", "ppscf_2024", 2500, 450, 300, 302.7, 11.3, 2515.7, 221.1),
    ("6", "ppscf_2024", 2500, 450, 340, 336.5, 16.3, 2511.7, 128.6),
)
TABLES = ("4", "5", "6")


@dataclass(frozen=True)
class CampaignRow:
    """One weld of the campaign with the paper's measured values."""

    table: str
    material: str
    force_setpoint_n: float
    feed_rate_mm_min: float
    temperature_setpoint_c: float
    paper_tool_temperature_c: float
    paper_tool_temperature_std_c: float
    paper_axial_force_n: float
    paper_axial_force_std_n: float

    @property
    def n_start_rpm(self) -> float:
        """Start speed: 200 1/min at 150 mm/min, else 500 1/min (section 6.1)."""
        return 200.0 if self.feed_rate_mm_min <= 150.0 else 500.0

    @property
    def name(self) -> str:
        """Weld id of the row, e.g. ``T4-v450-T240``."""
        return f"T{self.table}-v{self.feed_rate_mm_min:g}-T{self.temperature_setpoint_c:g}"

    def job(self, *, seam_length_mm: float, seed: int, weld_id: str = "") -> WeldJobSpec:
        """The row's weld job (weld id: the row's name unless given)."""
        return WeldJobSpec(
            weld_id=weld_id or self.name,
            material=self.material,
            feed_rate_mm_min=self.feed_rate_mm_min,
            force_setpoint_n=self.force_setpoint_n,
            temperature_setpoint_c=self.temperature_setpoint_c,
            n_start_rpm=self.n_start_rpm,
            seam_length_mm=seam_length_mm,
            seed=seed,
        )


@dataclass(frozen=True)
class RowResult:
    """The KPIs of one row's weld with one profile (NaN where the weld gave none), the goals.

    ``tool_temperature_1s_std_c`` is σ of T_F averaged over whole 1 s intervals of the
    stationary window (the process's spread, the sensor noise averaged out);
    ``max_tool_temperature_c`` the highest T_F sample of the whole weld.
    """

    row: CampaignRow
    profile: str
    phase: str
    message: str
    tool_temperature_c: float
    tool_temperature_std_c: float
    tool_temperature_1s_std_c: float
    max_tool_temperature_c: float
    axial_force_n: float
    axial_force_std_n: float
    axial_force_revolution_std_n: float
    joining_temperature_c: float
    melt_layer_thickness_mm: float
    clamps: int
    wall_time_s: float
    bag: str

    goals: dict[str, bool]

    @property
    def runout_sigma_ratio(self) -> float:
        """σ_F / σ_runout (1 = the run-out alone; see :mod:`fpj_studies.checks`)."""
        return runout_sigma_ratio(self.axial_force_std_n, self.axial_force_revolution_std_n)


def campaign_rows(tables: Sequence[str] = ("4", "5", "6")) -> list[CampaignRow]:
    """The paper's rows of the given tables."""
    unknown = set(tables) - set(TABLES)
    if unknown:
        msg = f"unknown table(s) {sorted(unknown)}: the campaign has tables 4, 5 and 6"
        raise CampaignError(msg)
    return [CampaignRow(*r) for r in PAPER_ROWS if r[0] in tables]


def interval_mean_std(
    t_s: NDArray[np.float64], values: NDArray[np.float64], start_s: float, end_s: float
) -> float:
    """σ of the means of ``values`` over the whole 1 s intervals of ``[start_s, end_s]``.

    NaN samples are left out of their interval; NaN with fewer than two intervals.
    """
    count = int((end_s - start_s) // AVERAGE_INTERVAL_S)
    if count < 2:
        return math.nan
    means = []
    for k in range(count):
        lo = start_s + k * AVERAGE_INTERVAL_S
        use = (t_s >= lo) & (t_s < lo + AVERAGE_INTERVAL_S) & np.isfinite(values)
        if np.any(use):
            means.append(float(np.mean(values[use])))
    return float(np.std(means)) if len(means) >= 2 else math.nan


def temperature_spread(series: WeldSeries) -> tuple[float, float]:
    """(σ of T_F averaged over 1 s in the stationary window, max T_F of the weld), °C."""
    from fpj_recording.bag.analysis import stationary_window

    t_s, temp = series.tool_temperature_t_s, series.tool_temperature_c
    finite = temp[np.isfinite(temp)]
    highest = float(finite.max()) if finite.size else math.nan
    start, end = stationary_window(series)
    return interval_mean_std(t_s, temp, start, end), highest


def run_row(
    row: CampaignRow,
    output_dir: Path,
    seam_length_mm: float,
    seed: int,
    profile: str = "fpj",
    temperature_model: Path | None = None,
    *,
    domain_id: int | None = None,
) -> RowResult:
    """Run one row's weld with ``profile`` in this process (own graph), KPIs from the bag.

    ``domain_id`` is the ROS domain of the graph (``None``: ``ROS_DOMAIN_ID``);
    ``temperature_model`` the temperature MPC's model file (``None``: the profile's own).
    """
    from fpj_recording.bag.analysis import load_weld_series, weld_report
    from fpj_recording.bag.errors import BagError
    from fpj_recording.bag.reader import WeldBagReader
    from fpj_studies.graph import GraphOptions, InProcessGraph

    job = row.job(seam_length_mm=seam_length_mm, seed=seed)
    domain = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0"))
    mpc = {} if temperature_model is None else {"model_path": str(temperature_model)}
    options = GraphOptions(
        output_dir=output_dir, domain_id=domain, controller_profile=profile, temperature_mpc=mpc
    )
    with InProcessGraph(options) as graph:
        run = graph.run_weld(job)
    nan = math.nan
    names = ("t", "t_std", "t_1s", "t_max", "f", "f_std", "f_rev", "tj", "melt")
    kpis: dict[str, Any] = dict.fromkeys(names, nan)
    clamps = 0
    goals = dict.fromkeys(
        ("temperature", "force", "sigma_force", "clamps", "phases", "recorded"), False
    )
    try:
        assert run.bag_path is not None
        with WeldBagReader(run.bag_path) as reader:
            series = load_weld_series(reader)
            recorded = {summary.topic: summary.count for summary in reader.topics.values()}
        report = weld_report(series)
        t_1s, t_max = temperature_spread(series)
        kpis = {
            "t": report.tool_temperature_c.mean,
            "t_std": report.tool_temperature_c.std,
            "t_1s": t_1s,
            "t_max": t_max,
            "f": report.axial_force_n.mean,
            "f_std": report.axial_force_n.std,
            "f_rev": report.axial_force_revolution_average_n.std,
            "tj": report.joining_temperature_c.mean,
            "melt": report.melt_layer_thickness_mm.mean,
        }
        clamps = int(clamped_commands(report))
        goals = {name: check.ok for name, check in kpi_checks(report).items()}
        # every message the machine published for the weld is in its bag (else the KPIs
        # would come from part of the weld)
        goals["recorded"] = recording_check(run.published, recorded).ok
    except BagError:
        pass  # an aborted weld may have no stationary window: the row shows NaN
    return RowResult(
        row=row,
        profile=profile,
        phase=run.phase,
        message=run.message,
        tool_temperature_c=kpis["t"],
        tool_temperature_std_c=kpis["t_std"],
        tool_temperature_1s_std_c=kpis["t_1s"],
        max_tool_temperature_c=kpis["t_max"],
        axial_force_n=kpis["f"],
        axial_force_std_n=kpis["f_std"],
        axial_force_revolution_std_n=kpis["f_rev"],
        joining_temperature_c=kpis["tj"],
        melt_layer_thickness_mm=kpis["melt"],
        clamps=clamps,
        wall_time_s=run.wall_time_s,
        bag=str(run.bag_path),
        goals=goals,
    )


def run_campaign(
    rows: Sequence[CampaignRow],
    output_dir: Path,
    *,
    workers: int = 2,
    seam_length_mm: float = 200.0,
    seed: int = 0,
    profiles: Sequence[str] = CAMPAIGN_PROFILES,
    engine: EngineOptions | None = None,
    temperature_models: Mapping[str, Path] | None = None,
) -> list[RowResult]:
    """Run every row with every profile on the weld engine.

    ``workers`` local workers unless ``engine`` says otherwise. Every weld of a row has the
    same seed whatever its profile. The bags of profile ``p`` go to ``output_dir/bags/p``.
    Results come row by row, in the order of ``profiles``. ``temperature_models`` gives a
    profile's temperature MPC another model file (checked by :func:`check_temperature_models`
    before the first weld), for example one that ``fpj-sysid`` identified on a machine.
    """
    unknown = [p for p in profiles if p not in CONTROLLER_PROFILES]
    if unknown or not profiles:
        msg = f"unknown profiles {unknown}: use {' and/or '.join(CONTROLLER_PROFILES)}"
        raise CampaignError(msg)
    models = check_temperature_models(temperature_models or {}, profiles)
    options = engine or EngineOptions(workers=workers)
    tasks = [
        (
            f"{row.name}/{profile}",
            (
                row,
                output_dir / "bags" / profile,
                seam_length_mm,
                seed,
                profile,
                models.get(profile),
            ),
        )
        for row in rows
        for profile in profiles
    ]
    with WeldEngine(options) as weld_engine:
        results, _run = weld_engine.map_ordered(run_row, tasks)
    return results


def check_temperature_models(
    models: Mapping[str, Path], profiles: Sequence[str]
) -> dict[str, Path]:
    """Each profile's model file, resolved, after the checks its temperature MPC makes.

    Raises:
        CampaignError: a profile that does not run, a file that is not a temperature model,
            or a model the profile refuses (the paper profile takes eq. (7) only).
    """
    from fpj_studies.graph import checked_temperature_model

    checked = {}
    for profile, path in models.items():
        if profile not in profiles:
            msg = f"a temperature model for profile {profile!r}, which does not run ({profiles})"
            raise CampaignError(msg)
        try:
            checked[profile] = checked_temperature_model(profile, path)
        except GraphError as exc:
            raise CampaignError(str(exc)) from None
    return checked


def _f(fmt: str) -> Any:
    """A formatter of a float that writes NaN as ``nan``."""
    return lambda value: fmt.format(value) if math.isfinite(value) else "nan"


#: the CSV columns, one line per (table, material, feed rate, T_set, profile)
CSV_COLUMNS: tuple[tuple[str, Any], ...] = (
    ("table", lambda r: r.row.table),
    ("material", lambda r: r.row.material),
    ("feed_rate_mm_min", lambda r: f"{r.row.feed_rate_mm_min:g}"),
    ("temperature_setpoint_c", lambda r: f"{r.row.temperature_setpoint_c:g}"),
    ("force_setpoint_n", lambda r: f"{r.row.force_setpoint_n:g}"),
    ("profile", lambda r: r.profile),
    ("mean_tf_c", lambda r: _f("{:.2f}")(r.tool_temperature_c)),
    ("sigma_tf_c", lambda r: _f("{:.3f}")(r.tool_temperature_std_c)),
    ("sigma_tf_1s_c", lambda r: _f("{:.3f}")(r.tool_temperature_1s_std_c)),
    ("max_tf_c", lambda r: _f("{:.2f}")(r.max_tool_temperature_c)),
    ("mean_fa_n", lambda r: _f("{:.1f}")(r.axial_force_n)),
    ("sigma_fa_n", lambda r: _f("{:.1f}")(r.axial_force_std_n)),
    ("sigma_fa_revolution_n", lambda r: _f("{:.2f}")(r.axial_force_revolution_std_n)),
    ("paper_mean_tf_c", lambda r: f"{r.row.paper_tool_temperature_c:.1f}"),
    ("paper_sigma_tf_c", lambda r: f"{r.row.paper_tool_temperature_std_c:.2f}"),
    ("paper_mean_fa_n", lambda r: f"{r.row.paper_axial_force_n:.1f}"),
    ("paper_sigma_fa_n", lambda r: f"{r.row.paper_axial_force_std_n:.1f}"),
    ("joining_temperature_c", lambda r: _f("{:.1f}")(r.joining_temperature_c)),
    ("melt_layer_mm", lambda r: _f("{:.3f}")(r.melt_layer_thickness_mm)),
    ("clamps", lambda r: str(r.clamps)),
    ("phase", lambda r: r.phase),
    ("goals", lambda r: "met" if all(r.goals.values()) else _missed(r)),
    ("bag", lambda r: r.bag),
    ("wall_time_s", lambda r: f"{r.wall_time_s:.2f}"),
)


def _missed(result: RowResult) -> str:
    return "missed: " + ", ".join(k for k, ok in result.goals.items() if not ok)


def by_row(results: Sequence[RowResult]) -> list[dict[str, RowResult]]:
    """The results grouped per row (in row order): ``{profile: result}``."""
    groups: dict[str, dict[str, RowResult]] = {}
    for r in results:
        groups.setdefault(r.row.name, {})[r.profile] = r
    return list(groups.values())


def _error_k(r: RowResult) -> float:
    return abs(r.tool_temperature_c - r.row.temperature_setpoint_c)


def _within_factor(value: float, reference: float, factor: float) -> bool:
    return math.isfinite(value) and reference / factor <= value <= reference * factor


def sigma_tf_factor(table: str) -> float:
    """The acceptance factor of a row's σ_TF against the paper's: 1.5 on Table 4, else 2."""
    return 1.5 if table == "4" else 2.0


def sigma_tf_within(sim_c: float, paper_c: float, table: str) -> bool:
    """Whether a simulated σ_TF is within its table's acceptance factor of the paper's."""
    return _within_factor(sim_c, paper_c, sigma_tf_factor(table))


@dataclass(frozen=True)
class Comparison:
    """The campaign's acceptance counts (issue 16), ``(met, of)`` each.

    Attributes:
        paper_sigma_tf_table4: paper profile σ_TF within a factor 1.5 of the paper's, Table 4.
        paper_sigma_tf_tables56: paper profile σ_TF within a factor 2 of the paper's, 5–6.
        paper_sigma_fa: paper profile σ_Fa within ±25 % of the paper's, every row.
        fpj_better: our profile better than the paper profile in |T̄_F − T_set| and in σ_TF.
        fpj_temperature: our |T̄_F − T_set| within 2 K (Table 4) / 3 K (Tables 5–6).
        fpj_done: our welds DONE with no clamp.
    """

    paper_sigma_tf_table4: tuple[int, int]
    paper_sigma_tf_tables56: tuple[int, int]
    paper_sigma_fa: tuple[int, int]
    fpj_better: tuple[int, int]
    fpj_temperature: tuple[int, int]
    fpj_done: tuple[int, int]


def compare(results: Sequence[RowResult]) -> Comparison:
    """Count the acceptance criteria over the rows that ran with the profiles they need."""
    from fpj_studies.checks import temperature_goal_k

    groups = by_row(results)
    papers = [g["paper"] for g in groups if "paper" in g]
    ours = [g["fpj"] for g in groups if "fpj" in g]
    both = [(g["paper"], g["fpj"]) for g in groups if "paper" in g and "fpj" in g]

    def count(items: Sequence[Any], test: Any) -> tuple[int, int]:
        return sum(bool(test(i)) for i in items), len(items)

    def sigma_tf(r: RowResult) -> bool:
        return sigma_tf_within(
            r.tool_temperature_std_c, r.row.paper_tool_temperature_std_c, r.row.table
        )

    return Comparison(
        paper_sigma_tf_table4=count([r for r in papers if r.row.table == "4"], sigma_tf),
        paper_sigma_tf_tables56=count([r for r in papers if r.row.table != "4"], sigma_tf),
        paper_sigma_fa=count(
            papers,
            lambda r: abs(r.axial_force_std_n / r.row.paper_axial_force_std_n - 1.0) <= 0.25,
        ),
        fpj_better=count(
            both,
            lambda pf: (
                _error_k(pf[1]) < _error_k(pf[0])
                and pf[1].tool_temperature_std_c < pf[0].tool_temperature_std_c
            ),
        ),
        fpj_temperature=count(ours, lambda r: _error_k(r) <= temperature_goal_k(r.row.material)),
        fpj_done=count(ours, lambda r: r.phase == "DONE" and r.clamps == 0),
    )


def _cell(group: dict[str, RowResult], profile: str, value: Any, fmt: str) -> str:
    r = group.get(profile)
    if r is None:
        return "–"
    v = value(r)
    return fmt.format(v) if isinstance(v, str) or math.isfinite(v) else "nan"


def markdown_lines(results: Sequence[RowResult]) -> list[str]:
    """The side-by-side table: per row the paper's values, the paper profile, ours."""
    header = (
        "| table | material | v mm/min | T_set °C | T̄_F paper | T̄_F paper profile | T̄_F fpj "
        "| σ_TF paper | σ_TF paper profile | σ_TF fpj | σ_TF,1s paper profile | σ_TF,1s fpj "
        "| max T_F paper profile | max T_F fpj | F̄_a paper | F̄_a paper profile | F̄_a fpj "
        "| σ_Fa paper | σ_Fa paper profile | σ_Fa fpj | phase paper profile / fpj | goals fpj |"
    )
    lines = [header, "|" + "---|" * header.count(" | ") + "---|"]
    for g in by_row(results):
        row = next(iter(g.values())).row
        fpj = g.get("fpj")
        cells = [
            row.table,
            row.material,
            f"{row.feed_rate_mm_min:g}",
            f"{row.temperature_setpoint_c:g}",
            f"{row.paper_tool_temperature_c:.1f}",
            _cell(g, "paper", lambda r: r.tool_temperature_c, "{:.1f}"),
            _cell(g, "fpj", lambda r: r.tool_temperature_c, "{:.1f}"),
            f"{row.paper_tool_temperature_std_c:.2f}",
            _cell(g, "paper", lambda r: r.tool_temperature_std_c, "{:.2f}"),
            _cell(g, "fpj", lambda r: r.tool_temperature_std_c, "{:.2f}"),
            _cell(g, "paper", lambda r: r.tool_temperature_1s_std_c, "{:.2f}"),
            _cell(g, "fpj", lambda r: r.tool_temperature_1s_std_c, "{:.2f}"),
            _cell(g, "paper", lambda r: r.max_tool_temperature_c, "{:.1f}"),
            _cell(g, "fpj", lambda r: r.max_tool_temperature_c, "{:.1f}"),
            f"{row.paper_axial_force_n:.1f}",
            _cell(g, "paper", lambda r: r.axial_force_n, "{:.1f}"),
            _cell(g, "fpj", lambda r: r.axial_force_n, "{:.1f}"),
            f"{row.paper_axial_force_std_n:.1f}",
            _cell(g, "paper", lambda r: r.axial_force_std_n, "{:.1f}"),
            _cell(g, "fpj", lambda r: r.axial_force_std_n, "{:.1f}"),
            " / ".join(_cell(g, p, lambda r: r.phase, "{}") for p in CAMPAIGN_PROFILES),
            "–" if fpj is None else ("met" if all(fpj.goals.values()) else _missed(fpj)),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def summary_lines(results: Sequence[RowResult]) -> list[str]:
    """The acceptance counts of :func:`compare` as Markdown bullets."""
    c = compare(results)

    def n(pair: tuple[int, int]) -> str:
        return f"{pair[0]} of {pair[1]}"

    return [
        f"- paper profile σ_TF within a factor 1.5 of the paper's, Table 4: "
        f"{n(c.paper_sigma_tf_table4)} rows (goal ≥ 14 of 18)",
        f"- paper profile σ_TF within a factor 2 of the paper's, Tables 5–6: "
        f"{n(c.paper_sigma_tf_tables56)} rows (goal: all)",
        f"- paper profile σ_Fa within ±25 % of the paper's: {n(c.paper_sigma_fa)} rows "
        "(goal ≥ 24 of 32)",
        f"- fpj better than the paper profile in |T̄_F − T_set| and σ_TF: {n(c.fpj_better)} "
        "rows (goal ≥ 26 of 32)",
        f"- fpj |T̄_F − T_set| ≤ 2 K (Table 4) / ≤ 3 K (Tables 5–6): {n(c.fpj_temperature)} "
        "rows (goal: all)",
        f"- fpj welds DONE without a clamped command: {n(c.fpj_done)} (goal: all)",
    ]


#: under the side-by-side table's header: the counts are of one weld per row and profile
SEED_NOTE = (
    "One weld per row and profile: a row's σ_TF varies with its seed (`--seed`), and so do the "
    "counts below; `--monte-carlo N --uncertainty seeds_only` welds every row with N seeds on "
    'the same plant (docs/robustness.md, docs/sim.md "The seed").'
)


def write_tables(
    results: Sequence[RowResult],
    output_dir: Path,
    *,
    temperature_models: Mapping[str, Path] | None = None,
) -> tuple[Path, Path]:
    """Write ``campaign.md`` (side by side) and ``campaign.csv`` (one line per weld).

    ``temperature_models``: the model files the campaign gave a profile (named in the
    markdown; the CSV's rows are the same either way).
    """
    models = temperature_models or {}
    if models:
        given = ", ".join(f"`{p}` from `{path}`" for p, path in sorted(models.items()))
        model_text = (
            f"The temperature MPC's model: {given}; otherwise each profile's own PE-HD / "
            "6082 model, on every row."
        )
    else:
        model_text = "The controllers use the PE-HD / 6082 model on every row."
    output_dir.mkdir(parents=True, exist_ok=True)
    md = output_dir / "campaign.md"
    ours = [r for r in results if r.profile == "fpj"]
    met = sum(all(r.goals.values()) for r in ours)
    text = [
        "# fpj campaign: the paper's Tables 4–6 on the simulated machine",
        "",
        "Per row: the paper's measured values, the paper's controller (profile `paper`) and ours "
        "(profile `fpj`) on the same plant with the same seed. Stationary window: seam 60 mm to "
        "end − 10 mm; a row misses when a T_F sample exceeds the material's T_F limit; "
        "σ_TF,1s is σ of T_F averaged over 1 s; max T_F over the whole weld. " + model_text,
        "",
        SEED_NOTE,
        "",
        f"{met} of {len(ours)} fpj welds meet every goal (|T̄_F − T_set| ≤ 2 K on Table 4 and "
        f"≤ 3 K on Tables 5–6, |F̄_a − F_set| ≤ {FORCE_GOAL_N:g} N, σ_F ≤ "
        f"{RUNOUT_SIGMA_FACTOR:g}·σ_runout, no clamp, weld DONE, every message the machine "
        "published in the bag).",
        "",
        *summary_lines(results),
        "",
        *markdown_lines(results),
        "",
    ]
    md.write_text("\n".join(text), encoding="utf-8")
    csv_path = output_dir / "campaign.csv"
    with csv_path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([name for name, _ in CSV_COLUMNS])
        for r in results:
            writer.writerow([fmt(r) for _, fmt in CSV_COLUMNS])
    return md, csv_path


def _profile_model(text: str) -> tuple[str, Path]:
    """``PROFILE=FILE`` of ``--temperature-model``."""
    profile, sep, path = text.partition("=")
    if not sep or not path or profile not in CONTROLLER_PROFILES:
        msg = f"expected PROFILE=FILE with PROFILE one of {', '.join(CONTROLLER_PROFILES)}"
        raise argparse.ArgumentTypeError(msg)
    return profile, Path(path)


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-campaign``."""
    parser = argparse.ArgumentParser(prog="fpj-campaign", description=__doc__.splitlines()[0])
    parser.add_argument("--tables", default="4,5,6", help="comma-separated tables (4,5,6)")
    parser.add_argument(
        "--profiles",
        default=",".join(CAMPAIGN_PROFILES),
        help="comma-separated controller profiles, each row runs with each (paper,fpj)",
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    parser.add_argument("--seam-length", type=float, default=200.0, help="seam length, mm")
    parser.add_argument(
        "--temperature-model",
        action="append",
        default=[],
        type=_profile_model,
        metavar="PROFILE=FILE",
        help="the temperature MPC model file of a profile instead of its own, e.g. "
        "paper=runs/sysid/model.yaml (an eq. (7) that fpj-sysid identified); repeatable",
    )
    parser.add_argument(
        "--seed",
        type=seed_int,
        default=0,
        help="seed of every weld (--monte-carlo: of the study), 0 .. 2^32 - 1",
    )
    parser.add_argument(
        "--output", type=Path, default=None, help="default runs/campaign-<UTC> (study-<UTC>)"
    )
    engine = parser.add_argument_group("weld engine (Dask distributed)")
    engine.add_argument(
        "--scheduler", metavar="ADDRESS", help="existing Dask scheduler (default: local cluster)"
    )
    engine.add_argument(
        "--domains",
        metavar="LOW-HIGH",
        help="ROS domains of the workers (default: ROS_DOMAIN_ID+1 .. +9)",
    )
    study = parser.add_argument_group("Monte Carlo robustness study (docs/robustness.md)")
    study.add_argument(
        "--monte-carlo", type=int, metavar="N", help="N plant draws per row and profile"
    )
    study.add_argument(
        "--uncertainty",
        metavar="FILE|NAME",
        help="uncertainty model YAML or an installed one's name (default: uncertainty)",
    )
    study.add_argument("--grid", type=Path, help="YAML grid of operating points (not --tables)")
    study.add_argument("--no-bags", action="store_true", help="drop each bag after its KPIs")
    study.add_argument("--resume", action="store_true", help="run only the missing welds")
    study.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _engine_options(args: argparse.Namespace) -> EngineOptions:
    from fpj_studies.engine import default_domains, parse_domains

    domains = parse_domains(args.domains) if args.domains else default_domains()
    return EngineOptions(workers=args.workers, scheduler=args.scheduler, domains=domains)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the campaign; exit 0 when every fpj weld meets its goals, 1 otherwise, 2 on errors."""
    args = build_parser().parse_args(argv)
    try:
        engine = _engine_options(args)
    except StudiesError as exc:
        print(f"fpj-campaign: error: {exc}", file=sys.stderr)
        return 2
    if args.monte_carlo is not None:
        from fpj_studies.montecarlo import main_study

        if args.temperature_model:
            print(
                "fpj-campaign: error: --temperature-model is not a study option", file=sys.stderr
            )
            return 2

        return main_study(args, engine)
    output = args.output or Path("runs") / time.strftime("campaign-%Y%m%dT%H%M%SZ", time.gmtime())
    try:
        rows = campaign_rows([t.strip() for t in args.tables.split(",") if t.strip()])
        if problem := output_dir_problem(output):
            raise CampaignError(problem)  # before the first weld
        profiles = [p.strip() for p in args.profiles.split(",") if p.strip()]
        models = dict(args.temperature_model)
        if len(models) < len(args.temperature_model):
            raise CampaignError("--temperature-model gives one profile twice")
        t0 = time.monotonic()
        results = run_campaign(
            rows,
            output,
            seam_length_mm=args.seam_length,
            seed=args.seed,
            profiles=profiles,
            engine=engine,
            temperature_models=models,
        )
    except StudiesError as exc:
        print(f"fpj-campaign: error: {exc}", file=sys.stderr)
        return 2
    md, csv_path = write_tables(results, output, temperature_models=models)
    print(md.read_text(encoding="utf-8"))
    print(f"fpj-campaign: {len(results)} welds in {time.monotonic() - t0:.0f} s wall")
    print(f"fpj-campaign: tables {md} and {csv_path}")
    ours = [r for r in results if r.profile == "fpj"] or results
    return 0 if all(all(r.goals.values()) for r in ours) else 1


if __name__ == "__main__":
    sys.exit(main())
