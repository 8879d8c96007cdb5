"""Benchmark of the temperature MPC step (issue 4). Not a test.

Closed loop of 300 steps (n_p = 80, n_c = 20, dt = 0.1 s) on the nominal-model plant with
torque noise and run-out, driven by our core (:class:`~fpj_control.core.mpc.LtvMpc`, exact
active-set solve). At every step the QP our core just solved is also solved, in the same
run, by

- the previous formulation, OSQP alone on the sparse QP with the core's settings
  (eps 1e-4, one Ruiz pass, ``check_termination`` 5, warm start, ``Ax`` updated only when it
  changed): the baseline of the time ratios (its timing is OSQP's update + solve only, without
  the core's Python around it, which favours the baseline);
- OSQP with tight tolerances and polishing (eps 1e-10): the reference optimum;
- qpOASES through CasADi on the condensed QP (21 variables, dense), when CasADi is installed
  (``pip install casadi``, only for this benchmark).

It prints median / p99 times, the ratios, the largest first-move difference from the tight
solve and from qpOASES, an optimality check of our plan in the sparse QP (its constraint
violation and its cost against the tight solve), and the step time for n_p = 20, 40, 80, 160.

Run: PYTHONPATH=fpj_control python benchmarks/bench_mpc.py
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import osqp

from fpj_control.core.mpc import LtvMpc, MpcResult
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

STEPS = 300
HORIZONS = (20, 40, 80, 160)


class OsqpOnly:
    """The previous formulation: one persistent OSQP solver on the sparse QP, values updated."""

    def __init__(self, mpc: LtvMpc, *, tight: bool = False) -> None:
        """Set up on the QP of ``mpc``'s last step.

        Args:
            mpc: the core whose QP is solved (same matrices, same scaling).
            tight: eps 1e-10 with polishing and no warm start (the reference optimum);
                otherwise the core's own OSQP settings.
        """
        cfg = mpc.config
        p, q, a, lo, hi = mpc.qp_data()
        self._ax = a.data.copy()
        self._solver = osqp.OSQP(algebra="builtin")
        if tight:
            settings = {
                "eps_abs": 1e-10,
                "eps_rel": 1e-10,
                "max_iter": 200000,
                "polishing": True,
                "warm_starting": False,
            }
        else:
            settings = {
                "eps_abs": cfg.eps_abs,
                "eps_rel": cfg.eps_rel,
                "max_iter": cfg.max_iter,
                "polishing": cfg.polish,
                "warm_starting": True,
                **dict(cfg.solver_settings),
            }
        self._solver.setup(p, q, a, lo, hi, verbose=False, **settings)

    def solve(self, mpc: LtvMpc) -> tuple[osqp.interface.OSQP, float]:
        """Solve the QP of ``mpc``'s last step; returns the result and the update+solve time."""
        _, q, a, lo, hi = mpc.qp_data()
        t0 = time.perf_counter()
        if np.array_equal(a.data, self._ax):
            self._solver.update(q=q, l=lo, u=hi)
        else:
            self._solver.update(q=q, l=lo, u=hi, Ax=a.data)
            self._ax = a.data.copy()
        res = self._solver.solve(raise_error=False)
        return res, time.perf_counter() - t0


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the C-level stdout (qpOASES prints a banner on its first solve)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


class QpOases:
    """qpOASES (through CasADi) on the condensed QP, dense, set up once for its sizes."""

    def __init__(self, mpc: LtvMpc) -> None:
        """Create the solver for the sizes of ``mpc``'s condensed QP."""
        h, _, g_rows, _, _ = mpc.condensed_qp_data()
        with _quiet_stdout():
            self._solver = casadi.conic(
                "qp",
                "qpoases",
                {"h": casadi.Sparsity.dense(*h.shape), "a": casadi.Sparsity.dense(*g_rows.shape)},
                {"printLevel": "none", "error_on_fail": False},
            )
            self.solve(mpc)

    def solve(self, mpc: LtvMpc) -> tuple[float, float]:
        """First move (scaled back) and the solve time for ``mpc``'s last condensed QP."""
        h, g, g_rows, lo, hi = mpc.condensed_qp_data()
        big = 1e20
        t0 = time.perf_counter()
        sol = self._solver(h=h, g=g, a=g_rows, lba=np.maximum(lo, -big), uba=np.minimum(hi, big))
        dt = time.perf_counter() - t0
        return float(np.array(sol["x"]).ravel()[0]) * float(mpc.config.input_scale[0]), dt


