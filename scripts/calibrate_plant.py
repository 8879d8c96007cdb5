"""Calibrate the physical plant once: its thermal network and its process disturbances.

Usage (in the workspace, ``source scripts/env.sh``)::

    python scripts/calibrate_plant.py                     # thermal network, print targets
    python scripts/calibrate_plant.py --tip-lag-s 1.0     # the same with another sensor lag
    python scripts/calibrate_plant.py --friction-velocity-coeff 0.6 --friction-reference-rpm 150
    python scripts/calibrate_plant.py --disturbances DIR  # friction variation, tool run-out
    python scripts/calibrate_plant.py --disturbances DIR --friction-correlation-mm 5
    python scripts/calibrate_plant.py --disturbances DIR --friction-temperature-scale-k 150
    python scripts/calibrate_plant.py --table3-weight 3 --rounds 3 --max-evaluations 60
        # Table 3 in the objective too, Table 2 as a band (docs/sim.md, Result)
    python scripts/calibrate_plant.py --derive            # derive the other rows again only
    python scripts/calibrate_plant.py --disturbances DIR --materials pa6gf30_6082,ppscf_2024
    python scripts/calibrate_plant.py --check             # only print the targets as they are
    python scripts/calibrate_plant.py --check --friction-velocity-coeff 0.7   # what if: the
        # targets with another fixed physical parameter on every row, nothing recalibrated

The thermal network of PE-HD / EN AW-6082-T6 is adjusted until the eq. (7) fit of the
simulated Table 1 protocol returns Table 2 (``fpj_studies.plant_calibration``); the two
other material combinations are derived from it by their layer properties. Written to
``fpj_sim/fpj_sim/core/plant_table.py`` (``THERMAL_ROWS``). ``--disturbances`` scales each
combination's friction variation by the paper / simulated sigma_TF of its rows (paper
profile, ``fpj-campaign``) and writes the material database's process disturbances,
``src/fpj_common/fpj_common/process_disturbances.py``; it scales the tool's run-out by the
paper / simulated sigma_Fa over every row (``TOOL_RUNOUT_MM`` and the node YAMLs).
Deterministic: seed 1 like ``fpj-sysid run`` (seed 0 for the campaigns, like
``fpj-campaign``).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from fpj_common.materials import get_combination
from fpj_control.core.sysid import TABLE3_KAPPA_FIT_PERCENT
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.plant import PlantParams
from fpj_sim.core.plant_table import PLANT_TABLE, TOOL_RUNOUT_MM
from fpj_studies.campaign import compare, write_tables
from fpj_studies.plant_calibration import (
    calibrate_thermal,
    campaign_sigma_ratios,
    derive_row,
    identify,
    reachability,
    reachability_lines,
    runout_factor,
    scale_friction_variation,
    set_friction_correlation,
    set_friction_temperature_scale,
    summary,
    table2_steady_offsets,
    write_disturbances,
    write_runout,
    write_table,
)
from fpj_tools.argtypes import float_above

ROOT = Path(__file__).resolve().parent.parent
TABLE_PATH = ROOT / "fpj_sim" / "fpj_sim" / "core" / "plant_table.py"
DISTURBANCE_PATH = ROOT / "src" / "fpj_common" / "fpj_common" / "process_disturbances.py"
NODE_CONFIGS = sorted((ROOT / "fpj_sim" / "config").glob("*.yaml"))
REFERENCE = "pehd_6082"


def with_fixed_inputs(params: PlantParams, args: argparse.Namespace) -> PlantParams:
    """``params`` with the fixed physical parameters given on the command line."""
    if args.tip_lag_s is not None:
        params = replace(params, tip_lag_s=args.tip_lag_s)
    if args.friction_velocity_coeff is not None:
        params = replace(params, friction_velocity_coeff_s_m=args.friction_velocity_coeff)
    if args.friction_reference_rpm is not None:
        params = replace(params, friction_reference_speed_rpm=args.friction_reference_rpm)
    return params


def main(argv: list[str] | None = None) -> int:
    """Run the calibration (or only the check); 0 when every target is met."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only print the targets")
    parser.add_argument(
        "--disturbances",
        type=Path,
        default=None,
        metavar="DIR",
        help="calibrate the friction variation per material on Tables 4-6 with the paper "
        "profile (fpj-campaign into DIR), instead of the thermal network",
    )
    parser.add_argument(
        "--friction-correlation-mm",
        type=float_above(0.0, unit="mm"),
        default=None,
        metavar="MM",
        help="with --disturbances: set the correlation length of every combination's friction "
        "variation (one number, docs/sim.md) before the pass; default: the database's",
    )
    parser.add_argument(
        "--friction-temperature-scale-k",
        type=float_above(0.0, inclusive=True, unit="K"),
        default=None,
        metavar="K",
        help="with --disturbances: set T_e, the zone temperature over which every "
        "combination's friction variation grows by e (one number, docs/sim.md; 0 = none) "
        "before the pass; default: the database's",
    )
    parser.add_argument(
        "--derive",
        action="store_true",
        help="only derive the other combinations' rows again from the committed PE-HD / 6082 "
        "row (after a change to the derivation, derive_row), nothing refitted",
    )
    parser.add_argument(
        "--materials",
        default=None,
        metavar="A,B",
        help="with --disturbances: scale the friction variation of these combinations only "
        "and keep the tool's run-out (default: every combination and the run-out)",
    )
    parser.add_argument("--max-evaluations", type=int, default=40, help="per round")
    parser.add_argument(
        "--table3-weight",
        type=float_above(0.0, inclusive=True),
        default=0.0,
        metavar="W",
        help="also fit the network so that Table 2 itself describes the simulated protocol "
        "with Table 3's kappa_fit (weight of its NRMSE excess per set; Table 2 then a band "
        "of 8 %%; 0 = Table 2 only, the committed calibration; docs/sim.md)",
    )
    parser.add_argument("--rounds", type=int, default=2, help="record / surrogate-fit rounds")
    parser.add_argument(
        "--tip-lag-s",
        type=float_above(0.0, unit="s"),
        default=None,
        help="set the thermocouple's lag behind the tool face (a fixed physical parameter, "
        "docs/sim.md) before calibrating the network (with --check: on every row, what if); "
        "default: the table's",
    )
    parser.add_argument(
        "--friction-velocity-coeff",
        type=float_above(0.0, inclusive=True),
        default=None,
        metavar="S_PER_M",
        help="set lambda_v of the friction law's velocity factor (a fixed physical parameter, "
        "docs/sim.md) before calibrating the network (with --check: on every row, what if); "
        "default: the table's",
    )
    parser.add_argument(
        "--friction-reference-rpm",
        type=float_above(0.0, unit="1/min"),
        default=None,
        metavar="RPM",
        help="set the speed at which the velocity factor is 1; default: the table's",
    )
    args = parser.parse_args(argv)
    rows = dict(PLANT_TABLE)
    chosen = None if args.materials is None else set(args.materials.split(","))
    if chosen is not None and not chosen <= set(rows):
        unknown = ", ".join(sorted(chosen - set(rows)))
        parser.error(f"--materials: unknown combination(s) {unknown}")
    if args.check:
        # what if: the targets with the fixed physical parameters given, on every row, not
        # recalibrated, nothing written
        rows = {m: with_fixed_inputs(p, args) for m, p in rows.items()}
    if args.disturbances is not None:
        for stage in ("before", "after"):
            (args.disturbances / stage).mkdir(parents=True, exist_ok=True)
        current = {m: get_combination(m).process_disturbances for m in rows}
        for value, setter, what in (
            (args.friction_correlation_mm, set_friction_correlation, "correlation {:g} mm"),
            (
                args.friction_temperature_scale_k,
                set_friction_temperature_scale,
                "temperature scale {:g} K",
            ),
        ):
            if value is not None:  # one number for every combination, before the pass
                current = setter(current, value)
                write_disturbances(DISTURBANCE_PATH, current)
                print(f"friction {what.format(value)}: wrote {DISTURBANCE_PATH}")
        factors, before = campaign_sigma_ratios(args.disturbances / "before")
        print("paper / simulated sigma_TF (geometric mean per material):", factors)
        if chosen is not None:
            factors = {m: f for m, f in factors.items() if m in chosen}
        scaled = scale_friction_variation(current, factors)
        write_disturbances(DISTURBANCE_PATH, scaled)
        print(f"wrote {DISTURBANCE_PATH}")
        factor = runout_factor(before)
        runout_mm = TOOL_RUNOUT_MM * factor
        print(f"paper / simulated sigma_Fa (geometric mean, all rows): {factor:.4f}")
        if chosen is None:
            write_runout(TABLE_PATH, NODE_CONFIGS, runout_mm)
            print(f"tool run-out {TOOL_RUNOUT_MM:.4f} -> {runout_mm:.4f} mm: wrote {TABLE_PATH}")
        else:
            print(f"tool run-out kept at {TOOL_RUNOUT_MM:.4f} mm (--materials)")
        rows = {m: p.with_disturbances(scaled[m]) for m, p in rows.items()}
        after, results = campaign_sigma_ratios(args.disturbances / "after")
        print("after: paper / simulated sigma_TF:", after)
        print(compare(results))
        markdown, csv_path = write_tables(results, args.disturbances / "after")
        print(f"wrote {markdown} and {csv_path}")
    elif not args.check:
        if args.derive:
            best = rows[REFERENCE]
        else:
            print("calibrating the PE-HD / 6082 thermal network against Table 2 ...", flush=True)
            start = with_fixed_inputs(rows[REFERENCE], args)
            best, _ = calibrate_thermal(
                start,
                max_evaluations=args.max_evaluations,
                rounds=args.rounds,
                table3_weight=args.table3_weight,
            )
        rows[REFERENCE] = best
        for name in PLANT_TABLE:
            if name != REFERENCE:
                derived = derive_row(best, REFERENCE, name)
                rows[name] = derived.with_disturbances(get_combination(name).process_disturbances)
        write_table(TABLE_PATH, rows, "")
        print(f"wrote {TABLE_PATH}")
    fit = identify(MachineConfig(plant_params=rows[REFERENCE]))
    print("\n".join(summary(fit)))
    reach = reachability(rows)
    print("\n".join(reachability_lines(reach)))
    offsets = table2_steady_offsets(rows[REFERENCE])
    print("Table 2's steady T_F minus T_set at the plant's steady speed and torque, Table 4:")
    print("  " + ", ".join(f"{v:.0f}/{t:.0f} {d:+.1f} K" for v, t, d in offsets))
    ok_fit = all(abs(e) <= 0.10 for e in fit.relative_errors) and all(
        80.0 <= k <= 97.0 for k in fit.fit.kappa_fit_percent
    )
    ok_reach = all(150.0 <= n <= 1200.0 for *_, n in reach)
    reference = fit.reference.kappa_fit_percent
    ok_table3 = min(reference) >= min(TABLE3_KAPPA_FIT_PERCENT) - 5.0
    print(
        f"targets: sysid {'met' if ok_fit else 'MISSED'}, reachability "
        f"{'met' if ok_reach else 'MISSED'}; not a target: Table 2 on the protocol "
        f"{min(reference):.1f}-{max(reference):.1f} % against Table 3's "
        f"{min(TABLE3_KAPPA_FIT_PERCENT):.1f}-{max(TABLE3_KAPPA_FIT_PERCENT):.1f} % "
        f"({'within' if ok_table3 else 'MISSED by more than'} 5 points)"
    )
    return 0 if ok_fit and ok_reach else 1


if __name__ == "__main__":
    sys.exit(main())
