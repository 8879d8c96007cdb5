"""``fpj-faults``: the fault campaign — full welds with one fault each, checked for safety.

Runs the chosen cases one after the other (each its own in-process graph), prints a line per
case and the console table, and writes ``faults.md`` / ``faults.csv`` to the output folder.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from fpj_control.core.profiles import CONTROLLER_PROFILES, DEFAULT_PROFILE
from fpj_recording.bag.recording import output_dir_problem
from fpj_studies.faults.cases import CASES, QUICK, get_case
from fpj_studies.faults.errors import FaultCaseError
from fpj_studies.faults.report import format_console, write_outputs
from fpj_studies.faults.runner import run_case


def build_parser() -> argparse.ArgumentParser:
    """Options of ``fpj-faults``."""
    parser = argparse.ArgumentParser(prog="fpj-faults", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"only the quick tier ({len(QUICK)})")
    parser.add_argument("--case", action="append", default=[], help="run only these cases")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--seam-length", type=float, default=None, help="mm (200; quick 100)")
    parser.add_argument("--output", type=Path, default=None, help="default runs/faults-<UTC>")
    parser.add_argument(
        "--controller-profile",
        choices=CONTROLLER_PROFILES,
        default=DEFAULT_PROFILE,
        help="both MPCs: fpj (ours) or paper (docs/control.md)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the campaign; exit 0 when every case is ok, 1 otherwise, 2 on bad options."""
    args = build_parser().parse_args(argv)
    try:
        cases = [get_case(n) for n in args.case] if args.case else list(CASES)
    except FaultCaseError as exc:
        print(f"fpj-faults: error: {exc}", file=sys.stderr)
        return 2
    if args.quick:
        cases = [c for c in cases if c.quick]
    if args.list:
        for c in cases:
            print(f"{c.item:>2} {c.name:<28} {'quick ' if c.quick else '      '}{c.fault}")
        return 0
    seam = args.seam_length or (100.0 if args.quick else 200.0)
    output = args.output or Path("runs") / time.strftime("faults-%Y%m%dT%H%M%SZ", time.gmtime())
    if problem := output_dir_problem(output):
        print(f"fpj-faults: error: {problem}", file=sys.stderr)  # before the first case
        return 2
    results = []
    t0 = time.monotonic()
    for case in cases:
        result = run_case(
            case,
            output / case.name,
            seam_length_mm=seam,
            controller_profile=args.controller_profile,
        )
        results.append(result)
        state = "ok" if result.ok else "FAIL"
        print(f"fpj-faults: {case.name:<28} {state:<4} {result.wall_time_s:5.1f} s", flush=True)
    md, csv_path = write_outputs(results, output)
    print(format_console(results))
    print(
        f"fpj-faults: {sum(r.ok for r in results)}/{len(results)} ok in "
        f"{time.monotonic() - t0:.0f} s; tables {md} and {csv_path}"
    )
    return 0 if all(r.ok for r in results) else 1
