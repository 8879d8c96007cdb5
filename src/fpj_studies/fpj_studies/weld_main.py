"""``fpj-weld``: run one weld with every node in this process, report its KPIs and plot it.

The default is the paper's Fig. 7 weld: PE-HD on EN AW-6082-T6, v = 450 mm/min,
F_set = 2000 N, T_set = 240 °C, in deterministic lock-step sim time. While it runs it prints
the phase, the seam progress, T_F and F_a; at the end the KPI table (``fpj-bag report``) and
where the bag and its PNG plot are.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from fpj_common.jobs import WeldJobSpec
from fpj_control.core.profiles import CONTROLLER_PROFILES, DEFAULT_PROFILE
from fpj_recording.bag.analysis import load_weld_series, weld_report
from fpj_recording.bag.errors import BagError
from fpj_recording.bag.plot import plot_weld
from fpj_recording.bag.quality import format_seam_table, seam_quality
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.recording import output_dir_problem
from fpj_recording.bag.table import format_report_table
from fpj_sim.node_params import SPECS
from fpj_studies.checks import kpi_checks, recording_check
from fpj_studies.errors import GraphError, StudiesError
from fpj_studies.graph import (
    GraphOptions,
    InProcessGraph,
    Progress,
    WeldRun,
    checked_temperature_model,
)
from fpj_tools.argtypes import finite_float, float_between, seed_int

EXIT_OK, EXIT_ABORTED, EXIT_ERROR = 0, 1, 2
#: the machine's ``real_time_factor`` range (``fpj_sim.node_params``)
RTF_MIN, RTF_MAX = next((p.min, p.max) for p in SPECS if p.name == "real_time_factor")
#: the machine's ``feed_start_band_k`` range
BAND_MIN_K, BAND_MAX_K = next((p.min, p.max) for p in SPECS if p.name == "feed_start_band_k")
#: an argparse type: a real-time factor within the machine's range
real_time_factor = float_between(RTF_MIN, RTF_MAX, "sim s per wall s")
#: an argparse type: a feed-start band within the machine's range
feed_start_band = float_between(BAND_MIN_K, BAND_MAX_K, "K")


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-weld``."""
    parser = argparse.ArgumentParser(prog="fpj-weld", description=__doc__.splitlines()[0])
    job = parser.add_argument_group("weld job")
    job.add_argument(
        "--material", default="pehd_6082", help="pehd_6082 | pa6gf30_6082 | ppscf_2024"
    )
    job.add_argument("--feed-rate", type=finite_float, default=450.0, help="v, mm/min")
    job.add_argument("--force", type=finite_float, default=2000.0, help="F_set, N")
    job.add_argument("--temperature", type=finite_float, default=240.0, help="T_F set-point, °C")
    job.add_argument("--n-start", type=finite_float, default=math.nan, help="n_start, 1/min")
    job.add_argument("--seam-length", type=finite_float, default=200.0, help="seam length, mm")
    job.add_argument(
        "--seed", type=seed_int, default=0, help="random seed of the machine, 0 .. 2^32 - 1"
    )
    target = job.add_mutually_exclusive_group()
    target.add_argument(
        "--target-tj", type=finite_float, default=math.nan, help="T_J target, °C (feed-forward on)"
    )
    target.add_argument(
        "--target-melt-depth",
        type=finite_float,
        default=math.nan,
        help="melt-layer target, mm (feed-forward on)",
    )
    control = parser.add_argument_group("control")
    control.add_argument(
        "--controller-profile",
        choices=CONTROLLER_PROFILES,
        default=DEFAULT_PROFILE,
        help="both MPCs: fpj (ours) or paper (the paper's controller, docs/control.md)",
    )
    control.add_argument(
        "--feed-start-band",
        type=feed_start_band,
        default=None,
        metavar="K",
        help="the machine starts the feed once T_F >= T_set - K (0: after the force dwell "
        "alone); default: the profile's start (fpj 50, paper 0; docs/control.md)",
    )
    control.add_argument(
        "--temperature-model",
        type=Path,
        default=None,
        metavar="FILE",
        help="the temperature MPC's model file instead of the profile's own (e.g. the eq. (7) "
        "fpj-sysid identified; the paper profile takes eq. (7) only)",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--realtime", action="store_true", help="wall-clock time instead of lock-step"
    )
    run.add_argument(
        "--rtf",
        type=real_time_factor,
        default=1.0,
        help=f"real-time factor with --realtime, {RTF_MIN:g} .. {RTF_MAX:g}",
    )
    run.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    run.add_argument(
        "--executor",
        choices=("events", "single"),
        default="events",
        help="rclpy executor of the in-process graph",
    )
    run.add_argument(
        "--output",
        type=Path,
        default=None,
        help="output folder (default runs/weld-<UTC time>)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress lines")
    run.add_argument("--verbose", action="store_true", help="the nodes' info log output too")
    return parser


