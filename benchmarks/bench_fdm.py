"""Benchmark of the fpj_thermal FDM (issue 6): time and interface error vs a fine reference.

Prints, for PE-HD / EN AW-6082-T6 at T_F = 240 degC and 450 mm/min (t_sim = 3.33 s):
- one full tool pass (graded TR-BDF2, 50 cells per layer),
- one 10 Hz update of the online estimator (all material points in the footprint),
- the paper's explicit Euler (eq. (24)-(25), dt = 1 ms) as the baseline,
against a fine reference (same 50-cell grid, dt = 20 us; and a 200-cell grid, dt = 20 us).
- the online estimator's update at 150 and 450 mm/min with the FDM step compiled (the
  default, ``fdm_kernel``) and in NumPy (the reference it equals bit for bit).
Ratios are against the baseline measured in this run. Not a test.

Run: source scripts/env.sh && python benchmarks/bench_fdm.py
"""

from __future__ import annotations

import time

import numpy as np

from fpj_thermal.core.estimator import ToolPassEstimator
from fpj_thermal.core.fdm import (
    ColumnModel,
    SolverConfig,
    explicit_stability_number,
    paper_explicit_euler,
)
from fpj_thermal.core.materials import preset_stack
from fpj_thermal.core.tool_pass import ToolPassModel, tool_pass_time_s

T_F, FEED = 240.0, 450.0
REF_DT_S = 20e-6


def best_of(fn, repeat: int = 7) -> float:
    """Smallest wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def estimator_update_s(backend: str, feed: float) -> tuple[float, int]:
    """Median wall time of a 10 Hz update over 30 s of a weld at ``feed``; points followed."""
    est = ToolPassEstimator(
        ToolPassModel(preset_stack("pehd_6082"), config=SolverConfig(backend=backend))
    )
    period, k, times, state = 1.0 / 220.0, 0, [], None
    est.update(0.0, 0.0, feed)
    for i in range(1, 300):
        t = 0.1 * i
        n = int(t / period) + 1
        est.add_samples(k * period, period, 240.0 + 5.0 * np.sin(0.3 * np.arange(k, n) * period))
        k = n
        t0 = time.perf_counter()
        state = est.update(t, feed / 60.0 * t, feed)
        times.append(time.perf_counter() - t0)
    assert state is not None
    return float(np.median(times[100:])), state.columns


def main() -> None:
    """Run the benchmark and print the table."""
    t_sim = tool_pass_time_s(FEED)
    stack = preset_stack("pehd_6082")
    ours = ToolPassModel(stack)
    res = ours.run(T_F, t_sim)
    t_pass = best_of(lambda: ours.run(T_F, t_sim))

    print(f"PE-HD / 6082, T_F = {T_F} degC, v = {FEED} mm/min, t_sim = {t_sim:.3f} s")
    print("computing references (dt = 20 us) ...", flush=True)
    refs = {}
    for cells in (50, 200):
        ref_model = ToolPassModel(
            preset_stack("pehd_6082", cells_per_layer=cells),
            first_step_s=REF_DT_S,
            growth=1.0,
            max_step_s=REF_DT_S,
            startup_euler_steps=0,
        )
        t0 = time.perf_counter()
        refs[cells] = ref_model.run(T_F, t_sim)
        print(f"  reference {cells} cells/layer: {time.perf_counter() - t0:.1f} s", flush=True)

    # online estimator: one 10 Hz update with the footprint full of material points
    est = ToolPassEstimator(ours)
    period = 1.0 / 220.0
    est.update(0.0, 0.0, FEED)
    k, upd = 0, []
    state = None
    for i in range(1, int((t_sim + 1.5) / 0.1)):
        t = 0.1 * i
        n = int(t / period) + 1
        est.add_samples(k * period, period, np.full(n - k, T_F))
        k = n
        t0 = time.perf_counter()
        state = est.update(t, FEED / 60.0 * t, FEED)
        if state.pass_complete:
            upd.append(time.perf_counter() - t0)
    assert state is not None

    # the paper's explicit Euler at its settings
    model50 = ColumnModel(stack)
    ratio = explicit_stability_number(model50, model50.initial_state(), 1e-3)
    t0 = time.perf_counter()
    blown = paper_explicit_euler(model50, T_F, t_sim, dt_s=1e-3)
    t_euler = time.perf_counter() - t0
    steps_to_blow = (
        "diverged" if (not np.all(np.isfinite(blown)) or np.abs(blown).max() > 1e6) else "bounded"
    )

    print()
    head = f"{'case':44s} {'time':>10s} {'|dT_J| 50c ref':>15s} {'|dT_J| 200c ref':>16s}"
    print(f"{head} {'|d melt|':>10s}")
    for name, t_run, tj, melt in (
        (
            "full pass, TR-BDF2 graded (ours)",
            t_pass,
            res.joining_temperature_c[0],
            res.melt_layer_thickness_mm[0],
        ),
        (
            f"10 Hz update, {state.columns} points (ours, median)",
            float(np.median(upd)),
            state.joining_temperature_c,
            state.melt_layer_thickness_mm,
        ),
    ):
        print(
            f"{name:44s} {t_run * 1e3:8.2f}ms "
            f"{abs(tj - refs[50].joining_temperature_c[0]):13.4f} K "
            f"{abs(tj - refs[200].joining_temperature_c[0]):14.4f} K "
            f"{abs(melt - refs[200].melt_layer_thickness_mm[0]) * 1e3:7.1f} um"
        )
    print(f"{'10 Hz update, max over the pass':44s} {max(upd) * 1e3:8.2f}ms")
    print(
        f"{'paper explicit Euler, dt=1 ms (baseline)':44s} {t_euler * 1e3:8.2f}ms "
        f"{steps_to_blow} (alpha dt/dz^2 = {ratio:.1f}, max |T| = {np.nanmax(np.abs(blown)):.3g})"
    )
    # explicit Euler at a step it survives (0.45 of the stability limit): the cost of eq. (24)
    dt_ok = 0.45 / ratio * 1e-3
    t0 = time.perf_counter()
    stable = paper_explicit_euler(model50, T_F, t_sim, dt_s=t_sim / round(t_sim / dt_ok))
    t_stable = time.perf_counter() - t0
    tj_stable = float(model50.joint_temperature(stable))
    label = f"paper explicit Euler, dt={dt_ok * 1e6:.1f} us (stable)"
    print(
        f"{label:44s} {t_stable * 1e3:8.2f}ms "
        f"{abs(tj_stable - refs[50].joining_temperature_c[0]):13.4f} K "
        f"{abs(tj_stable - refs[200].joining_temperature_c[0]):14.4f} K"
    )
    print()
    print(f"ratio full pass time, ours / stable explicit Euler: {t_pass / t_stable:.4f}")
    print(
        f"reference T_J (200 cells, 20 us): {refs[200].joining_temperature_c[0]:.4f} degC, "
        f"melt {refs[200].melt_layer_thickness_mm[0]:.4f} mm"
    )
    balance = (res.stored_energy_j_m2[0] - res.heat_in_j_m2[0]) / res.heat_in_j_m2[0]
    print(f"energy balance of our pass: {balance:.2e}")
    print()
    for feed in (150.0, 450.0):
        ref_s, points = estimator_update_s("numpy", feed)
        cmp_s, _ = estimator_update_s("compiled", feed)
        print(
            f"estimator update at {feed:.0f} mm/min ({points} points): numpy {ref_s * 1e3:.2f} ms "
            f"(baseline), compiled {cmp_s * 1e3:.2f} ms, ratio {cmp_s / ref_s:.2f}"
        )


if __name__ == "__main__":
    main()
