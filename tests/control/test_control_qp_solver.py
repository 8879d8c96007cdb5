"""The QP solver seam (core/qp_solver.py): DAQP and OSQP against independent references."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from fpj_control.core.qp_solver import DaqpSolver, OsqpSolver, QpSolver, QpStatus

INF = np.inf

# min (v0 - 2)^2 + (v1 - 2)^2 s.t. v0 + v1 <= 1, v0 <= 0.2, v1 >= 0:
# optimum (0.2, 0.8), multipliers 2.4 and 1.2 on the first two rows (analytic)
H = 2.0 * np.eye(2)
G = np.array([-4.0, -4.0])
ROWS = np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
LOWER = np.array([-INF, -INF, 0.0])
UPPER = np.array([1.0, 0.2, INF])


def _tight_osqp() -> OsqpSolver:
    return OsqpSolver(
        eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True, warm_starting=False
    )


def _slsqp(h, g, rows, lower, upper) -> np.ndarray:
    """SciPy's SLSQP on the same QP (an independent reference)."""
    lo, hi = np.isfinite(lower), np.isfinite(upper)
    cons = {
        "type": "ineq",
        "fun": lambda v: np.concatenate((rows[lo] @ v - lower[lo], upper[hi] - rows[hi] @ v)),
        "jac": lambda v: np.vstack((rows[lo], -rows[hi])),
    }
    sol = minimize(
        lambda v: 0.5 * v @ h @ v + g @ v,
        np.zeros(g.size),
        jac=lambda v: h @ v + g,
        constraints=[cons],
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 1000},
    )
    assert sol.success
    return sol.x


@pytest.mark.parametrize("make", [DaqpSolver, _tight_osqp])
def test_small_qp_matches_the_analytic_optimum(make) -> None:
    solver: QpSolver = make()
    sol = solver.solve(H, G, ROWS, LOWER, UPPER)
    assert sol.status is QpStatus.OPTIMAL and sol.status.solved
    np.testing.assert_allclose(sol.x, [0.2, 0.8], atol=1e-8)
    np.testing.assert_allclose(sol.multipliers, [2.4, 1.2, 0.0], atol=1e-6)
    np.testing.assert_array_equal(sol.side, [1, 1, 0])
    # stationarity in the documented sign convention: H x + g + G' y = 0
    np.testing.assert_allclose(H @ sol.x + G + ROWS.T @ sol.multipliers, 0.0, atol=1e-6)


def test_lower_bounds_are_reported_as_lower() -> None:
    # min (v0 + 2)^2 + (v1 - 2)^2 s.t. v0 >= 0.5, v0 + v1 <= 1: optimum (0.5, 0.5)
    g = np.array([4.0, -4.0])
    lower = np.array([-INF, 0.5, -INF])
    upper = np.array([1.0, INF, INF])
    sol = DaqpSolver().solve(H, g, ROWS, lower, upper)
    np.testing.assert_allclose(sol.x, [0.5, 0.5], atol=1e-12)
    np.testing.assert_array_equal(sol.side, [1, -1, 0])
    assert sol.multipliers[1] < 0.0 < sol.multipliers[0]


def test_random_qps_match_slsqp_and_tight_osqp() -> None:
    rng = np.random.default_rng(4)
    daqp_solver, osqp_solver = DaqpSolver(), _tight_osqp()
    for _ in range(20):
        n, m = 6, 10
        root = rng.normal(size=(n, n))
        h = root @ root.T + 0.5 * np.eye(n)
        g = rng.normal(size=n) * 5.0
        rows = rng.normal(size=(m, n))
        lower = np.where(rng.random(m) < 0.5, -1.0 - rng.random(m), -INF)
        upper = np.where(rng.random(m) < 0.7, 1.0 + rng.random(m), INF)
        ours = daqp_solver.solve(h, g, rows, lower, upper)
        assert ours.status.solved
        np.testing.assert_allclose(ours.x, _slsqp(h, g, rows, lower, upper), atol=1e-6)
        ref = osqp_solver.solve(h, g, rows, lower, upper)
        assert ref.status.solved
        np.testing.assert_allclose(ours.x, ref.x, atol=1e-7)


def test_infeasible_qp_is_reported_not_solved() -> None:
    # v0 >= 2 (row 1) with v0 + v1 <= 1 and v1 >= 0 cannot hold
    lower = np.array([-INF, 2.0, 0.0])
    upper = np.array([1.0, INF, INF])
    for solver in (DaqpSolver(), OsqpSolver(eps_abs=1e-8, eps_rel=1e-8)):
        sol = solver.solve(H, G, ROWS, lower, upper)
        assert sol.status is QpStatus.INFEASIBLE
        assert not sol.status.solved
    # the same rows without the upper bound are feasible
    sol = DaqpSolver().solve(H, G, ROWS, lower, np.full(3, INF))
    assert sol.status.solved
    np.testing.assert_allclose(sol.x, [2.0, 2.0], atol=1e-12)


