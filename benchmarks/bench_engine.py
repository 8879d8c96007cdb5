"""The weld engine: welds per minute on 1 and 2 Dask workers, and its overhead per weld.

Runs the same K Monte Carlo welds (one Table 4 operating point, K plant draws, ``--no-bags``)
three ways in one run:

1. baseline: one after the other in this process, no engine (``run_weld`` called directly,
   after one warm-up weld);
2. the engine with a local cluster of 1 worker, and 3. of 2 workers, in the order 1, 2, 2, 1
   (the mean of the two runs of each), so that a load that drifts weighs on both alike.

It prints welds per minute of each (without the one-off cluster start, which it prints apart),
the ratio 2 workers / 1 worker (goal ≥ 1.7 on 2 cores), and the engine's overhead per weld: the
engine's wall time per weld on 1 worker minus the weld's own wall time inside the task, as a
fraction of the latter (goal ≤ 5 %). The load average before and after is printed too: other
processes on the machine lower the 2-worker ratio. Not a test: numbers depend on the machine.

Run: ``source scripts/env.sh && python benchmarks/bench_engine.py [--welds K] [--seam-length MM]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from fpj_studies.campaign import campaign_rows
from fpj_studies.engine import EngineOptions, WeldEngine, default_domains, worker_domain
from fpj_studies.montecarlo import WeldSpec, draw_seed, run_weld
from fpj_studies.uncertainty import load_model


def specs(count: int, seam_length_mm: float, out: Path) -> list[WeldSpec]:
    """``count`` welds of T4-v450-T240 with draws 0..count-1."""
    row = next(r for r in campaign_rows(["4"]) if r.name == "T4-v450-T240")
    model = load_model()
    return [
        WeldSpec(row, "fpj", k, draw_seed(0, k), seam_length_mm, model, None) for k in range(count)
    ]


def on_engine(workers: int, welds: list[WeldSpec]) -> tuple[float, float, float]:
    """(cluster start s, wall s of the welds, summed task s) on a local cluster."""
    with WeldEngine(EngineOptions(workers=workers)) as engine:
        # warm the workers (imports) as a long study would have them
        engine.client.run(__import__, "fpj_studies.montecarlo")
        lines, run = engine.map_ordered(run_weld, [(s.key, (s,)) for s in welds])
        assert all(line["phase"] == "DONE" for line in lines), [w["message"] for w in lines]
        return engine.startup_s, run.wall_time_s, run.task_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--welds", type=int, default=8, help="welds per configuration")
    parser.add_argument("--seam-length", type=float, default=120.0, help="seam length, mm")
    args = parser.parse_args()
    out = Path(tempfile.mkdtemp(prefix="fpj-bench-engine-"))
    welds = specs(args.welds, args.seam_length, out)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    domain = worker_domain(default_domains())
    run_weld(welds[0], domain_id=domain)  # warm-up (imports), not counted
    t0 = time.monotonic()
    for spec in welds:
        line = run_weld(spec, domain_id=domain)
        assert line["phase"] == "DONE", line["message"]
    base_wall = time.monotonic() - t0
    # 1, 2, 2, 1 workers: a load that drifts during the run weighs on both alike
    runs = {n: [on_engine(n, welds)] for n in (1, 2)}
    runs[2].append(on_engine(2, welds))
    runs[1].append(on_engine(1, welds))
    start1, wall1, task1 = (sum(x) / 2 for x in zip(*runs[1], strict=True))
    start2, wall2, _task2 = (sum(x) / 2 for x in zip(*runs[2], strict=True))
    k = len(welds)
    rate = {
        name: 60.0 * k / wall for name, wall in (("base", base_wall), ("1", wall1), ("2", wall2))
    }
    print(f"{'configuration':<22} {'welds/min':>9} {'wall s':>7} {'start s':>7} {'s/weld':>7}")
    for name, key, wall, start in (
        ("in-process, no engine", "base", base_wall, None),
        ("engine, 1 worker", "1", wall1, start1),
        ("engine, 2 workers", "2", wall2, start2),
    ):
        started = "-" if start is None else f"{start:.1f}"
        print(f"{name:<22} {rate[key]:9.1f} {wall:7.1f} {started:>7} {wall / k:7.2f}")
    print(f"ratio 2 workers / 1 worker: {rate['2'] / rate['1']:.2f} (goal >= 1.7)")
    overhead = (wall1 - task1) / k
    print(
        f"engine overhead per weld (1 worker): {overhead * 1e3:.0f} ms = "
        f"{100.0 * overhead / (task1 / k):.1f} % of a weld's {task1 / k:.2f} s (goal <= 5 %)"
    )
    print(
        f"engine vs no engine (1 worker): {wall1 / base_wall:.3f}; cluster start amortised over "
        f"500 welds on 2 workers: {1e3 * start2 / 500:.0f} ms per weld"
    )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
