"""Whole-graph speed: real-time factor of lock-step welds in one process (issue 8).

Prints, for the default Fig. 7 weld and for seam lengths 100 / 200 / 400 mm, the sim time, the
wall time and the real-time factor, on both executors; the single-threaded executor is the
baseline measured in the same run (ratio = events / single wall time). Every sample is
recorded as in a normal weld. Then, for the default weld, what a campaign pays per weld
outside the sim loop (graph set-up, the start and end of ``run_weld`` around the weld, the bag
analysis), as a fraction of the weld's own wall time. Not a test: numbers depend on the
machine.

Run: ``source scripts/env.sh && python benchmarks/bench_graph.py``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from fpj_common.jobs import WeldJobSpec
from fpj_recording.bag.analysis import load_weld_series, weld_report
from fpj_recording.bag.reader import WeldBagReader
from fpj_studies.graph import GraphOptions, InProcessGraph


def run(executor: str, seam_length_mm: float, out: Path) -> tuple[float, float]:
    """(sim s, wall s) of one weld."""
    job = WeldJobSpec(seam_length_mm=seam_length_mm, seed=1)
    options = GraphOptions(output_dir=out / f"{executor}-{seam_length_mm:g}", executor=executor)
    with InProcessGraph(options) as graph:
        result = graph.run_weld(job)
    assert result.phase == "DONE", result.message
    return result.sim_time_s, result.wall_time_s


def overhead(out: Path, repeat: int = 3) -> None:
    """Per-weld cost outside the sim loop of the default weld (the median of ``repeat``)."""
    rows: list[tuple[float, float, float, float]] = []
    for k in range(repeat):
        t0 = time.perf_counter()
        graph = InProcessGraph(GraphOptions(output_dir=out / f"overhead-{k}"))
        t1 = time.perf_counter()
        with graph:
            result = graph.run_weld(WeldJobSpec(seed=1))
        t2 = time.perf_counter()
        assert result.bag_path is not None
        with WeldBagReader(result.bag_path) as reader:
            weld_report(load_weld_series(reader))
        t3 = time.perf_counter()
        rows.append((result.wall_time_s, t1 - t0, t2 - t1 - result.wall_time_s, t3 - t2))
    weld, setup, around, analysis = sorted(rows)[len(rows) // 2]
    print(f"per weld outside the sim loop (default weld, {weld:.2f} s wall in the loop):")
    for name, value in (
        ("graph set-up", setup),
        ("run_weld around the weld (discovery, start, bag close)", around),
        ("bag analysis (KPIs)", analysis),
    ):
        print(f"  {name:56s} {value:6.2f} s {value / weld:6.1%}")


def main() -> None:
    out = Path(tempfile.mkdtemp(prefix="fpj-bench-graph-"))
    print(f"{'seam mm':>8} {'executor':>8} {'sim s':>7} {'wall s':>7} {'RTF':>6} {'ratio':>6}")
    for seam in (100.0, 200.0, 400.0):
        base_sim, base_wall = run("single", seam, out)
        sim, wall = run("events", seam, out)
        rtf = base_sim / base_wall
        print(f"{seam:8.0f} {'single':>8} {base_sim:7.1f} {base_wall:7.2f} {rtf:6.1f}")
        print(
            f"{seam:8.0f} {'events':>8} {sim:7.1f} {wall:7.2f} {sim / wall:6.1f} "
            f"{wall / base_wall:6.2f}"
        )
    overhead(out)
    print(f"bags in {out}")


if __name__ == "__main__":
    main()
