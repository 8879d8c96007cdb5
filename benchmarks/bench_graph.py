"""Whole-graph speed: real-time factor of lock-step welds in one process (issue 8).

Prints, for the default Fig. 7 weld and for seam lengths 100 / 200 / 400 mm, the sim time, the
wall time and the real-time factor, on both executors; the single-threaded executor is the
baseline measured in the same run (ratio = events / single wall time). Every sample is
recorded as in a normal weld. Not a test: numbers depend on the machine.

Run: ``source scripts/env.sh && python benchmarks/bench_graph.py``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from fpj_common.jobs import WeldJobSpec
from fpj_studies.graph import GraphOptions, InProcessGraph


def run(executor: str, seam_length_mm: float, out: Path) -> tuple[float, float]:
    """(sim s, wall s) of one weld."""
    job = WeldJobSpec(seam_length_mm=seam_length_mm, seed=1)
    options = GraphOptions(output_dir=out / f"{executor}-{seam_length_mm:g}", executor=executor)
    with InProcessGraph(options) as graph:
        result = graph.run_weld(job)
    assert result.phase == "DONE", result.message
    return result.sim_time_s, result.wall_time_s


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
    print(f"bags in {out}")


if __name__ == "__main__":
    main()