def job_from_args(args: argparse.Namespace) -> WeldJobSpec:
    """The weld job the options describe."""
    return WeldJobSpec(
        material=args.material,
        feed_rate_mm_min=args.feed_rate,
        force_setpoint_n=args.force,
        temperature_setpoint_c=args.temperature,
        n_start_rpm=args.n_start,
        seam_length_mm=args.seam_length,
        seed=args.seed,
        target_joining_temperature_c=args.target_tj,
        target_melt_depth_mm=args.target_melt_depth,
    )


def print_progress(p: Progress) -> None:
    """One progress line: sim time, phase, seam %, T_F, F_a, n."""
    seam = f"{100.0 * p.seam_fraction:5.1f} %" if math.isfinite(p.seam_fraction) else "    -  "
    print(
        f"  t={p.sim_time_s:6.2f} s  {p.phase:<8}  seam {seam}  T_F={p.tool_temperature_c:6.1f} °C"
        f"  F_a={p.axial_force_n:7.1f} N  n={p.spindle_speed_rpm:6.1f} 1/min",
        flush=True,
    )


def report_run(run: WeldRun, output: Path) -> Path:
    """Print the KPI table and the goal checks of the run's bag, write its plot (PNG path)."""
    assert run.bag_path is not None
    with WeldBagReader(run.bag_path) as reader:
        series = load_weld_series(reader)
        recorded = {t.topic: t.count for t in reader.topics.values()}
    report = weld_report(series)
    print(format_report_table([report.row()]))
    print(format_seam_table([{**report.row(), **seam_quality(series).row()}]))
    checks = {**kpi_checks(report), "recorded": recording_check(run.published, recorded)}
    for name, check in checks.items():
        print(f"  {'ok  ' if check.ok else 'MISS'} {name:<12} {check.detail}")
    png = output / f"{run.weld_id}.png"
    plot_weld(series, png)
    return png


def graph_options(args: argparse.Namespace, bags: Path) -> GraphOptions:
    """The in-process graph of the parsed options, its bags in ``bags``."""
    return GraphOptions(
        output_dir=bags,
        clock_mode="realtime" if args.realtime else "lockstep",
        real_time_factor=args.rtf,
        storage=args.storage,
        executor=args.executor,
        log_level="info" if args.verbose else "warn",
        controller_profile=args.controller_profile,
        machine={}
        if args.feed_start_band is None
        else {"feed_start_band_k": args.feed_start_band},
        temperature_mpc={}
        if args.temperature_model is None
        else {
            "model_path": str(
                checked_temperature_model(args.controller_profile, args.temperature_model)
            )
        },
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the weld; exit 0 when DONE, 1 when aborted, 2 on an error."""
    args = build_parser().parse_args(argv)
    output = args.output or Path("runs") / time.strftime("weld-%Y%m%dT%H%M%SZ", time.gmtime())
    job = job_from_args(args)
    try:
        if problem := output_dir_problem(output / "bags"):
            raise GraphError(problem)  # before anything runs: a weld never goes unrecorded
        options = graph_options(args, output / "bags")
        print(f"fpj-weld: {job.material}, v={job.feed_rate_mm_min:g} mm/min, ", end="")
        print(
            f"F_set={job.force_setpoint_n:g} N, T_set={job.temperature_setpoint_c:g} °C, ", end=""
        )
        model = options.temperature_mpc.get("model_path")
        print(f"controller profile {args.controller_profile}", end="")
        print(f", temperature model {model}" if model else "")
        with InProcessGraph(options) as graph:
            run = graph.run_weld(job, progress=None if args.quiet else print_progress)
        print(
            f"fpj-weld: {run.phase} after {run.sim_time_s:.1f} s sim time in "
            f"{run.wall_time_s:.1f} s wall ({run.sim_time_s / run.wall_time_s:.1f}x real time)"
        )
        png = report_run(run, output)
    except (StudiesError, BagError) as exc:
        print(f"fpj-weld: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    print(f"fpj-weld: bag  {run.bag_path}")
    print(f"fpj-weld: plot {png}")
    return EXIT_OK if run.phase == "DONE" else EXIT_ABORTED


if __name__ == "__main__":
    sys.exit(main())
