"""Benchmark of the temperature MPC step (issue 4). Not a test.

Closed loop of 300 steps on the nominal-model plant with torque noise and run-out. At every
step the QP our core just solved is also solved by (a) OSQP with tight tolerances and
polishing (the reference optimum) and (b) CasADi + qpOASES when CasADi is installed. Prints
median / p99 step times, the ratio to each reference, the largest first-move difference from
the tight solve, and the step time for n_p = 20, 40, 80, 160.

Run: PYTHONPATH=fpj_control python benchmarks/bench_mpc.py
"""

from __future__ import annotations

import time

import numpy as np
import osqp

from fpj_control.core.reference_plant import TemperaturePlant
from fpj_control.core.temperature_controller import (
    TemperatureController,
    TemperatureControllerConfig,
)
from fpj_control.core.temperature_model import TABLE2_PEHD_6082

try:
    import casadi
except ImportError:  # pragma: no cover - optional reference
    casadi = None


def _tight_first_move(mpc, scale: float) -> tuple[float, float]:
    p, q, a, lo, hi = mpc.qp_data()
    solver = osqp.OSQP()
    solver.setup(
        p,
        q,
        a,
        lo,
        hi,
        eps_abs=1e-10,
        eps_rel=1e-10,
        max_iter=200000,
        polishing=True,
        verbose=False,
    )
    t0 = time.perf_counter()
    res = solver.solve(raise_error=False)
    dt = time.perf_counter() - t0
    return float(res.x[mpc.first_move_index][0]) * scale, dt


class _QpOases:
    """CasADi conic interface to qpOASES for the QP structure of ``mpc`` (set up once)."""

    def __init__(self, mpc) -> None:
        p, _, a, _, _ = mpc.qp_data()
        self._solver = casadi.conic(
            "qp",
            "qpoases",
            {"h": casadi.Sparsity.dense(*p.shape), "a": casadi.Sparsity.dense(*a.shape)},
            {"printLevel": "none", "error_on_fail": False},
        )
        self._n = p.shape[0]

    def solve(self, mpc, scale: float) -> tuple[float, float]:
        p, q, a, lo, hi = mpc.qp_data()
        p_dense = p.toarray()
        p_full = p_dense + p_dense.T - np.diag(p_dense.diagonal())
        big = 1e20
        t0 = time.perf_counter()
        sol = self._solver(
            h=p_full, g=q, a=a.toarray(), lba=np.maximum(lo, -big), uba=np.minimum(hi, big)
        )
        dt = time.perf_counter() - t0
        return float(np.array(sol["x"]).ravel()[mpc.first_move_index][0]) * scale, dt


def closed_loop(n_p: int, steps: int, *, references: bool) -> dict[str, list[float]]:
    """Run the loop; returns step times of our core and of the references, move errors."""
    n_c = max(1, n_p // 4)
    cfg = TemperatureControllerConfig(prediction_horizon=n_p, control_horizon=n_c)
    ctl = TemperatureController(cfg)
    plant = TemperaturePlant(
        TABLE2_PEHD_6082,
        speed_rpm=500.0,
        temperature_c=22.0,
        torque_nm=25.0,
        feed_rate_mm_min=450.0,
        runout_amplitude_nm=2.0,
        torque_noise_nm=0.5,
        temperature_noise_c=0.3,
        seed=1,
    )
    qpoases = _QpOases(ctl.mpc) if references and casadi is not None else None
    out: dict[str, list[float]] = {
        "ours": [],
        "ours_osqp": [],
        "tight": [],
        "err_tight": [],
        "qpoases": [],
        "err_qpoases": [],
    }
    samples = plant.advance(0.0, cfg.step_s)
    scale = cfg.acceleration_limit_rpm_s
    for k in range(steps):
        setpoint = 250.0 if k < steps // 2 else 230.0
        t0 = time.perf_counter()
        res = ctl.make_step(
            plant.t_s,
            temperature=samples.temperature,
            torque=samples.torque,
            speed_rpm=plant.speed_rpm,
            feed_rate_mm_min=450.0,
            setpoint_c=setpoint,
        )
        out["ours"].append(time.perf_counter() - t0)
        if res.mpc is not None:
            out["ours_osqp"].append(res.mpc.solve_time_s)
        if references and res.mpc is not None and not res.mpc.fallback:
            raw = float(res.mpc.first_move[0])
            ref, dt = _tight_first_move(ctl.mpc, scale)
            out["tight"].append(dt)
            out["err_tight"].append(abs(raw - ref))
            if qpoases is not None:
                ref_q, dt_q = qpoases.solve(ctl.mpc, scale)
                out["qpoases"].append(dt_q)
                out["err_qpoases"].append(abs(raw - ref_q))
        samples = plant.advance(res.acceleration_rpm_s, cfg.step_s)
    return out


def _ms(values: list[float], q: float) -> float:
    return 1e3 * float(np.percentile(values, q))


def main() -> None:
    """Print the benchmark table."""
    out = closed_loop(80, 300, references=True)
    print("temperature MPC, n_p=80, n_c=20, 300 closed-loop steps (torque noise + run-out)")
    print(
        f"  our full step (filters+KF+MPC): median {_ms(out['ours'], 50):.3f} ms, "
        f"p99 {_ms(out['ours'], 99):.3f} ms"
    )
    print(
        f"  our OSQP update+solve:          median {_ms(out['ours_osqp'], 50):.3f} ms, "
        f"p99 {_ms(out['ours_osqp'], 99):.3f} ms"
    )
    print(
        f"  tight OSQP (eps 1e-10, polish): median {_ms(out['tight'], 50):.3f} ms "
        f"-> ratio ours/tight {np.median(out['ours_osqp']) / np.median(out['tight']):.3f}"
    )
    print(
        f"  max |first move - tight optimum| = {max(out['err_tight']):.4f} 1/min/s, "
        f"median {np.median(out['err_tight']):.2e}"
    )
    goals = (
        ("median OSQP step <= 0.2 ms", _ms(out["ours_osqp"], 50) <= 0.2),
        ("p99 OSQP step <= 1 ms", _ms(out["ours_osqp"], 99) <= 1.0),
        ("first move within 1 rpm/s of the tight optimum", max(out["err_tight"]) <= 1.0),
    )
    for name, met in goals:
        print(f"  goal {name}: {'met' if met else 'NOT met'}")
    if casadi is None:
        print("  CasADi + qpOASES: not installed (pip install casadi) - reference skipped")
    else:
        print(
            f"  CasADi qpOASES (same QP):       median {_ms(out['qpoases'], 50):.3f} ms, "
            f"p99 {_ms(out['qpoases'], 99):.3f} ms -> ratio ours/qpoases "
            f"{np.median(out['ours_osqp']) / np.median(out['qpoases']):.3f}"
        )
        print(f"  max |first move - qpOASES| = {max(out['err_qpoases']):.4f} 1/min/s")
    print("step time vs n_p (n_c = n_p/4), OSQP update+solve:")
    base = None
    for n_p in (20, 40, 80, 160):
        res = closed_loop(n_p, 150, references=False)
        med = _ms(res["ours_osqp"], 50)
        base = base or med
        print(
            f"  n_p={n_p:4d}: median {med:.3f} ms, p99 {_ms(res['ours_osqp'], 99):.3f} ms, "
            f"ratio to n_p=20 {med / base:.2f}"
        )


if __name__ == "__main__":
    main()
