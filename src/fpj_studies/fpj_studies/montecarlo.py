"""The Monte Carlo robustness study: a grid × N plant draws × controller profiles on the engine.

For every operating point of the grid (Tables 4–6 by default, or a YAML grid), N draws of the
plant from the uncertainty model (:mod:`fpj_studies.uncertainty`) and every chosen
controller profile, one weld each, as tasks of the weld engine
(:mod:`fpj_studies.engine`). Draw ``k`` has the seed ``draw_seed(study_seed, k)`` on
every row and profile (common random numbers: the profiles meet the same plants, so their
comparison is paired). The seed sets the plant draw and the machine's noise, so a weld's result
depends on its seed and operating point only, never on the worker or domain that ran it.

Outputs in the study folder:

- ``welds.csv``: one line per weld (operating point, profile, draw, seed, every sampled
  parameter, KPIs, goals), appended as welds finish and sorted when the study completes;
- ``summary.md``: per row and profile the distribution (median, p95, worst) of the KPIs, the
  clamps, watchdog holds and aborts, and the fraction of welds meeting the campaign's goals;
- ``distributions.png`` and ``worst-<profile>.png`` (Fig. 7 style plot of the worst weld);
- ``study.json``: the study's settings (``--resume`` checks them) and the retried welds.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fpj_control.core.profiles import CONTROLLER_PROFILES
from fpj_studies.campaign import CampaignRow, campaign_rows, sigma_tf_within
from fpj_studies.engine import EngineOptions, EngineRun, WeldEngine
from fpj_studies.errors import StudiesError, StudyError
from fpj_studies.uncertainty import UncertaintyModel, load_model

#: controller profiles the controllers know (fpj_control.core.profiles)
PROFILES: tuple[str, ...] = tuple(CONTROLLER_PROFILES)
#: |T_F - T_set| band of the settling distance, K
SETTLING_BAND_K = 5.0
#: KPI columns of welds.csv (bigger is worse for each of them)
KPIS = (
    "t_err_k",
    "t_std_k",
    "f_err_n",
    "f_std_n",
    "settling_mm",
    "max_tf_c",
)
COUNTS = ("clamps", "watchdog_holds", "watchdog_aborts", "lockstep_timeouts")
#: longest wall wait of the machine for a controller per tick: a weld that ever waits this
#: long is no longer lock-step (its numbers would depend on the load); it is counted
LOCKSTEP_TIMEOUT_S = 10.0
BASE_COLUMNS = (
    "key",
    "row",
    "table",
    "material",
    "feed_rate_mm_min",
    "temperature_setpoint_c",
    "force_setpoint_n",
    "profile",
    "draw",
    "seed",
)
RESULT_COLUMNS = (
    *KPIS,
    "sigma_ratio",
    *COUNTS,
    "phase",
    "goals_met",
    "missed",
    "message",
    "wall_time_s",
    "bag",
)


def draw_seed(study_seed: int, draw: int) -> int:
    """The seed of draw ``draw`` of a study (the same on every row and profile; uint32)."""
    return int(np.random.SeedSequence([study_seed, draw]).generate_state(1)[0])


def row_label(row: CampaignRow) -> str:
    """Name of an operating point: ``T4-v450-T240`` (paper rows), ``pehd_6082-v450-T240``."""
    if row.table == "user":
        return f"{row.material}-v{row.feed_rate_mm_min:g}-T{row.temperature_setpoint_c:g}"
    return row.name


def profile_parameters(profile: str) -> dict[str, Any]:
    """Extra parameters of both MPC nodes for a profile (the profile itself: GraphOptions)."""
    if profile not in PROFILES:
        msg = f"unknown controller profile {profile!r} (known: {', '.join(PROFILES)})"
        raise StudyError(msg)
    return {}


@dataclass(frozen=True)
class WeldSpec:
    """One weld of a study (everything the task needs, picklable).

    Attributes:
        row: the operating point.
        profile: the controller profile.
        draw: index of the plant draw.
        seed: seed of the draw and of the machine's noise.
        seam_length_mm: seam length, mm.
        model: the uncertainty model.
        bag_dir: folder of this weld's bag (``None``: no bag; the KPIs come from the
            weld's messages kept in memory).
    """

    row: CampaignRow
    profile: str
    draw: int
    seed: int
    seam_length_mm: float
    model: UncertaintyModel
    bag_dir: Path | None

    @property
    def key(self) -> str:
        """Unique key of the weld in its study, e.g. ``T4-v450-T240/fpj/d003``."""
        return f"{row_label(self.row)}/{self.profile}/d{self.draw:03d}"

    @property
    def weld_id(self) -> str:
        """Weld id (and bag folder prefix), e.g. ``T4-v450-T240-fpj-d003``."""
        return self.key.replace("/", "-")


def settling_distance_mm(series: Any, setpoint_c: float, run_out_mm: float = 10.0) -> float:
    """Seam travelled until T_F stays within ±5 K of T_set to the end of the window, mm.

    NaN when T_F never settles (or the weld has no feed).
    """
    t, temp = series.tool_temperature_t_s, series.tool_temperature_c
    if t.size == 0 or series.axis_t_s.size == 0:
        return math.nan
    seam = np.interp(t, series.axis_t_s, series.seam_position_mm)
    feeding = (seam > 0.0) & (seam <= series.seam_length_mm - run_out_mm)
    if not feeding.any():
        return math.nan
    seam, temp = seam[feeding], temp[feeding]
    outside = ~(np.abs(temp - setpoint_c) <= SETTLING_BAND_K)  # NaN samples count as outside
    if not outside.any():
        return float(seam[0])
    last = int(np.flatnonzero(outside)[-1])
    return float(seam[last + 1]) if last + 1 < seam.size else math.nan


def run_weld(spec: WeldSpec, *, domain_id: int | None = None) -> dict[str, Any]:
    """Run one weld of a study in this process (own graph, ``domain_id``): its CSV line."""
    from fpj_recording.bag.analysis import load_weld_series, weld_report
    from fpj_recording.bag.errors import BagError
    from fpj_recording.bag.reader import WeldBagReader
    from fpj_sim.core.materials import get_preset
    from fpj_studies.checks import kpi_checks, runout_sigma_ratio
    from fpj_studies.errors import GraphError
    from fpj_studies.graph import GraphOptions, InProcessGraph

    row = spec.row
    draws = spec.model.sample(spec.seed)
    out: dict[str, Any] = {
        "key": spec.key,
        "row": row_label(row),
        "table": row.table,
        "material": row.material,
        "feed_rate_mm_min": row.feed_rate_mm_min,
        "temperature_setpoint_c": row.temperature_setpoint_c,
        "force_setpoint_n": row.force_setpoint_n,
        "profile": spec.profile,
        "draw": spec.draw,
        "seed": spec.seed,
        **{f"p_{name}": value for name, value in draws.items()},
        **dict.fromkeys(KPIS, math.nan),
        "sigma_ratio": math.nan,
        **dict.fromkeys(COUNTS, 0),
        "phase": "ERROR",
        "goals_met": False,
        "missed": "",
        "message": "",
        "wall_time_s": math.nan,
        "bag": "",
    }
    if spec.bag_dir is not None:
        shutil.rmtree(spec.bag_dir, ignore_errors=True)  # what a killed earlier attempt left
        spec.bag_dir.mkdir(parents=True)
    job = row.job(seam_length_mm=spec.seam_length_mm, seed=spec.seed, weld_id=spec.weld_id)
    controllers = profile_parameters(spec.profile)
    options = GraphOptions(
        output_dir=spec.bag_dir,
        record_bags=spec.bag_dir is not None,
        domain_id=domain_id,
        machine={"lockstep_timeout_s": LOCKSTEP_TIMEOUT_S},
        force_mpc=controllers,
        temperature_mpc=controllers,
        controller_profile=spec.profile,
    )
    try:
        with InProcessGraph(options) as graph:
            sim = graph.machine.machine
            machine, preset = spec.model.apply(
                draws, sim.config, get_preset(row.material), seed=spec.seed
            )
            sim.set_config(machine)
            sim.set_material_presets({row.material: preset})
            run = graph.run_weld(job)
            out["lockstep_timeouts"] = graph.machine.gate.timeouts
        out.update(phase=run.phase, message=run.message, wall_time_s=run.wall_time_s)
        if run.log is not None:  # --no-bags: the machine's messages, kept in memory
            series = load_weld_series(run.log)
        else:
            assert run.bag_path is not None
            with WeldBagReader(run.bag_path) as reader:
                series = load_weld_series(reader)
        counters = series.counters
        out.update(
            watchdog_holds=int(counters.get("watchdog_holds", 0)),
            watchdog_aborts=int(counters.get("watchdog_aborts", 0)),
            clamps=int(
                counters.get("spindle_commands_clamped", 0)
                + counters.get("plunge_commands_clamped", 0)
            ),
            settling_mm=settling_distance_mm(series, row.temperature_setpoint_c),
            max_tf_c=float(np.nanmax(series.tool_temperature_c))
            if series.tool_temperature_c.size
            else math.nan,
        )
        if spec.bag_dir is not None:
            out["bag"] = str(run.bag_path)
        report = weld_report(series)
        goals = {name: check.ok for name, check in kpi_checks(report).items()}
        out.update(
            t_err_k=abs(report.tool_temperature_c.mean - row.temperature_setpoint_c),
            t_std_k=report.tool_temperature_c.std,
            f_err_n=abs(report.axial_force_n.mean - row.force_setpoint_n),
            f_std_n=report.axial_force_n.std,
            sigma_ratio=runout_sigma_ratio(
                report.axial_force_n.std, report.axial_force_revolution_average_n.std
            ),
            goals_met=all(goals.values()),
            missed=" ".join(k for k, ok in goals.items() if not ok),
        )
    except BagError as exc:  # e.g. an aborted weld without a stationary window
        out.update(missed="window", message=f"{out['message']} ({exc})".strip())
    except (GraphError, StudyError) as exc:
        out.update(phase="ERROR", missed="error", message=str(exc))
    return out


# ----------------------------------------------------------------------------- the study


@dataclass(frozen=True)
class StudySettings:
    """What defines a study (stored in ``study.json``; ``--resume`` needs the same)."""

    rows: tuple[CampaignRow, ...]
    draws: int
    profiles: tuple[str, ...]
    seed: int
    seam_length_mm: float
    model_path: str
    model_digest: str
    bags: bool

    def as_json(self) -> dict[str, Any]:
        """The settings as plain JSON data."""
        data = asdict(self)
        data["rows"] = [row_label(row) for row in self.rows]
        return data


@dataclass
class StudyResult:
    """A finished (or interrupted) study."""

    output: Path
    welds: list[dict[str, Any]]
    planned: int
    retried: list[str] = field(default_factory=list)
    run: EngineRun | None = None
    wall_time_s: float = 0.0
    summary: Path | None = None
    plots: list[Path] = field(default_factory=list)


def plan(settings: StudySettings, model: UncertaintyModel, output: Path) -> list[WeldSpec]:
    """Every weld of the study in its order (row, profile, draw)."""
    return [
        WeldSpec(
            row=row,
            profile=profile,
            draw=draw,
            seed=draw_seed(settings.seed, draw),
            seam_length_mm=settings.seam_length_mm,
            model=model,
            bag_dir=(output / "bags" / f"{row_label(row)}-{profile}-d{draw:03d}")
            if settings.bags
            else None,
        )
        for row in settings.rows
        for profile in settings.profiles
        for draw in range(settings.draws)
    ]


def _columns(model: UncertaintyModel) -> list[str]:
    return [*BASE_COLUMNS, *(f"p_{n}" for n in model.names), *RESULT_COLUMNS]


def _read_done(path: Path, columns: list[str], planned: dict[str, WeldSpec]) -> list[dict]:
    """Complete lines of an earlier run's ``welds.csv`` (one per planned key, right seed)."""
    if not path.is_file():
        return []
    done: dict[str, dict[str, Any]] = {}
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != columns:
            msg = f"{path} has other columns than this study (another uncertainty model?)"
            raise StudyError(msg)
        for line in reader:
            spec = planned.get(line.get("key", ""))
            if None in line or any(v is None for v in line.values()) or spec is None:
                continue  # a line cut by a crash, or a weld of no plan
            if int(line["seed"]) == spec.seed:
                done[spec.key] = line
    return list(done.values())


