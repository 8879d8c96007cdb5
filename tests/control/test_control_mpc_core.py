"""The generic LTV MPC over OSQP (no temperature specifics)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fpj_control.core.mpc import LtvMpc, MpcConfig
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
    starving = LtvMpc(dataclasses.replace(_config(), max_iter=1))
    res = starving.step(np.array([0.0, 0.0]), A, B, reference=[1.0])
    assert res.fallback and "solver status" in res.reason
    assert res.status_val != 1
    assert res.first_move[0] == 0.0
    res = starving.step(np.zeros(2), A, B, reference=[1.0], safe_input=[-0.5])
    assert res.first_move[0] == -0.5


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
    cfg = _config(eps_abs=1e-4, eps_rel=1e-4)  # loose: the warm start would show otherwise
    used = LtvMpc(cfg)
    x = np.zeros(2)
    for k in range(40):  # a history of other solves (adapted rho, warm start)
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
    assert after_reset.iterations == fresh.iterations
    assert not np.array_equal(
        without_reset.step(x0, A, b1, reference=[0.5]).planned_input, fresh.planned_input
    )