def plan_vector(mpc: LtvMpc, res: MpcResult) -> np.ndarray:
    """Our plan as the sparse QP's variables ``(x[0..n_p], u[0..n_c-1], s)``, scaled."""
    cfg = mpc.config
    n_c = cfg.control_horizon
    states = (res.predicted_state / cfg.state_scale).ravel()
    blocks = res.planned_input[: n_c - 1]
    blocks = np.vstack((blocks, res.planned_input[-1:]))  # the held last block
    inputs = (blocks / cfg.input_scale).ravel()
    soft = np.isfinite(cfg.soft_output_min) | np.isfinite(cfg.soft_output_max)
    slack = res.slack[soft]
    return np.concatenate((states, inputs, slack))


def sparse_check(mpc: LtvMpc, z: np.ndarray) -> tuple[float, float]:
    """Constraint violation and cost ``1/2 z'Pz + q'z`` of ``z`` in the last sparse QP."""
    p, q, a, lo, hi = mpc.qp_data()
    az = a @ z
    violation = float(np.max(np.maximum(lo - az, 0.0) + np.maximum(az - hi, 0.0)))
    cost = float(0.5 * z @ (p @ z + p.T @ z - p.diagonal() * z) + q @ z)
    return violation, cost


@dataclass
class Loop:
    """What one closed loop measured."""

    ours: list[float] = field(default_factory=list)  # MpcResult.solve_time_s
    full_step: list[float] = field(default_factory=list)  # make_step (filters+KF+MPC)
    baseline: list[float] = field(default_factory=list)  # OSQP only, update+solve
    baseline_iter: list[int] = field(default_factory=list)
    baseline_err: list[float] = field(default_factory=list)  # vs tight, 1/min/s
    tight: list[float] = field(default_factory=list)
    tight_bad: int = 0  # tight solves not "solved" or whose polishing failed
    err_tight: list[float] = field(default_factory=list)  # ours vs tight, 1/min/s
    qpoases: list[float] = field(default_factory=list)
    err_qpoases: list[float] = field(default_factory=list)
    violation: list[float] = field(default_factory=list)  # of our plan in the sparse QP
    cost_gap: list[float] = field(default_factory=list)  # (ours - tight) / (1 + |tight|)
    fallbacks: int = 0
    not_exact: int = 0
    osqp_steps: int = 0  # steps on which our core called OSQP


def closed_loop(n_p: int, steps: int, *, references: bool) -> Loop:
    """Run the loop driven by our core; solve each of its QPs side by side."""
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
    out = Loop()
    baseline: OsqpOnly | None = None
    qpoases: QpOases | None = None
    scale = float(ctl.mpc.config.input_scale[0])
    samples = plant.advance(0.0, cfg.step_s)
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
        out.full_step.append(time.perf_counter() - t0)
        mpc_res = res.mpc
        if mpc_res is None or mpc_res.fallback:
            out.fallbacks += 1
        else:
            out.ours.append(mpc_res.solve_time_s)
            out.not_exact += not mpc_res.exact
            out.osqp_steps += mpc_res.iterations > mpc_res.active_set_iterations
            ours = float(mpc_res.first_move[0])
            if baseline is None:
                baseline = OsqpOnly(ctl.mpc)
            base, dt = baseline.solve(ctl.mpc)
            out.baseline.append(dt)
            out.baseline_iter.append(int(base.info.iter))
            if references:
                tight, dt = OsqpOnly(ctl.mpc, tight=True).solve(ctl.mpc)
                out.tight.append(dt)
                out.tight_bad += tight.info.status_val != osqp.SolverStatus.OSQP_SOLVED or (
                    tight.info.status_polish != 1
                )
                ref = float(tight.x[ctl.mpc.first_move_index][0]) * scale
                out.err_tight.append(abs(ours - ref))
                out.baseline_err.append(
                    abs(float(base.x[ctl.mpc.first_move_index][0]) * scale - ref)
                )
                violation, cost = sparse_check(ctl.mpc, plan_vector(ctl.mpc, mpc_res))
                _, cost_ref = sparse_check(ctl.mpc, tight.x)
                out.violation.append(violation)
                out.cost_gap.append((cost - cost_ref) / (1.0 + abs(cost_ref)))
                if casadi is not None:
                    qpoases = qpoases or QpOases(ctl.mpc)
                    ref_q, dt_q = qpoases.solve(ctl.mpc)
                    out.qpoases.append(dt_q)
                    out.err_qpoases.append(abs(ours - ref_q))
        samples = plant.advance(res.acceleration_rpm_s, cfg.step_s)
    return out


