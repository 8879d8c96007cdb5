"""Mean T_F error of our profile on a few rows, with node parameters changed (docs/control.md).

Usage (in the workspace, ``source scripts/env.sh``; a ROS domain of your own)::

    python scripts/diagnose_offset.py                                   # as calibrated
    python scripts/diagnose_offset.py --temperature-mpc '{"overshoot_limit_c": 100.0}'
    python scripts/diagnose_offset.py --machine '{"disturbance_scale": 0.0}'
    python scripts/diagnose_offset.py --machine '{"plant_model": "ideal"}'
    python scripts/diagnose_offset.py --profile 600 --setpoint 240 --machine '{...}'
    python scripts/diagnose_offset.py --table 6 --controller-profile paper \
        --machine '{"disturbance_scale": 0.0}'          # the paper's rows of Table 6
    python scripts/diagnose_offset.py --table 6 --controller-profile paper \
        --machine '{"disturbance_scale": 0.0}' --plant '{"tip_lag_s": 6.67}'  # a what-if
    python scripts/diagnose_offset.py --table 4 --controller-profile paper \
        --paper-setting 'disturbance_model="input"'     # a what-if of the paper profile

Each row is one weld through the in-process graph (seed 0, 200 mm, lock-step) with bags in
``--output`` (``--table``: the paper's rows of that table, as ``fpj-campaign`` welds them); it
prints T̄_F − T_set and σ_TF over the stationary window and the highest T_F over the first
60 mm (the initial overshoot) against T_set, and with ``--profile V --setpoint T``
the mean error and speed per 10 mm of seam of that row. ``--plant`` multiplies fields of each
row's physical plant (``fpj_sim.core.plant.PlantParams``, as ``plant_table.plant_params`` gives
it) by factors: a what-if of a plant mismatch the controllers do not know of (nothing written).
``--paper-setting FIELD=JSON`` (repeatable, with ``--controller-profile paper``) replaces a
setting of the paper profile's temperature MPC (``fpj_control.core.profiles.PAPER_TEMPERATURE``)
in this process only: a what-if of another reading of the paper, no longer the paper profile.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from fpj_common.jobs import WeldJobSpec
from fpj_recording.bag.analysis import (
    StationaryWindowConfig,
    WeldSeries,
    load_weld_series,
    weld_report,
)
from fpj_recording.bag.reader import WeldBagReader
from fpj_sim.core.plant import PlantParams
from fpj_sim.core.plant_table import plant_params
from fpj_sim.errors import ConfigError
from fpj_studies.campaign import campaign_rows
from fpj_studies.errors import StudiesError
from fpj_studies.graph import GraphOptions, InProcessGraph

ROWS = (
    ("pehd_6082", 450.0, 240.0),
    ("pehd_6082", 600.0, 220.0),
    ("pehd_6082", 600.0, 240.0),
    ("pehd_6082", 600.0, 260.0),
    ("pa6gf30_6082", 560.0, 260.0),
    ("pa6gf30_6082", 600.0, 290.0),
)


def _params(text: str) -> dict[str, object]:
    value = json.loads(text)
    if not isinstance(value, dict):
        msg = f"expected a JSON object of node parameters, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return value


def _plant_factors(text: str) -> dict[str, float]:
    value = _params(text)
    known = {f.name for f in fields(PlantParams) if f.type in ("float", float)}
    unknown = sorted(set(value) - known)
    if unknown:
        msg = f"not a factor field of PlantParams: {', '.join(unknown)} (known: {sorted(known)})"
        raise argparse.ArgumentTypeError(msg)
    if not all(isinstance(v, int | float) and v > 0 for v in value.values()):
        msg = f"plant factors must be positive numbers, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    return {k: float(v) for k, v in value.items()}


def _paper_setting(text: str) -> tuple[str, object]:
    from fpj_control.core.profiles import PAPER_TEMPERATURE

    name, sep, value = text.partition("=")
    known = [s.field for s in PAPER_TEMPERATURE]
    if not sep or name not in known:
        msg = f"expected FIELD=JSON with FIELD one of {', '.join(known)}, got {text!r}"
        raise argparse.ArgumentTypeError(msg)
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        msg = f'{name}: the value is not JSON (a string needs quotes: {name}="..."): {value!r}'
        raise argparse.ArgumentTypeError(msg) from None


def replace_paper_settings(changes: dict[str, object]) -> None:
    """Replace settings of the paper profile's temperature MPC in this process (a what-if)."""
    from fpj_control.core import profiles

    profiles.PAPER_TEMPERATURE = tuple(
        profiles.ProfileSetting(s.field, changes[s.field], "diagnose_offset.py --paper-setting")
        if s.field in changes
        else s
        for s in profiles.PAPER_TEMPERATURE
    )


