"""``fpj-sysid``: identify the temperature model of eq. (7) from weld bags (section 4.2).

``fpj-sysid run OUT``  runs the paper's Table 1 parameter sets PS1–PS10 on the simulated
machine (force-controlled at F_set = 1750 N, open-loop speed steps during the feed) and records
a bag of each; ``fpj-sysid fit BAG... -o MODEL.yaml`` fits c1..c4 and tau to bags (from the
simulator or from a real machine with the same topics), prints the Table 2 and Table 3 forms,
plots measured vs model temperature per set (Fig. 5c form) and writes the YAML file the
temperature MPC loads (``model_file`` parameter).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpj_bringup.bag.analysis import (
    StationaryWindowConfig,
    WeldSeries,
    load_weld_series,
    revolution_average,
    stationary_window,
)
from fpj_bringup.bag.errors import BagError
from fpj_bringup.bag.reader import WeldBagReader
from fpj_bringup.errors import BringupError
from fpj_control.core.sysid import (
    FitResult,
    IdentificationError,
    IdentificationSet,
    fit_temperature_model,
    simulate_euler,
)
from fpj_control.core.temperature_model import RPM_TO_RAD_S, save_temperature_model

EXIT_OK, EXIT_ERROR = 0, 2


@dataclass(frozen=True)
class ParameterSet:
    """One row of Table 1: feed rate and the three spindle speeds."""

    name: str
    feed_rate_mm_min: float
    n_start_rpm: float
    n_step1_rpm: float
    n_step2_rpm: float


#: Table 1 of Meyer et al. 2021 (tilt angle 2°)
TABLE1 = (
    ParameterSet("PS1", 250, 400, 1200, 700),
    ParameterSet("PS2", 300, 400, 1000, 500),
    ParameterSet("PS3", 350, 400, 1200, 300),
    ParameterSet("PS4", 400, 400, 800, 300),
    ParameterSet("PS5", 450, 400, 1100, 500),
    ParameterSet("PS6", 500, 400, 1300, 400),
    ParameterSet("PS7", 550, 400, 1100, 600),
    ParameterSet("PS8", 600, 400, 1000, 700),
    ParameterSet("PS9", 650, 400, 1200, 400),
    ParameterSet("PS10", 700, 600, 1400, 700),
)
#: seam positions of the two speed steps on the 200 mm seam, mm (inside the 60..190 mm window)
STEP_POSITIONS_MM = (85.0, 140.0)
#: force set-point of the identification welds (section 4.2), N
FORCE_SETPOINT_N = 1750.0


def identification_set(series: WeldSeries, window: StationaryWindowConfig) -> IdentificationSet:
    """The stationary-window data of one bag as an identification set.

    T_F samples with their measurement times; the power P = M n 2π/60 (eq. 15) from the torque
    averaged over one spindle revolution (the run-out cancels) and the measured speed, both
    interpolated to the T_F sample times.

    Raises:
        IdentificationError: a needed topic is missing, the window is too short, or the speed
            never changes in it (not identifiable).
    """
    for name, values in (
        ("tool temperature", series.tool_temperature_c),
        ("torque", series.torque_nm),
        ("spindle speed", series.spindle_speed_rpm),
    ):
        if values.size == 0:
            msg = f"{series.bag}: no {name} samples (is it a weld bag with the fpj topics?)"
            raise IdentificationError(msg)
    try:
        start, end = stationary_window(series, window)
    except BagError as exc:
        raise IdentificationError(str(exc)) from None
    t_mask = (
        (series.tool_temperature_t_s >= start)
        & (series.tool_temperature_t_s <= end)
        & np.isfinite(series.tool_temperature_c)
    )
    t_s = series.tool_temperature_t_s[t_mask]
    if t_s.size < 20 or t_s[-1] - t_s[0] < 5.0:
        msg = f"{series.bag}: stationary window too short for identification ({t_s.size} samples)"
        raise IdentificationError(msg)
    speed = np.interp(t_s, series.axis_t_s, series.spindle_speed_rpm)
    if np.ptp(speed) < 50.0:
        msg = f"{series.bag}: no speed step in the stationary window: not identifiable"
        raise IdentificationError(msg)
    torque = revolution_average(series.axial_force_t_s, series.torque_nm, series)
    power = np.interp(t_s, series.axial_force_t_s, torque) * speed * RPM_TO_RAD_S
    feed = series.job.get("feed_rate_mm_min", math.nan)
    if not isinstance(feed, int | float) or not math.isfinite(feed):
        feed = float(np.nanmedian(series.feed_rate_mm_min))
    name = str(series.job.get("weld_id") or series.weld_id)
    return IdentificationSet(name, t_s, power, series.tool_temperature_c[t_mask], float(feed))


def fit_bags(bags: Sequence[Path], window: StationaryWindowConfig) -> tuple[FitResult, list]:
    """Fit the model to the bags; returns the fit and the identification sets."""
    sets = []
    for bag in bags:
        with WeldBagReader(Path(bag)) as reader:
            sets.append(identification_set(load_weld_series(reader), window))
    return fit_temperature_model(sets), sets


def plot_fit(fit: FitResult, sets: Sequence[IdentificationSet], png: Path) -> None:
    """Measured vs model T_F per set (the Fig. 5c form), one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = 2
    rows = math.ceil(len(sets) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 2.4 * rows), squeeze=False)
    for ax, s, kappa in zip(axes.flat, sets, fit.kappa_fit_percent, strict=False):
        model = simulate_euler(
            fit.params, s.time_s, s.power_w, s.feed_rate_mm_min, s.temperature_c[0], s.ambient_c
        )
        ax.plot(s.time_s, s.temperature_c, label="measured T_F")
        ax.plot(s.time_s, model, "--", label="model (eq. 12)")
        ax.set_title(f"{s.name}: v = {s.feed_rate_mm_min:g} mm/min, κ_fit = {kappa:.1f} %")
        ax.set_xlabel("time in s")
        ax.set_ylabel("T_F in °C")
    for ax in list(axes.flat)[len(sets) :]:
        ax.set_visible(False)
    axes.flat[0].legend()
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def print_fit(fit: FitResult) -> None:
    """Table 2 (parameters) and Table 3 (κ_fit per set) forms."""
    p = fit.params
    print("parameter   c1 °C/W   c2 °C·min/mm   c3 °C·min²/mm²   c4 -    tau s")
    print(
        f"value       {p.c1_c_per_w:7.4f}   {p.c2_c_min_per_mm:12.4f}   "
        f"{p.c3_c_min2_per_mm2:14.4e}   {p.c4:6.3f}  {p.tau_s:6.3f}"
    )
    print("set       " + "  ".join(f"{n:>6}" for n in fit.set_names))
    print("κ_fit %   " + "  ".join(f"{k:6.2f}" for k in fit.kappa_fit_percent))
    print(f"summed NRMSE (eq. 13): {fit.summed_nrmse:.4f}")


