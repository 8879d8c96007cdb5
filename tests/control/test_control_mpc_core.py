"""The generic LTV MPC (no temperature specifics); its QP solvers: test_control_qp_solver.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from fpj_control.core.mpc import LtvMpc, MpcConfig
from fpj_control.core.qp_solver import DaqpSolver, OsqpSolver
from fpj_control.errors import MpcConfigError

# double integrator: x = [position, velocity], u = acceleration
A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([[0.005], [0.1]])


def _config(**kw: object) -> MpcConfig:
    base = {
        "output_matrix": [[1.0, 0.0]],
        "prediction_horizon": 30,
        "control_horizon": 10,
        "output_weight": 1.0,
        "input_weight": 1e-3,
        "input_rate_weight": 1e-3,
        "input_min": -1.0,
        "input_max": 1.0,
        "eps_abs": 1e-8,
        "eps_rel": 1e-8,
        "max_iter": 20000,
    }
    base.update(kw)
    return MpcConfig(**base)


def test_config_rejects_bad_horizons_and_bounds() -> None:
    with pytest.raises(MpcConfigError, match="n_p must be >= 1"):
        _config(prediction_horizon=0)
    with pytest.raises(MpcConfigError, match="n_c must be in"):
        _config(control_horizon=31)
    with pytest.raises(MpcConfigError, match="crossed"):
        _config(input_min=2.0)
    with pytest.raises(MpcConfigError, match="output_weight"):
        _config(output_weight=-1.0)


def test_tracks_reference_within_input_bounds() -> None:
    mpc = LtvMpc(_config())
    x = np.zeros(2)
    u_prev = np.zeros(1)
    for _ in range(150):
        res = mpc.step(x, A, B, reference=[1.0], previous_input=u_prev)
        assert not res.fallback
        assert -1.0 <= res.first_move[0] <= 1.0
        assert np.all(np.abs(res.planned_input) <= 1.0 + 1e-6)
        x = A @ x + B @ res.first_move
        u_prev = res.first_move
    assert x[0] == pytest.approx(1.0, abs=1e-3)


def test_blocking_and_prediction_consistency() -> None:
    mpc = LtvMpc(_config())
    res = mpc.step(np.zeros(2), A, B, reference=[1.0])
    plan = res.planned_input
    assert plan.shape == (30, 1)
    assert np.all(plan[9:] == plan[9])  # held after n_c
    sim = mpc.simulate(np.zeros(2), A, B, plan)
    np.testing.assert_allclose(res.predicted_state, sim, atol=1e-6)
    np.testing.assert_allclose(res.predicted_output[:, 0], sim[1:, 0], atol=1e-6)


def test_matches_unconstrained_least_squares() -> None:
    cfg = _config(input_min=-np.inf, input_max=np.inf, control_horizon=30)
    mpc = LtvMpc(cfg)
    x0 = np.array([0.3, -0.2])
    res = mpc.step(x0, A, B, reference=[1.0])
    # dense reference solution of the same cost
    n = 30
    gam = np.zeros((n, n))
    phi = np.zeros((n, 2))
    ak = np.eye(2)
    for k in range(n):
        ak = A @ ak
        phi[k] = ak[0]
        for j in range(k + 1):
            gam[k, j] = (np.linalg.matrix_power(A, k - j) @ B)[0, 0]
    d = np.eye(n) - np.eye(n, k=-1)
    h = gam.T @ gam + 1e-3 * np.eye(n) + 1e-3 * d.T @ d
    g = gam.T @ (phi @ x0 - 1.0)
    u = np.linalg.solve(h, -g)
    np.testing.assert_allclose(res.planned_input[:, 0], u, atol=1e-5)
    cost = np.sum((gam @ u + phi @ x0 - 1.0) ** 2) + 1e-3 * u @ u + 1e-3 * np.sum((d @ u) ** 2)
    assert res.cost == pytest.approx(cost, rel=1e-5)


def test_soft_output_bound_keeps_qp_feasible() -> None:
    # position must stay <= 0.5 (soft) but starts at 0.8 moving up: hard bounds are infeasible
    cfg = _config(soft_output_max=0.5, soft_weight_linear=100.0, soft_weight_quadratic=100.0)
    mpc = LtvMpc(cfg)
    res = mpc.step(np.array([0.8, 0.5]), A, B, reference=[0.0])
    assert not res.fallback
    assert res.slack[0] > 0.0
    assert res.first_move[0] == pytest.approx(-1.0, abs=1e-4)
    hard = LtvMpc(_config(output_max=0.5))
    res_hard = hard.step(np.array([0.8, 0.5]), A, B, reference=[0.0])
    assert res_hard.fallback
    assert res_hard.first_move[0] == 0.0


def test_time_varying_and_affine_terms_are_used() -> None:
    mpc = LtvMpc(_config(input_min=-np.inf, input_max=np.inf))
    a_stages = np.repeat(A[None], 30, axis=0)
    w = np.array([0.0, 0.01])
    res = mpc.step(np.zeros(2), a_stages, B, reference=[0.0], affine=w)
    sim = mpc.simulate(np.zeros(2), a_stages, B, res.planned_input, affine=w)
    np.testing.assert_allclose(res.predicted_state, sim, atol=1e-6)
    # the controller counteracts the constant push
    assert res.first_move[0] < 0.0


def test_nonfinite_data_and_solver_failure_give_safe_move() -> None:
    mpc = LtvMpc(_config(safe_input=0.25))
    res = mpc.step(np.array([np.nan, 0.0]), A, B, reference=[1.0])
    assert res.fallback and "x0" in res.reason
    assert res.first_move[0] == 0.25
    starving = LtvMpc(dataclasses.replace(_config(), max_iter=1, qp_iter_limit=1))
    res = starving.step(np.array([0.0, 0.0]), A, B, reference=[1.0])
    assert res.fallback and "solver status" in res.reason
    assert res.status_val != 1
    assert res.first_move[0] == 0.0
    res = starving.step(np.zeros(2), A, B, reference=[1.0], safe_input=[-0.5])
    assert res.first_move[0] == -0.5


def test_finite_data_beyond_the_float_range_over_the_horizon_give_safe_move() -> None:
    """A diverged state estimate (finite, 1e106) makes a QP no solver takes: the safe move."""
    mpc = LtvMpc(_config(safe_input=0.25))
    res = mpc.step(np.array([1e106, -1e108]), A, B, reference=[1.0])
    assert res.fallback and "unusable QP" in res.reason
    assert res.first_move[0] == 0.25
    # an unstable model grows a sane state beyond any datum a solver takes over the horizon
    res = mpc.step(np.array([1.0, 0.0]), 1e5 * np.eye(2), B, reference=[1.0])
    assert res.fallback and "unusable QP" in res.reason
    # and the next sane step solves again
    res = mpc.step(np.array([0.0, 0.0]), A, B, reference=[1.0])
    assert not res.fallback


def test_scaling_does_not_change_the_solution() -> None:
    x0 = np.array([0.2, 0.1])
    plain = LtvMpc(_config()).step(x0, A, B, reference=[1.0])
    scaled = LtvMpc(_config(state_scale=[10.0, 0.1], input_scale=0.5, output_scale=3.0)).step(
        x0, A, B, reference=[1.0]
    )
    np.testing.assert_allclose(plain.planned_input, scaled.planned_input, atol=1e-5)
    assert plain.cost == pytest.approx(scaled.cost, rel=1e-5)


def test_reset_makes_a_solve_independent_of_the_solves_before() -> None:
    """After reset() the same data give the same solution, bit for bit, as a fresh solver."""
    cfg = _config(soft_output_max=0.9, input_rate_max=0.3)
    used = LtvMpc(cfg)
    x = np.zeros(2)
    for k in range(40):  # a history of other solves (warm starts, cached models)
        res = used.step(x, A, B * (1.0 + 0.01 * k), reference=[1.0 + 0.1 * k])
        x = A @ x + B @ res.first_move
    x0, b1 = np.array([0.3, -0.2]), B * 1.3
    used.reset()
    after_reset = used.step(x0, A, b1, reference=[0.5])
    fresh = LtvMpc(cfg).step(x0, A, b1, reference=[0.5])
    without_reset = LtvMpc(cfg)
    for _ in range(40):
        without_reset.step(np.zeros(2), A, B, reference=[2.0])
    np.testing.assert_array_equal(after_reset.planned_input, fresh.planned_input)
    np.testing.assert_array_equal(after_reset.predicted_state, fresh.predicted_state)
    assert after_reset.iterations == fresh.iterations
    assert after_reset.exact and fresh.exact
    history = without_reset.step(x0, A, b1, reference=[0.5])  # warm: another path, same optimum
    np.testing.assert_allclose(history.planned_input, fresh.planned_input, atol=1e-9)


# OSQP only solves the steps DAQP does not: loose OSQP tolerances suffice
LOOSE = {"eps_abs": 1e-4, "eps_rel": 1e-4}


#: iteration limit of the tight OSQP reference
TIGHT_MAX_ITER = 200000


def _tight(cfg: MpcConfig) -> LtvMpc:
    """``cfg`` solved by OSQP alone to 1e-10 with polishing (an independent reference)."""
    tight = OsqpSolver(
        eps_abs=1e-10, eps_rel=1e-10, max_iter=TIGHT_MAX_ITER, polishing=True, warm_starting=False
    )
    return LtvMpc(cfg, solver=tight)


def _constrained_steps(mpc: LtvMpc, steps: int, shadow: LtvMpc | None = None) -> tuple:
    """A set-point run with saturated inputs, the soft bound active and a set-point step.

    Returns the results of ``mpc`` (which drives the loop) and of ``shadow`` (the same QPs).
    """
    results, shadowed = [], []
    x = np.zeros(2)
    u_prev = np.zeros(1)
    for k in range(steps):
        ref = 1.0 if k < steps // 2 else 0.2
        res = mpc.step(x, A, B, reference=[ref], previous_input=u_prev)
        results.append(res)
        if shadow is not None:
            shadowed.append(shadow.step(x, A, B, reference=[ref], previous_input=u_prev))
        x = A @ x + B @ res.first_move
        u_prev = res.first_move
    return results, shadowed


def _slsqp_plan(mpc: LtvMpc) -> np.ndarray:
    """The planned input blocks of ``mpc``'s last sparse QP, solved by SciPy's SLSQP."""
    p, q, a, lo, hi = mpc.qp_data()
    p_full = (p + p.T - sp.diags(p.diagonal())).toarray()
    a_dense = a.toarray()
    eq = lo == hi
    low = ~eq & np.isfinite(lo)
    high = ~eq & np.isfinite(hi)
    constraints = [
        {"type": "eq", "fun": lambda z: a_dense[eq] @ z - lo[eq], "jac": lambda z: a_dense[eq]},
        {
            "type": "ineq",
            "fun": lambda z: np.concatenate(
                (a_dense[low] @ z - lo[low], hi[high] - a_dense[high] @ z)
            ),
            "jac": lambda z: np.vstack((a_dense[low], -a_dense[high])),
        },
    ]
    sol = minimize(
        lambda z: 0.5 * z @ p_full @ z + q @ z,
        np.zeros(q.size),
        jac=lambda z: p_full @ z + q,
        constraints=constraints,
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 1000},
    )
    cfg = mpc.config
    n_uv = cfg.control_horizon * cfg.n_inputs
    start = mpc.first_move_index.start
    return sol.x[start : start + n_uv] * np.tile(cfg.input_scale, cfg.control_horizon)


def test_daqp_solution_is_the_exact_optimum_without_osqp() -> None:
    cfg = _config(soft_output_max=0.9, soft_weight_linear=10.0, input_rate_max=0.3, **LOOSE)
    mpc = LtvMpc(cfg)
    results, reference = _constrained_steps(mpc, 40, shadow=_tight(cfg))
    assert all(r.exact and not r.fallback and r.solver == "daqp" for r in results)
    assert all(r.iterations == r.active_set_iterations for r in results)  # OSQP never ran
    assert any(r.active_set_iterations > 1 for r in results[1:])  # the active set changed
    assert any(np.any(np.abs(r.planned_input) >= 1.0 - 1e-12) for r in results)  # saturated
    stalled = []
    for k, (res, ref) in enumerate(zip(results, reference, strict=True)):  # tight OSQP
        assert not ref.fallback
        if ref.iterations >= TIGHT_MAX_ITER:  # OSQP's ADMM stalled: SciPy's SLSQP instead
            stalled.append(k)
            continue
        np.testing.assert_allclose(res.planned_input, ref.planned_input, atol=1e-6)
        assert res.cost == pytest.approx(ref.cost, rel=1e-8, abs=1e-10)
    assert len(stalled) <= 2  # the OSQP reference is there on almost every step
    replay = LtvMpc(cfg)  # the same run again, to hand each stalled step's QP to SLSQP
    x, u_prev = np.zeros(2), np.zeros(1)
    n_uv = cfg.control_horizon * cfg.n_inputs  # the free moves (held after n_c)
    for k, res in enumerate(results[: max(stalled, default=-1) + 1]):
        ref_value = 1.0 if k < len(results) // 2 else 0.2
        again = replay.step(x, A, B, reference=[ref_value], previous_input=u_prev)
        np.testing.assert_array_equal(again.planned_input, res.planned_input)
        if k in stalled:
            plan = res.planned_input.ravel()[:n_uv]
            np.testing.assert_allclose(_slsqp_plan(replay), plan, atol=1e-6)
        x, u_prev = A @ x + B @ again.first_move, again.first_move


def test_constant_and_per_stage_models_condense_alike() -> None:
    """The doubling of a constant model and the stage recursion give the same plan."""
    cfg = _config(input_rate_max=0.5, soft_output_max=0.8, **LOOSE)
    w = np.array([0.001, -0.002])
    x0 = np.array([0.1, 0.3])
    lti = LtvMpc(cfg).step(x0, A, B, reference=[1.0], affine=w)
    ltv = LtvMpc(cfg).step(
        x0,
        np.repeat(A[None], 30, axis=0),
        np.repeat(B[None], 30, axis=0),
        reference=[1.0],
        affine=np.repeat(w[None], 30, axis=0),
    )
    assert lti.exact and ltv.exact
    np.testing.assert_allclose(lti.planned_input, ltv.planned_input, atol=1e-10)
    np.testing.assert_allclose(lti.predicted_state, ltv.predicted_state, atol=1e-10)
    sim = LtvMpc(cfg).simulate(x0, A, B, lti.planned_input, affine=w)
    np.testing.assert_allclose(lti.predicted_state, sim, atol=1e-10)


def test_time_varying_model_with_rate_bounds_matches_a_tight_reference() -> None:
    cfg = _config(input_rate_max=0.2, input_rate_min=-0.2, soft_output_max=0.7, **LOOSE)
    a_stages = np.array([A * (1.0 - 0.002 * k) for k in range(30)])
    b_stages = np.array([B * (1.0 + 0.01 * k) for k in range(30)])
    x0 = np.array([0.0, 0.4])
    mpc = LtvMpc(cfg)
    res = mpc.step(x0, a_stages, b_stages, reference=[1.0], previous_input=[0.1])
    assert res.exact  # (OSQP alone does not reach 1e-8 on this QP in 200000 iterations)
    np.testing.assert_allclose(res.planned_input[:10, 0], _slsqp_plan(mpc), atol=1e-7)
    assert np.all(np.abs(np.diff(res.planned_input[:10, 0], prepend=0.1)) <= 0.2 + 1e-9)
    sim = LtvMpc(cfg).simulate(x0, a_stages, b_stages, res.planned_input)
    np.testing.assert_allclose(res.predicted_state, sim, atol=1e-10)


def test_a_failed_daqp_solve_falls_back_to_osqp() -> None:
    """With two DAQP iterations allowed, changes of the active set go through OSQP."""
    exact_cfg = _config(soft_output_max=0.9, soft_weight_linear=10.0, **LOOSE)
    results, reference = _constrained_steps(
        LtvMpc(dataclasses.replace(exact_cfg, qp_iter_limit=2)), 60, shadow=LtvMpc(exact_cfg)
    )
    assert not any(r.fallback for r in results)
    osqp_steps = [r for r in results if r.solver == "osqp"]
    assert len(osqp_steps) > 1  # every step whose active set changed
    assert not any(r.exact for r in osqp_steps)  # OSQP's (eps 1e-4) solutions
    assert any(r.exact for r in results)  # unchanged active sets: DAQP's warm start holds
    for res, ref in zip(results, reference, strict=True):  # OSQP's accuracy at eps 1e-4
        assert ref.exact
        assert res.cost == pytest.approx(ref.cost, rel=1e-2)
        np.testing.assert_allclose(res.first_move, ref.first_move, atol=0.05)


def test_condensed_qp_has_the_same_optimum_as_the_sparse_qp() -> None:
    mpc = LtvMpc(_config(soft_output_max=0.9, soft_weight_linear=10.0))
    assert mpc.condensed_qp_data() is None  # no step yet
    res = mpc.step(np.array([0.0, 0.5]), A, B, reference=[1.0])
    hessian, gradient, rows, lower, upper = mpc.condensed_qp_data()
    sol = DaqpSolver().solve(hessian, gradient, rows, lower, upper)
    assert sol.status.solved
    assert sol.x[0] * mpc.config.input_scale[0] == pytest.approx(res.first_move[0], abs=1e-12)
    np.testing.assert_allclose(res.planned_input[:10, 0], _slsqp_plan(mpc), atol=1e-6)
