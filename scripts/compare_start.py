"""The start on the simulated machine: the paper profile's dwell and start speed, our gate.

The paper profile's dwell and start speed: docs/sim.md; our profile's temperature-gated feed
start: docs/control.md, "Start sequence".

Usage (in the workspace, ``source scripts/env.sh``)::

    python scripts/compare_start.py

Section 6.1 of the paper reports "a significant initial overshoot" in all experiments, and an
"uncontrolled plunging of the tool" at 150 mm/min with the start speed of 500 1/min. The paper
does not say how long the tool turned at n_start before the feed started (force control from
the placement on, the temperature MPC from the feed start). This script runs the paper profile
through the in-process ROS graph (PE-HD / 6082, seed 0, 200 mm):

- 450 mm/min / 240 degC with the machine's ``dwell_s`` (force near F_set this long before the
  feed) at 1 (the default), 3, 5 and 8 s;
- 150 mm/min / 240 degC with n_start = 500 and 200 1/min (dwell 1 s).

Then our profile (``fpj``) on four campaign rows (seed 0, 200 mm: PE-HD 150 mm/min / 220 degC
and 750 mm/min / 260 degC, PA6-GF30 600 mm/min / 290 degC, PPS-CF 300 mm/min / 300 degC) with
the machine's ``feed_start_band_k`` at 0 (no gate), 20, 50 (the profile's) and 110 K.

Per weld it prints T_F at the feed start, the highest T_F over the first 60 mm (the overshoot
window before the paper's stationary window), the mean and sigma of T_F over 60-190 mm and the
deepest plunge depth (gated: the feed start's time instead). About three minutes.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from fpj_common.jobs import WeldJobSpec
from fpj_recording.bag.analysis import load_weld_series
from fpj_recording.bag.reader import WeldBagReader
from fpj_studies.graph import GraphOptions, InProcessGraph

SETPOINT_C = 240.0
#: (feed rate mm/min, n_start 1/min, dwell s)
CASES = (
    (450.0, 500.0, 1.0),
    (450.0, 500.0, 3.0),
    (450.0, 500.0, 5.0),
    (450.0, 500.0, 8.0),
    (150.0, 500.0, 1.0),
    (150.0, 200.0, 1.0),
)
#: our profile's rows (material, feed rate mm/min, T_set degC) and feed-start bands, K
GATED_ROWS = (
    ("pehd_6082", 150.0, 220.0),
    ("pehd_6082", 750.0, 260.0),
    ("pa6gf30_6082", 600.0, 290.0),
    ("ppscf_2024", 300.0, 300.0),
)
BANDS_K = (0.0, 20.0, 50.0, 110.0)


def _weld(job: WeldJobSpec, profile: str, machine: dict[str, float], out: Path) -> tuple:
    """One weld; its phase, the series and the index of the feed start's first sample."""
    options = GraphOptions(
        output_dir=out,
        domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")),
        controller_profile=profile,
        machine=machine,
    )
    with InProcessGraph(options) as graph:
        run = graph.run_weld(job)
    assert run.bag_path is not None
    with WeldBagReader(run.bag_path) as reader:
        series = load_weld_series(reader)
    x_mm = np.interp(series.tool_temperature_t_s, series.axis_t_s, series.seam_position_mm)
    return run.phase, series, x_mm


def _job(
    weld_id: str,
    material: str,
    feed_mm_min: float,
    setpoint_c: float,
    n_start_rpm: float = math.nan,
) -> WeldJobSpec:
    """A 200 mm job of seed 0 (n_start NaN: the default)."""
    return WeldJobSpec(
        weld_id=weld_id,
        material=material,
        feed_rate_mm_min=feed_mm_min,
        temperature_setpoint_c=setpoint_c,
        n_start_rpm=n_start_rpm,
        seam_length_mm=200.0,
        seed=0,
    )


def _kpis(t_c: np.ndarray, x_mm: np.ndarray, setpoint_c: float) -> str:
    fed = x_mm > 0.01
    start = fed & (x_mm < 60.0)
    window = (x_mm >= 60.0) & (x_mm <= 190.0)
    return (
        f"{t_c[int(np.argmax(fed))]:9.1f} {t_c[start].max() - setpoint_c:+11.1f} "
        f"{t_c[window].mean() - setpoint_c:+9.2f} {t_c[window].std():6.2f}"
    )


def run_case(feed_mm_min: float, n_start_rpm: float, dwell_s: float, out: Path) -> str:
    """One weld of the paper profile; its line of the table."""
    weld_id = f"start-v{feed_mm_min:g}-n{n_start_rpm:g}-d{dwell_s:g}"
    job = _job(weld_id, "pehd_6082", feed_mm_min, SETPOINT_C, n_start_rpm=n_start_rpm)
    phase, series, x_mm = _weld(job, "paper", {"dwell_s": dwell_s}, out)
    return (
        f"{feed_mm_min:6.0f} {n_start_rpm:7.0f} {dwell_s:5.1f} {phase:>7} "
        f"{_kpis(series.tool_temperature_c, x_mm, SETPOINT_C)} "
        f"{series.plunge_depth_mm.max():8.3f}"
    )


def run_gated(
    material: str, feed_mm_min: float, setpoint_c: float, band_k: float, out: Path
) -> str:
    """One weld of our profile with the feed-start band ``band_k``; its line of the table."""
    weld_id = f"gate-{material}-v{feed_mm_min:g}-T{setpoint_c:g}-b{band_k:g}"
    job = _job(weld_id, material, feed_mm_min, setpoint_c)
    phase, series, x_mm = _weld(job, "fpj", {"feed_start_band_k": band_k}, out)
    feed_s = float(series.axis_t_s[int(np.argmax(series.seam_position_mm > 0.01))])
    return (
        f"{material:>13} {feed_mm_min:4.0f} {setpoint_c:4.0f} {band_k:5.0f} {phase:>7} "
        f"{_kpis(series.tool_temperature_c, x_mm, setpoint_c)} {feed_s:7.1f}"
    )


def main() -> int:
    """Print one line per case; 0 on success."""
    out = Path(tempfile.mkdtemp(prefix="fpj-start-"))
    print("paper profile, PE-HD / 6082, T_set 240 degC, seed 0; T_F in degC, errors in K")
    print("v mm/min n_start dwell   phase T_F@feed max-T_set(0-60) mean-T_set  sigma depth mm")
    for feed, n_start, dwell in CASES:
        print(run_case(feed, n_start, dwell, out), flush=True)
    print("our profile (fpj), seed 0; band = feed_start_band_k, feed = the feed start, s")
    print(
        "     material    v T_set  band   phase T_F@feed max-T_set(0-60) mean-T_set  sigma  feed"
    )
    for material, feed, setpoint in GATED_ROWS:
        for band in BANDS_K:
            print(run_gated(material, feed, setpoint, band, out), flush=True)
    print(f"bags in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
