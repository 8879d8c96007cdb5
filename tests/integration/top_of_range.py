"""Welds at the top of each material's T_F set-point range: the highest T_F samples.

Run it directly (``python tests/integration/top_of_range.py [--profiles fpj,paper]
[--seeds 1,2,3] [--plant physical|ideal] [--guard-band K] [MATERIAL ...]``, workspace
sourced): one in-process lock-step graph per profile, one 200 mm weld per (material, feed
rate, seed) with T_set = the material's highest set-point, printing the highest TMS sample and
the highest 1 kHz thermocouple reading against the material's T_F limit (docs/control.md,
"T_F limit").
``tests/integration/test_integration_limits.py`` runs :func:`top_of_range_weld` too.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fpj_common.jobs import WeldJobSpec
from fpj_common.materials import get_combination
from fpj_recording.bag.analysis import load_weld_series
from fpj_recording.bag.reader import WeldBagReader
from fpj_studies.graph import GraphOptions, InProcessGraph

#: (material, feed rates): the paper's slowest and fastest per material, and 450 mm/min
CASES = (
    ("pehd_6082", (150.0, 450.0, 750.0)),
    ("pa6gf30_6082", (225.0, 600.0)),
    ("ppscf_2024", (300.0, 450.0)),
)


@dataclass(frozen=True)
class TopWeld:
    """One weld at the top of the range and its highest T_F."""

    material: str
    feed_rate_mm_min: float
    setpoint_c: float
    limit_c: float
    phase: str
    tms_max_c: float
    thermocouple_max_c: float
    guarded_steps: int


def top_of_range_weld(
    graph: InProcessGraph,
    material: str,
    feed_rate_mm_min: float,
    *,
    seam_length_mm: float = 200.0,
    seed: int = 3,
) -> TopWeld:
    """Run one weld at the material's highest set-point; its highest TMS / thermocouple T_F."""
    c = get_combination(material)
    top = c.temperature_setpoint_range_c[1]
    job = WeldJobSpec(
        material=material,
        feed_rate_mm_min=feed_rate_mm_min,
        temperature_setpoint_c=top,
        seam_length_mm=seam_length_mm,
        seed=seed,
        n_start_rpm=200.0 if feed_rate_mm_min < 200.0 else math.nan,  # paper, section 6.1
    )
    run = graph.run_weld(job)
    assert run.bag_path is not None
    with WeldBagReader(run.bag_path) as reader:
        series = load_weld_series(reader)
    return TopWeld(
        material=material,
        feed_rate_mm_min=feed_rate_mm_min,
        setpoint_c=top,
        limit_c=c.tool_temperature_limit_c,
        phase=run.phase,
        tms_max_c=float(np.nanmax(series.tool_temperature_c)),
        thermocouple_max_c=graph.machine.machine.weld_max_thermocouple_c,
        guarded_steps=series.controllers["temperature"].guarded_steps,
    )


def main(argv: list[str]) -> int:
    """Run the cases (or those of the named materials); exit 0 when every weld stays below."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("materials", nargs="*")
    parser.add_argument("--profiles", default="fpj,paper")
    parser.add_argument("--seeds", default="3")
    parser.add_argument("--plant", default="physical", choices=("physical", "ideal"))
    parser.add_argument(
        "--guard-band",
        type=float,
        default=None,
        metavar="K",
        help="the temperature MPC's limit_guard_band_c (default: the node's)",
    )
    args = parser.parse_args(argv)
    cases = [(m, vs) for m, vs in CASES if not args.materials or m in args.materials]
    seeds = [int(s) for s in args.seeds.split(",")]
    ok = True
    for profile in args.profiles.split(","):
        options = GraphOptions(
            output_dir=Path(tempfile.mkdtemp(prefix="fpj-top-")),
            controller_profile=profile,
            machine={"plant_model": args.plant},
            temperature_mpc={}
            if args.guard_band is None
            else {"limit_guard_band_c": args.guard_band},
        )
        with InProcessGraph(options) as g:
            for material, rates in cases:
                for v in rates:
                    for seed in seeds:
                        w = top_of_range_weld(g, material, v, seed=seed)
                        below = max(w.tms_max_c, w.thermocouple_max_c) <= w.limit_c
                        ok &= below and w.phase == "DONE"
                        print(
                            f"{'ok  ' if below else 'OVER'} {profile:<5} {material:<13} "
                            f"v={v:5.0f} seed={seed} T_set={w.setpoint_c:g} "
                            f"limit={w.limit_c:g} {w.phase:<7} "
                            f"max TMS {w.tms_max_c:.2f} "
                            f"max thermocouple {w.thermocouple_max_c:.2f} "
                            f"margin {w.limit_c - max(w.tms_max_c, w.thermocouple_max_c):.2f} K "
                            f"guarded steps {w.guarded_steps}",
                            flush=True,
                        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