def _write_csv(path: Path, columns: list[str], lines: Sequence[dict[str, Any]]) -> None:
    """Write ``lines`` to ``path`` atomically (temp file, then rename)."""
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(lines)
    os.replace(tmp, path)


class _Progress:
    """A progress bar: welds done / total, welds per minute, ETA (tqdm, on stderr)."""

    def __init__(self, total: int, done: int, *, enabled: bool) -> None:
        from tqdm import tqdm

        self.t0 = time.monotonic()
        self.start_done = done
        self.bar = tqdm(
            total=total,
            initial=done,
            unit="weld",
            disable=not enabled,
            file=sys.stderr,
            dynamic_ncols=True,
            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} welds [{elapsed}<{remaining}{postfix}]",
        )

    def update(self, missed: int) -> None:
        minutes = (time.monotonic() - self.t0) / 60.0
        rate = (self.bar.n + 1 - self.start_done) / minutes if minutes > 0 else 0.0
        self.bar.set_postfix_str(f"{rate:.1f} welds/min, {missed} missed", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def run_study(
    settings: StudySettings,
    model: UncertaintyModel,
    output: Path,
    *,
    engine: EngineOptions | None = None,
    resume: bool = False,
    progress: bool = True,
    on_weld: Callable[[WeldEngine, str], None] | None = None,
) -> StudyResult:
    """Run (or resume) a study; write its CSV, summary and plots.

    ``on_weld(engine, key)`` is called after each weld is written (tests use it to kill a
    worker mid-study).

    Raises:
        StudyError: the output folder holds another study, or exists without ``resume``.
        EngineError: the cluster failed.
        KeyboardInterrupt: Ctrl-C; every weld finished so far is in ``welds.csv``.
    """
    output.mkdir(parents=True, exist_ok=True)
    meta_path, csv_path = output / "study.json", output / "welds.csv"
    meta = {"settings": json.loads(json.dumps(settings.as_json())), "retried": []}
    if meta_path.exists():
        old = json.loads(meta_path.read_text(encoding="utf-8"))
        if not resume:
            msg = f"{output} already holds a study: use --resume or another --output"
            raise StudyError(msg)
        if old.get("settings") != meta["settings"]:
            msg = f"{output} holds a study with other settings; --resume needs the same ones"
            raise StudyError(msg)
        meta = old
    (output / "uncertainty.yaml").write_text(
        Path(settings.model_path).read_text(encoding="utf-8"), encoding="utf-8"
    )
    specs = plan(settings, model, output)
    planned = {spec.key: spec for spec in specs}
    columns = _columns(model)
    done = _read_done(csv_path, columns, planned) if resume else []
    _write_csv(csv_path, columns, done)
    meta_path.write_text(json.dumps(meta, indent=1), encoding="utf-8")
    missing = [s for s in specs if s.key not in {line["key"] for line in done}]
    result = StudyResult(output=output, welds=list(done), planned=len(specs))
    t0 = time.monotonic()
    bar = _Progress(len(specs), len(done), enabled=progress)
    missed = [sum(str(line["goals_met"]) != "True" for line in done)]
    with csv_path.open("a", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns)

        def on_result(key: str, line: dict[str, Any], _task_s: float) -> None:
            writer.writerow(line)
            f.flush()
            os.fsync(f.fileno())
            result.welds.append(line)
            missed[0] += not line["goals_met"]
            bar.update(missed[0])
            if on_weld is not None:
                on_weld(weld_engine, key)

        try:
            with WeldEngine(engine) as weld_engine:
                try:
                    result.run = weld_engine.run(
                        run_weld, [(s.key, (s,)) for s in missing], on_result
                    )
                finally:
                    retried = weld_engine.last_retried
                    meta["retried"] = sorted(set(meta["retried"]) | set(retried))
                    meta["wall_time_s"] = meta.get("wall_time_s", 0.0) + time.monotonic() - t0
                    meta_path.write_text(json.dumps(meta, indent=1), encoding="utf-8")
                result.retried = meta["retried"]
                result.wall_time_s = meta["wall_time_s"]  # over every session of the study
                lines = _sorted(result.welds, specs)
                _write_csv(csv_path, columns, lines)
                result.welds = [_typed(line) for line in lines]
                result.summary = write_summary(result, settings, model)
                result.plots = write_plots(result, settings, weld_engine)
        finally:
            bar.close()
    return result


def _sorted(lines: Sequence[dict[str, Any]], specs: Sequence[WeldSpec]) -> list[dict[str, Any]]:
    order = {spec.key: i for i, spec in enumerate(specs)}
    return sorted(lines, key=lambda line: order[line["key"]])


def _typed(line: dict[str, Any]) -> dict[str, Any]:
    """A CSV line (strings after a resume) with numbers and booleans as such."""
    out: dict[str, Any] = {}
    for key, value in line.items():
        if isinstance(value, str) and key not in ("key", "row", "table", "material", "profile"):
            if value in ("True", "False"):
                out[key] = value == "True"
                continue
            with contextlib.suppress(ValueError):
                out[key] = int(value) if key in ("draw", "seed", *COUNTS) else float(value)
                continue
        out[key] = value
    return out


# ----------------------------------------------------------------------------- summary


def _stats(values: Sequence[float]) -> tuple[float, float, float]:
    """(median, p95, worst) of the finite values; a non-finite value makes the worst inf."""
    arr = np.asarray(values, dtype=float)
    finite = arr[np.isfinite(arr)]
    if finite.size == 0:
        return (math.nan, math.nan, math.inf)
    worst = float(finite.max()) if finite.size == arr.size else math.inf
    return (float(np.median(finite)), float(np.percentile(finite, 95)), worst)


def _groups(result: StudyResult) -> dict[tuple[str, str], list[dict[str, Any]]]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for line in result.welds:
        groups.setdefault((line["row"], line["profile"]), []).append(line)
    return groups


def _fmt(value: float, digits: int) -> str:
    if math.isnan(value):
        return "–"
    return "∞" if math.isinf(value) else f"{value:.{digits}f}"


SUMMARY_KPIS = (
    ("t_err_k", "|T̄_F − T_set| K", 2),
    ("t_std_k", "σ_TF K", 2),
    ("f_err_n", "|F̄_a − F_set| N", 1),
    ("f_std_n", "σ_Fa N", 1),
    ("settling_mm", "settling mm", 0),
    ("max_tf_c", "max T_F °C", 1),
)


def summary_markdown(result: StudyResult, settings: StudySettings, model: UncertaintyModel) -> str:
    """The study's summary as Markdown (see :func:`write_summary`)."""
    groups = _groups(result)
    met_total = sum(bool(line["goals_met"]) for line in result.welds)
    timeouts = sum(int(w["lockstep_timeouts"]) > 0 for w in result.welds)
    lines = [
        "# fpj robustness study: Monte Carlo over the plant's uncertainty",
        "",
        f"{len(result.welds)} of {result.planned} welds ({len(settings.rows)} rows × "
        f"{settings.draws} draws × {len(settings.profiles)} profile(s): "
        f"{', '.join(settings.profiles)}), study seed {settings.seed}, seam "
        f"{settings.seam_length_mm:g} mm, uncertainty model `{Path(settings.model_path).name}` "
        f"({len(model.parameters)} parameters, sha256 {model.digest}). "
        f"{met_total} welds ({100.0 * met_total / max(1, len(result.welds)):.1f} %) meet every "
        "goal of the campaign (|T̄_F − T_set| ≤ 2 K on PE-HD / 6082, else 3 K; "
        "|F̄_a − F_set| ≤ 25 N; σ_F ≤ 1.05·σ_runout; no clamp; DONE). "
        f"Retried after a worker died: {len(result.retried)}. Welds with a lock-step "
        f"timeout (not deterministic): {timeouts}."
        + (
            f" Wall time {result.wall_time_s:.0f} s (every session)." if result.wall_time_s else ""
        ),
        "",
        "Each cell: median / p95 / worst over the draws (∞: a weld without the value, e.g. "
        "never settled within ±5 K or aborted).",
        "",
        "| row | profile | welds | goals met | "
        + " | ".join(title for _, title, _ in SUMMARY_KPIS)
        + " | clamps | wd holds | aborts |",
        "|" + "---|" * (6 + len(SUMMARY_KPIS)),
    ]
    for (row, profile), welds in groups.items():
        met = sum(bool(w["goals_met"]) for w in welds)
        cells = []
        for key, _title, digits in SUMMARY_KPIS:
            stats = _stats([w[key] for w in welds])
            cells.append(" / ".join(_fmt(v, digits) for v in stats))
        aborts = sum(w["phase"] != "DONE" for w in welds)
        lines.append(
            f"| {row} | {profile} | {len(welds)} | {met}/{len(welds)} "
            f"({100.0 * met / len(welds):.0f} %) | "
            + " | ".join(cells)
            + f" | {sum(int(w['clamps']) for w in welds)} "
            f"| {sum(int(w['watchdog_holds']) for w in welds)} | {aborts} |"
        )
    lines += paper_comparison_lines(result, settings)
    lines += [
        "",
        "## Parameters",
        "",
        "| name | path | distribution | source |",
        "|---|---|---|---|",
    ]
    for p in model.parameters:
        args = ", ".join(f"{k} {v:g}" for k, v in p.args.items())
        what = f"{p.distribution} ({args}){' × calibrated' if p.mode == 'factor' else ''}"
        lines.append(f"| {p.name} | {p.path or 'machine.faults'} | {what} | {p.source} |")
    return "\n".join(lines) + "\n"


def paper_comparison_lines(result: StudyResult, settings: StudySettings) -> list[str]:
    """σ_TF against the paper's measured value, per draw and per row (the paper's rows only).

    For the paper profile: how many rows of Table 4 lie within ×1.5 of the paper's σ_TF and of
    Tables 5–6 within ×2 (the campaign's factors) in each draw, and with each row's median over
    the draws; per row and profile the paper's σ_TF, the median over the draws and the draws
    within the factor. Empty when no row of the study is one of the paper's.
    """
    rows = {
        row_label(r): r
        for r in settings.rows
        if r.table in ("4", "5", "6") and math.isfinite(r.paper_tool_temperature_std_c)
    }
    if not rows:
        return []
    groups = {k: v for k, v in _groups(result).items() if k[0] in rows}

    def within(sigma: float, row: CampaignRow) -> bool:
        return sigma_tf_within(float(sigma), row.paper_tool_temperature_std_c, row.table)

    lines = [
        "",
        "## σ_TF against the paper's",
        "",
        "Rows of the paper's controller (profile `paper`) within the campaign's factor of the "
        "paper's σ_TF (×1.5 on Table 4, ×2 on Tables 5–6), in each draw and with each row's "
        "median over the draws:",
        "",
    ]
    for profile in [p for p in settings.profiles if p == "paper"]:
        for tables, label in ((("4",), "Table 4"), (("5", "6"), "Tables 5–6")):
            names = [n for n, r in rows.items() if r.table in tables]
            if not names:
                continue
            per_draw = [
                sum(
                    within(float(w["t_std_k"]), rows[n])
                    for n in names
                    for w in groups.get((n, profile), [])
                    if w["draw"] == draw
                )
                for draw in range(settings.draws)
            ]
            medians = sum(
                within(_stats([w["t_std_k"] for w in groups[(n, profile)]])[0], rows[n])
                for n in names
                if (n, profile) in groups
            )
            lines.append(
                f"- `{profile}`, {label} ({len(names)} rows): "
                f"{', '.join(str(c) for c in per_draw)} per draw; {medians} with the medians"
            )
    lines += [
        "",
        "| row | paper σ_TF K | "
        + " | ".join(f"{p}: median σ_TF K (draws within)" for p in settings.profiles)
        + " |",
        "|" + "---|" * (2 + len(settings.profiles)),
    ]
    for name, row in rows.items():
        cells = []
        for profile in settings.profiles:
            welds = groups.get((name, profile), [])
            ok = sum(within(float(w["t_std_k"]), row) for w in welds)
            median = _stats([w["t_std_k"] for w in welds])[0] if welds else math.nan
            cells.append(f"{_fmt(median, 2)} ({ok}/{len(welds)})")
        lines.append(
            f"| {name} | {row.paper_tool_temperature_std_c:.2f} | " + " | ".join(cells) + " |"
        )
    return lines


def write_summary(result: StudyResult, settings: StudySettings, model: UncertaintyModel) -> Path:
    """Write ``summary.md`` of the study."""
    path = result.output / "summary.md"
    path.write_text(summary_markdown(result, settings, model), encoding="utf-8")
    return path


def worst_weld(welds: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The weld with the largest |T̄_F − T_set| (one without a value counts as worst)."""
    if not welds:
        return None

    def badness(w: dict[str, Any]) -> tuple[float, str]:
        value = float(w["t_err_k"])
        return (math.inf if not math.isfinite(value) else value, w["key"])

    return max(welds, key=badness)


def write_plots(result: StudyResult, settings: StudySettings, engine: WeldEngine) -> list[Path]:
    """``distributions.png`` and the Fig. 7 style ``worst-<profile>.png`` of each profile.

    A worst weld without a bag (``--no-bags``) is run once more on the engine with a bag (same
    seed and plant: the same weld).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fpj_recording.bag.analysis import load_weld_series
    from fpj_recording.bag.plot import plot_weld
    from fpj_recording.bag.reader import WeldBagReader

    out: list[Path] = []
    if not result.welds:
        return out
    rows = list(dict.fromkeys(line["row"] for line in result.welds))
    profiles = list(settings.profiles)
    panels = (
        ("t_err_k", "|T̄_F − T_set| [K]"),
        ("f_err_n", "|F̄_a − F_set| [N]"),
        ("settling_mm", "settling distance [mm]"),
        ("goals", "welds meeting the goals [%]"),
    )
    fig, axes = plt.subplots(len(panels), 1, figsize=(max(8, 0.6 * len(rows) + 3), 11))
    width = 0.8 / len(profiles)
    groups = _groups(result)
    for ax, (key, label) in zip(axes, panels, strict=True):
        for j, profile in enumerate(profiles):
            x = np.arange(len(rows)) - 0.4 + width * (j + 0.5)
            if key == "goals":
                frac = [
                    100.0 * np.mean([bool(w["goals_met"]) for w in groups.get((r, profile), [])])
                    if groups.get((r, profile))
                    else 0.0
                    for r in rows
                ]
                ax.bar(x, frac, width, label=profile)
                continue
            data = [
                [v for w in groups.get((r, profile), []) if math.isfinite(v := float(w[key]))]
                for r in rows
            ]
            ax.boxplot(
                [d or [math.nan] for d in data],
                positions=x,
                widths=width * 0.9,
                showfliers=False,
                patch_artist=True,
                boxprops={"facecolor": f"C{j}", "alpha": 0.4},
            )
            for xi, d in zip(x, data, strict=True):  # every weld as a dot
                if not d:
                    continue
                jitter = np.linspace(-0.3, 0.3, len(d)) * width if len(d) > 1 else [0.0]
                ax.plot(xi + np.asarray(jitter), d, ".", color=f"C{j}", ms=3)
        if key == "t_err_k":
            ax.axhline(2.0, color="k", ls="--", lw=0.8, label="goal 2 K (PE-HD / 6082)")
            ax.axhline(3.0, color="k", ls=":", lw=0.8, label="goal 3 K (other materials)")
            ax.set_yscale("symlog", linthresh=5.0)
            ax.legend(loc="upper right", fontsize=7)
        if key == "f_err_n":
            ax.axhline(25.0, color="k", ls="--", lw=0.8)
        ax.set_ylabel(label)
        ax.set_xticks(np.arange(len(rows)), rows if ax is axes[-1] else [""] * len(rows))
        ax.grid(alpha=0.3)
    axes[-1].tick_params(axis="x", rotation=60)
    axes[-1].legend(loc="lower right")
    fig.suptitle(f"{len(result.welds)} welds: distribution per row and profile")
    fig.tight_layout()
    path = result.output / "distributions.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    out.append(path)
    model = load_model(Path(settings.model_path))
    row_by_name = {row_label(row): row for row in settings.rows}
    for profile in profiles:
        worst = worst_weld([w for w in result.welds if w["profile"] == profile])
        if worst is None:
            continue
        bag = worst.get("bag") or ""
        if not bag:
            spec = WeldSpec(
                row=row_by_name[worst["row"]],
                profile=profile,
                draw=int(worst["draw"]),
                seed=int(worst["seed"]),
                seam_length_mm=settings.seam_length_mm,
                model=model,
                bag_dir=result.output / "worst" / profile,
            )
            (again,), _run = engine.map_ordered(run_weld, [(spec.key, (spec,))])
            bag = again["bag"]
        if not bag:
            continue
        try:
            with WeldBagReader(Path(bag)) as reader:
                series = load_weld_series(reader)
            path = plot_weld(series, result.output / f"worst-{profile}.png")
        except StudiesError:
            continue
        out.append(path)
    return out


# ----------------------------------------------------------------------------- grid, CLI


def load_grid(path: Path) -> list[CampaignRow]:
    """Operating points from a YAML grid.

    The grid is a list of ``{material, feed_rate_mm_min, temperature_setpoint_c,
    force_setpoint_n}`` (or ``rows:`` holding that list).

    Raises:
        StudyError: the file is missing or a point is incomplete.
    """
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        msg = f"cannot read the grid {path}: {str(exc).splitlines()[0]}"
        raise StudyError(msg) from None
    points = data.get("rows") if isinstance(data, dict) else data
    if not isinstance(points, list) or not points:
        msg = f"the grid {path} needs a non-empty list of operating points"
        raise StudyError(msg)
    rows = []
    nan = math.nan
    for i, p in enumerate(points):
        try:
            rows.append(
                CampaignRow(
                    "user",
                    str(p["material"]),
                    float(p["force_setpoint_n"]),
                    float(p["feed_rate_mm_min"]),
                    float(p["temperature_setpoint_c"]),
                    nan,
                    nan,
                    nan,
                    nan,
                )
            )
        except (KeyError, TypeError, ValueError):
            msg = (
                f"grid point {i} of {path}: needs material, feed_rate_mm_min, "
                "temperature_setpoint_c and force_setpoint_n (numbers)"
            )
            raise StudyError(msg) from None
    names = [row_label(r) for r in rows]
    if len(set(names)) != len(names):
        msg = f"the grid {path} repeats an operating point"
        raise StudyError(msg)
    return rows


def study_settings(args: Any) -> tuple[StudySettings, UncertaintyModel]:
    """The settings of ``fpj-campaign --monte-carlo`` from its parsed arguments."""
    from fpj_studies.uncertainty import resolve_model_path

    if args.monte_carlo < 1:
        msg = f"--monte-carlo needs N >= 1 draws, got {args.monte_carlo}"
        raise StudyError(msg)
    model_path = resolve_model_path(args.uncertainty).resolve()
    model = load_model(model_path)
    rows = (
        load_grid(args.grid)
        if args.grid
        else campaign_rows([t.strip() for t in args.tables.split(",") if t.strip()])
    )
    profiles = tuple(p.strip() for p in args.profiles.split(",") if p.strip())
    for profile in profiles:
        profile_parameters(profile)
    if not profiles or len(set(profiles)) != len(profiles):
        msg = f"--profiles needs distinct profiles, got {args.profiles!r}"
        raise StudyError(msg)
    settings = StudySettings(
        rows=tuple(rows),
        draws=args.monte_carlo,
        profiles=profiles,
        seed=args.seed,
        seam_length_mm=args.seam_length,
        model_path=str(model_path),
        model_digest=model.digest,
        bags=not args.no_bags,
    )
    return settings, model


def main_study(args: Any, engine: EngineOptions) -> int:
    """``fpj-campaign --monte-carlo N``.

    Returns:
        0 when every weld meets its goals, 1 if not, 2 on errors, 130 when interrupted
        (``--resume`` goes on).
    """
    output = args.output or Path("runs") / time.strftime("study-%Y%m%dT%H%M%SZ", time.gmtime())
    try:
        settings, model = study_settings(args)
        result = run_study(
            settings,
            model,
            output,
            engine=engine,
            resume=args.resume,
            progress=not args.no_progress,
        )
    except KeyboardInterrupt:
        print(
            f"\nfpj-campaign: interrupted; the welds done so far are in {output}/welds.csv. "
            f"Go on with the same command and --resume --output {output}",
            file=sys.stderr,
        )
        return 130
    except StudiesError as exc:
        print(f"fpj-campaign: error: {exc}", file=sys.stderr)
        return 2
    text = io.StringIO()
    assert result.summary is not None
    text.write(result.summary.read_text(encoding="utf-8"))
    print(text.getvalue())
    print(
        f"fpj-campaign: {len(result.welds)} welds in {result.wall_time_s:.0f} s wall, "
        f"{len(result.retried)} retried; {output}/welds.csv, {result.summary}, "
        + ", ".join(str(p) for p in result.plots)
    )
    return 0 if all(bool(w["goals_met"]) for w in result.welds) else 1