def test_osqp_reports_data_it_rejects_as_failed_and_recovers() -> None:
    """OSQP raises on a lower bound above its upper bound: a FAILED solve, not an exception."""
    solver = _tight_osqp()
    bad = solver.solve(H, G, ROWS, np.array([-INF, 1e106, 0.0]), UPPER)
    assert bad.status is QpStatus.FAILED and not bad.status.solved
    assert "osqp data rejected" in bad.status_text and bad.solver == "osqp"
    assert np.all(np.isnan(bad.x))
    good = solver.solve(H, G, ROWS, LOWER, UPPER)
    assert good.status.solved
    np.testing.assert_allclose(good.x, [0.2, 0.8], atol=1e-8)


def test_iteration_limit_is_reported_not_solved() -> None:
    sol = DaqpSolver(iter_limit=1).solve(H, G, ROWS, LOWER, UPPER)
    assert sol.status is QpStatus.ITERATION_LIMIT and not sol.status.solved
    with pytest.raises(ValueError, match="iter_limit"):
        DaqpSolver(iter_limit=0)


def test_soft_rows_equal_an_explicit_slack_formulation() -> None:
    """DAQP's soft rows: the optimum of the QP with one explicit slack per soft row."""
    # the row v0 >= 2 (soft) conflicts with v0 + v1 <= 1 and v1 >= 0 (hard)
    lower = np.array([-INF, 2.0, 0.0])
    upper = np.array([1.0, INF, INF])
    w_lin, w_quad = 3.0, 10.0
    soft = np.array([False, True, False])
    sol = DaqpSolver(soft_rows=soft, soft_weight_linear=w_lin, soft_weight_quadratic=w_quad).solve(
        H, G, ROWS, lower, upper
    )
    assert sol.status is QpStatus.SOFT_OPTIMAL and sol.status.solved
    # explicit: variables (v0, v1, s), v0 + s >= 2, s >= 0, cost + w s + w_quad/2 s^2
    h = np.zeros((3, 3))
    h[:2, :2] = H
    h[2, 2] = w_quad
    g = np.array([*G, w_lin])
    rows = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    ref = _slsqp(h, g, rows, np.array([-INF, 2.0, 0.0, 0.0]), np.array([1.0, INF, INF, INF]))
    np.testing.assert_allclose(sol.x, ref[:2], atol=1e-6)
    assert ref[2] > 0.1  # the soft row is violated, by the slack's amount
    assert sol.x[0] == pytest.approx(2.0 - ref[2], abs=1e-6)


def test_warm_start_from_the_active_set_saves_iterations_and_keeps_the_optimum() -> None:
    rng = np.random.default_rng(7)
    n, m = 12, 30
    root = rng.normal(size=(n, n))
    h = root @ root.T + np.eye(n)
    rows = rng.normal(size=(m, n))
    lower, upper = np.full(m, -1.0), np.full(m, 1.0)
    g = rng.normal(size=n) * 20.0
    first = DaqpSolver().solve(h, g, rows, lower, upper)
    assert first.status.solved and np.count_nonzero(first.side) >= 3
    g_next = g * (1.0 + 1e-3)  # a nearby QP: the same active set
    cold = DaqpSolver().solve(h, g_next, rows, lower, upper)
    warm = DaqpSolver().solve(h, g_next, rows, lower, upper, warm=first.side)
    assert warm.status.solved and cold.status.solved
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-10)
    np.testing.assert_array_equal(warm.side, cold.side)
    assert warm.iterations < cold.iterations
    # a wrong guess (every row held at its lower bound) still ends at the optimum
    wrong = DaqpSolver().solve(h, g_next, rows, lower, upper, warm=np.full(m, -1, np.int8))
    assert wrong.status.solved
    np.testing.assert_allclose(wrong.x, cold.x, atol=1e-9)


def test_workspace_reuse_and_reset_give_the_same_solution() -> None:
    solver = DaqpSolver()
    first = solver.solve(H, G, ROWS, LOWER, UPPER)
    again = solver.solve(H, G * 0.5, ROWS, LOWER, UPPER)  # same H, G objects: data updated
    fresh = DaqpSolver().solve(H, G * 0.5, ROWS, LOWER, UPPER)
    np.testing.assert_array_equal(again.x, fresh.x)
    assert not np.array_equal(first.x, again.x)
    solver.reset()
    np.testing.assert_array_equal(solver.solve(H, G, ROWS, LOWER, UPPER).x, first.x)


def test_osqp_accepts_sparse_matrices_and_updates_values() -> None:
    solver = _tight_osqp()
    dense = solver.solve(H, G, ROWS, LOWER, UPPER)
    sparse = solver.solve(sp.csc_matrix(H), G, sp.csc_matrix(ROWS), LOWER, UPPER)
    np.testing.assert_allclose(sparse.x, dense.x, atol=1e-9)
    moved = solver.solve(
        sp.csc_matrix(H), G, sp.csc_matrix(ROWS * [[1.0], [2.0], [1.0]]), LOWER, UPPER
    )  # same pattern, new values: v0 <= 0.1
    assert moved.status.solved
    np.testing.assert_allclose(moved.x, [0.1, 0.9], atol=1e-8)