def _ms(values: list[float], q: float) -> float:
    return 1e3 * float(np.percentile(values, q))


def _times(name: str, values: list[float]) -> str:
    return f"  {name:34s} median {_ms(values, 50):7.3f} ms, p99 {_ms(values, 99):7.3f} ms"


def main() -> None:
    """Print the benchmark table."""
    out = closed_loop(80, STEPS, references=True)
    print(f"temperature MPC, n_p=80, n_c=20, {STEPS} closed-loop steps (torque noise + run-out)")
    print(
        f"  our core: {out.fallbacks} fallbacks, {out.not_exact} steps not exact, "
        f"OSQP called on {out.osqp_steps} steps"
    )
    print(_times("our full step (filters+KF+MPC):", out.full_step))
    print(_times("our MPC update+solve:", out.ours))
    print(
        _times("OSQP only (previous formulation):", out.baseline)
        + f", iterations median {np.median(out.baseline_iter):.0f}, max {max(out.baseline_iter)}"
    )
    print(
        f"  -> ratio ours/OSQP-only: median {np.median(out.ours) / np.median(out.baseline):.3f}, "
        f"p99 {np.percentile(out.ours, 99) / np.percentile(out.baseline, 99):.3f}"
    )
    print(
        _times("tight OSQP (eps 1e-10, polish):", out.tight)
        + f" ({out.tight_bad} not solved or not polished)"
    )
    print(f"  -> ratio ours/tight: median {np.median(out.ours) / np.median(out.tight):.3f}")
    print(
        f"  |first move - tight optimum|: ours max {max(out.err_tight):.2e}, "
        f"median {np.median(out.err_tight):.2e} 1/min/s; OSQP only max "
        f"{max(out.baseline_err):.2f}, median {np.median(out.baseline_err):.2e}"
    )
    print(
        f"  our plan in the sparse QP: max violation {max(out.violation):.1e}, "
        f"max relative cost above the tight solve {max(out.cost_gap):.1e}"
    )
    if casadi is None:
        print("  CasADi + qpOASES: not installed (pip install casadi) - reference skipped")
    else:
        print(
            _times("qpOASES, condensed QP (CasADi):", out.qpoases)
            + f" -> ratio ours/qpOASES {np.median(out.ours) / np.median(out.qpoases):.3f}"
        )
        print(f"  max |first move - qpOASES| = {max(out.err_qpoases):.2e} 1/min/s")
    goals = (
        ("median MPC step <= 0.2 ms", _ms(out.ours, 50) <= 0.2),
        ("p99 MPC step <= 1 ms", _ms(out.ours, 99) <= 1.0),
        ("first move within 1 rpm/s of the tight optimum", max(out.err_tight) <= 1.0),
        ("no fallback", out.fallbacks == 0),
    )
    for name, met in goals:
        print(f"  goal {name}: {'met' if met else 'NOT met'}")
    print(
        "step time vs n_p (n_c = n_p/4, 150 steps), MPC update+solve; max |first move - "
        "reference| in 1/min/s (reference: qpOASES if installed, else tight OSQP)"
    )
    base = None
    for n_p in HORIZONS:
        res = closed_loop(n_p, 150, references=True)
        med = _ms(res.ours, 50)
        base = base or med
        err = res.err_qpoases or res.err_tight
        print(
            f"  n_p={n_p:4d}: ours median {med:6.3f} ms, p99 {_ms(res.ours, 99):6.3f} ms "
            f"(x{med / base:.2f} of n_p=20), err {max(err):.0e}, exact on "
            f"{len(res.ours) - res.not_exact}/{len(res.ours)}, OSQP on {res.osqp_steps} | "
            f"OSQP only: median {_ms(res.baseline, 50):6.3f} ms, p99 "
            f"{_ms(res.baseline, 99):6.3f} ms, err {max(res.baseline_err):5.2f} | "
            f"tight OSQP unpolished on {res.tight_bad}"
        )


if __name__ == "__main__":
    main()