def run_protocol(out: Path, *, noise_scale: float, seed: int, quiet: bool) -> list[Path]:
    """Run PS1–PS10 on the simulated machine in one process; returns the bag folders."""
    from fpj_bringup.graph import GraphOptions, InProcessGraph
    from fpj_sim.core.jobs import WeldJobSpec

    options = GraphOptions(output_dir=out, machine={"noise_scale": noise_scale})
    bags = []
    with InProcessGraph(options) as graph:
        for k, ps in enumerate(TABLE1):
            job = WeldJobSpec(
                weld_id=ps.name,
                material="pehd_6082",
                feed_rate_mm_min=ps.feed_rate_mm_min,
                force_setpoint_n=FORCE_SETPOINT_N,
                n_start_rpm=ps.n_start_rpm,
                seam_length_mm=200.0,
                seed=seed + k,
                temperature_control=False,
                speed_schedule_position_mm=STEP_POSITIONS_MM,
                speed_schedule_rpm=(ps.n_step1_rpm, ps.n_step2_rpm),
            )
            run = graph.run_weld(job)
            if not quiet:
                print(f"{ps.name}: {run.phase} in {run.wall_time_s:.1f} s -> {run.bag_path}")
            if run.phase != "DONE" or run.bag_path is None:
                msg = f"{ps.name} ended {run.phase}: {run.message}"
                raise BringupError(msg)
            bags.append(run.bag_path)
    return bags


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-sysid``."""
    parser = argparse.ArgumentParser(prog="fpj-sysid", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="record the PS1–PS10 identification welds (simulator)")
    run.add_argument("out", type=Path, help="folder for the bags")
    run.add_argument("--noise-scale", type=float, default=1.0, help="0 = noise-free sensors")
    run.add_argument("--seed", type=int, default=1, help="seed of PS1 (PS k: seed + k - 1)")
    run.add_argument("--fit", type=Path, default=None, help="also fit and write this YAML")
    run.add_argument("--quiet", action="store_true")
    fit = sub.add_parser("fit", help="fit eq. (7) to weld bags and write the model YAML")
    fit.add_argument("bags", nargs="+", type=Path, help="weld bag folders (one per set)")
    fit.add_argument("-o", "--output", type=Path, required=True, help="model YAML to write")
    fit.add_argument("--plot", type=Path, default=None, help="Fig. 5c style PNG")
    for p in (run, fit):
        p.add_argument("--run-in", type=float, default=60.0, help="excluded seam start, mm")
        p.add_argument("--run-out", type=float, default=10.0, help="excluded seam end, mm")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; one-line errors and exit code 2 on bad input."""
    args = build_parser().parse_args(argv)
    window = StationaryWindowConfig(run_in_mm=args.run_in, run_out_mm=args.run_out)
    try:
        if args.command == "run":
            bags = run_protocol(
                args.out, noise_scale=args.noise_scale, seed=args.seed, quiet=args.quiet
            )
            if args.fit is None:
                return EXIT_OK
            output, plot = args.fit, args.fit.with_suffix(".png")
        else:
            bags, output, plot = args.bags, args.output, args.plot
        fit, sets = fit_bags(bags, window)
        print_fit(fit)
        kappas = zip(fit.set_names, fit.kappa_fit_percent, strict=True)
        params = dataclasses.replace(
            fit.params,
            material="pehd_6082",
            source=f"fpj-sysid fit of {len(sets)} bags (eq. 13 summed NRMSE)",
            fit={f"kappa_fit_{name}_percent": kappa for name, kappa in kappas},
        )
        save_temperature_model(output, params)
        print(f"fpj-sysid: model written to {output}")
        if plot is not None:
            plot_fit(fit, sets, plot)
            print(f"fpj-sysid: plot written to {plot}")
    except (IdentificationError, BagError, BringupError, OSError) as exc:
        print(f"fpj-sysid: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