def main(argv: list[str] | None = None) -> int:
    """Run the rows and print their mean error; 0 on success."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--temperature-mpc", type=_params, default={}, metavar="JSON")
    parser.add_argument("--machine", type=_params, default={}, metavar="JSON")
    parser.add_argument(
        "--plant", type=_plant_factors, default={}, metavar="JSON", help="factors on PlantParams"
    )
    parser.add_argument("--controller-profile", default="fpj")
    parser.add_argument(
        "--paper-setting",
        type=_paper_setting,
        action="append",
        default=[],
        metavar="FIELD=JSON",
        help="what-if: a setting of the paper profile's temperature MPC replaced",
    )
    parser.add_argument("--profile", type=float, default=None, metavar="V", help="feed rate")
    parser.add_argument("--setpoint", type=float, default=240.0, metavar="T")
    parser.add_argument("--output", type=Path, default=None)
    parser.add_argument(
        "--table", choices=("4", "5", "6"), default=None, help="the paper's rows of this table"
    )
    args = parser.parse_args(argv)
    if args.paper_setting and args.controller_profile != "paper":
        parser.error("--paper-setting needs --controller-profile paper")
    if args.paper_setting:
        replace_paper_settings(dict(args.paper_setting))
    output = args.output or Path(tempfile.mkdtemp(prefix="fpj-offset-"))
    output.mkdir(parents=True, exist_ok=True)
    options = GraphOptions(
        output_dir=output,
        domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")),
        controller_profile=args.controller_profile,
        temperature_mpc=args.temperature_mpc,
        machine=args.machine,
    )
    jobs = _jobs(args.table)
    try:
        for material in sorted({job.material for job in jobs}):  # before any weld
            plant_with_factors(material, args.plant)
        _run(options, args.profile, args.setpoint, jobs, args.plant)
    except (StudiesError, ConfigError) as exc:  # a refused parameter, job or plant: one line
        print(f"diagnose_offset: {exc}", file=sys.stderr)
        return 2
    return 0


def _jobs(table: str | None) -> list[WeldJobSpec]:
    """The weld jobs: the built-in rows, or the paper's rows of ``table``."""
    if table is not None:
        return [r.job(seam_length_mm=200.0, seed=0) for r in campaign_rows((table,))]
    return [
        WeldJobSpec(
            weld_id=f"{material}-{feed:.0f}-{setpoint:.0f}",
            material=material,
            feed_rate_mm_min=feed,
            force_setpoint_n=2000.0,
            temperature_setpoint_c=setpoint,
            n_start_rpm=500.0,
            seam_length_mm=200.0,
            seed=0,
        )
        for material, feed, setpoint in ROWS
    ]


def plant_with_factors(material: str, factors: dict[str, float]) -> PlantParams:
    """The physical plant of ``material`` with each field of ``factors`` multiplied by it.

    Raises:
        ConfigError: the changed plant is not valid (``PlantParams`` says why).
    """
    base = plant_params(material)
    return replace(base, **{k: getattr(base, k) * v for k, v in factors.items()})


def _run(
    options: GraphOptions,
    profile: float | None,
    profile_setpoint: float,
    jobs: list[WeldJobSpec],
    plant_factors: dict[str, float],
) -> None:
    """Weld the jobs (only ``profile``/``profile_setpoint`` if a profile is asked for)."""
    with InProcessGraph(options) as graph:
        for job in jobs:
            feed, setpoint = job.feed_rate_mm_min, job.temperature_setpoint_c
            if profile is not None and (feed, setpoint) != (profile, profile_setpoint):
                continue
            if plant_factors:  # the machine core's plant for this weld, as the Monte Carlo sets it
                sim = graph.machine.machine
                plant = plant_with_factors(job.material, plant_factors)
                sim.set_config(replace(sim.config, plant_params=plant))
            run = graph.run_weld(job)
            assert run.bag_path is not None
            with WeldBagReader(run.bag_path) as reader:
                series = load_weld_series(reader)
            report = weld_report(series)
            print(
                f"{job.weld_id}: T_F - T_set {report.tool_temperature_c.mean - setpoint:+.2f} K, "
                f"sigma {report.tool_temperature_c.std:.2f} K, "
                f"peak over 0-60 mm {_early_peak_c(series) - setpoint:+.1f} K",
                flush=True,
            )
            if profile is not None:
                _print_profile(series, setpoint)


def _early_peak_c(series: WeldSeries) -> float:
    """The highest T_F from the feed start to the stationary window (60 mm), degC.

    The run-in the KPIs leave out (section 6.1), where the initial overshoot lies.
    """
    t = np.asarray(series.tool_temperature_t_s)
    x_mm = np.interp(t, np.asarray(series.axis_t_s), np.asarray(series.seam_position_mm))
    early = (x_mm > 0.01) & (x_mm < StationaryWindowConfig().run_in_mm)
    return float(np.asarray(series.tool_temperature_c)[early].max()) if early.any() else np.nan


def _print_profile(series: WeldSeries, setpoint: float) -> None:
    """Mean T_F error and spindle speed per 10 mm of the stationary window."""
    t = np.asarray(series.tool_temperature_t_s)
    temp = np.asarray(series.tool_temperature_c)
    axis_t = np.asarray(series.axis_t_s)
    x = np.asarray(series.seam_position_mm)
    speed = np.asarray(series.spindle_speed_rpm)
    x_of_sample = np.interp(t, axis_t, x)
    print("  seam mm   T_F - T_set K   n 1/min")
    for low in range(60, 190, 10):
        in_temp = (x_of_sample >= low) & (x_of_sample < low + 10)
        in_axis = (x >= low) & (x < low + 10)
        print(
            f"  {low:3d}-{low + 10:3d}   {temp[in_temp].mean() - setpoint:+13.2f}   "
            f"{speed[in_axis].mean():7.0f}"
        )


if __name__ == "__main__":
    sys.exit(main())
