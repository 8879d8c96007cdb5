"""Finite-volume scheme: analytic checks, conservation, order, stability vs the paper's scheme."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erfc

from fpj_thermal.core import materials as mat
from fpj_thermal.core.fdm import (
    ColumnModel,
    FdmSolver,
    SolverConfig,
    explicit_stability_number,
    paper_explicit_euler,
)
from fpj_thermal.core.tool_pass import ToolPassModel, graded_steps_s, tool_pass_time_s
from fpj_thermal.errors import GridError

T0, TS = 22.0, 240.0
LAM, RHO, CP = 0.4, 1000.0, 2000.0  # constant test material, alpha = 2e-7 m^2/s
ALPHA = LAM / (RHO * CP)


def constant_material(lam: float = LAM, name: str = "const") -> mat.Material:
    return mat.Material(name, (0.0, 800.0), (lam, lam), (RHO, RHO), (CP, CP), source="test")


def semi_infinite_stack(cells: int) -> mat.LayerStack:
    # 2 x 4 mm of one material: the heat front (2 sqrt(alpha t) = 1.3 mm at 2 s) stays far
    # from the bottom, so the column is a semi-infinite solid
    m = constant_material()
    return mat.LayerStack((mat.Layer(m, 4.0, cells), mat.Layer(m, 4.0, cells)))


def erf_error(cells: int, steps: np.ndarray, *, scheme: str = "trbdf2") -> float:
    """Max |T - T_erf| over the cells at 2 s, as a fraction of the step TS - T0."""
    model = ColumnModel(semi_infinite_stack(cells), config=SolverConfig(scheme=scheme))
    solver = FdmSolver(model)
    temp = model.initial_state(1)
    for dt in steps:
        temp, _ = solver.step(temp, dt, np.full((3, 1), TS))
    z = model.depth_mm * 1e-3
    exact = T0 + (TS - T0) * erfc(z / (2.0 * math.sqrt(ALPHA * steps.sum())))
    return float(np.max(np.abs(temp[0] - exact)) / (TS - T0))


def test_semi_infinite_solid_matches_erf_within_half_percent() -> None:
    steps = graded_steps_s(2.0, first_step_s=1e-3, growth=1.3, max_step_s=0.05)
    assert erf_error(50, steps) <= 0.005


def test_error_falls_second_order_in_dz() -> None:
    steps = graded_steps_s(2.0, first_step_s=1e-5, growth=1.05, max_step_s=2e-3)
    errs = [erf_error(c, steps) for c in (10, 20, 40)]
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    assert np.all(orders > 1.7), (errs, orders)


@pytest.mark.parametrize(("scheme", "expected"), [("trbdf2", 2.0), ("euler", 1.0)])
def test_error_falls_with_dt_at_the_scheme_order(scheme: str, expected: float) -> None:
    # smooth start (the solution at t0 = 0.5 s is the exact erf profile) to see the order
    model = ColumnModel(semi_infinite_stack(200), config=SolverConfig(scheme=scheme))
    solver = FdmSolver(model)
    z = model.depth_mm * 1e-3

    def exact(t: float) -> np.ndarray:
        return T0 + (TS - T0) * erfc(z / (2.0 * math.sqrt(ALPHA * t)))

    def run(n: int) -> np.ndarray:
        temp = exact(0.5)[None, :]
        for _ in range(n):
            temp, _ = solver.step(temp, 1.0 / n, np.full((3, 1), TS))
        return temp[0]

    # time error alone: against the same grid with a 16x finer step
    ref = run(640)
    errs = [np.max(np.abs(run(n) - ref)) for n in (10, 20, 40)]
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    assert np.all(np.abs(orders - expected) < 0.3), (errs, orders)
    assert np.max(np.abs(ref - exact(1.5))) < 1e-3 * (TS - T0)


def test_two_layer_steady_state_is_the_series_resistance_profile() -> None:
    lam_a, lam_b, d_a, d_b, r_c = 2.0, 0.5, 3e-3, 2e-3, 2e-3
    stack = mat.LayerStack(
        (
            mat.Layer(constant_material(lam_a, "a"), d_a * 1e3, 30),
            mat.Layer(constant_material(lam_b, "b"), d_b * 1e3, 20),
        ),
        contact_resistance_m2k_w=(r_c,),
        bottom_temperature_c=T0,
    )
    model = ColumnModel(stack)
    solver = FdmSolver(model)
    temp = model.initial_state(1)
    for _ in range(60):
        temp, _ = solver.step(temp, 20.0, np.full((3, 1), TS))  # L-stable: big steps are fine
    q = (TS - T0) / (d_a / lam_a + r_c + d_b / lam_b)
    z = model.depth_mm * 1e-3
    expected = np.where(z < d_a, TS - q * z / lam_a, T0 + q * (d_a + d_b - z) / lam_b)
    np.testing.assert_allclose(temp[0], expected, atol=1e-6 * (TS - T0))
    # T_J: plastic side of the interface, below the metal side by q * R_c
    assert model.joint_temperature(temp)[0] == pytest.approx(T0 + q * d_b / lam_b, abs=1e-6)


def test_energy_balance_of_a_tool_pass_within_0p1_percent() -> None:
    pm = ToolPassModel(mat.preset_stack("pehd_6082"))
    res = pm.run(np.array([220.0, 260.0]), tool_pass_time_s(450.0))
    rel = np.abs(res.stored_energy_j_m2 - res.heat_in_j_m2) / res.heat_in_j_m2
    assert np.all(rel < 1e-3), rel
    # and the heat is the right amount: a 50-cell pass agrees with a 4x finer one within 0.5 %
    fine = ToolPassModel(mat.preset_stack("pehd_6082", cells_per_layer=200), max_step_s=0.02)
    res_f = fine.run(np.array([220.0, 260.0]), tool_pass_time_s(450.0))
    np.testing.assert_allclose(res.heat_in_j_m2, res_f.heat_in_j_m2, rtol=5e-3)


def test_paper_explicit_euler_diverges_at_paper_settings_ours_stays_bounded() -> None:
    model = ColumnModel(mat.preset_stack("pehd_6082"))
    ratio = explicit_stability_number(model, model.initial_state(), 1e-3)
    assert 15.0 < ratio < 25.0  # the "alpha dt / dz^2 ~ 19"
    blown = paper_explicit_euler(model, TS, 0.2, dt_s=1e-3)
    assert not np.all(np.isfinite(blown)) or np.max(np.abs(blown)) > 1e6
    solver = FdmSolver(model)
    temp = model.initial_state(1)
    for _ in range(200):
        temp, _ = solver.step(temp, 1e-3, np.full((3, 1), TS))
    assert np.all(temp >= T0 - 1e-6) and np.all(temp <= TS + 1e-6)
    # the explicit scheme is fine once it is stable (dt below the limit): same answer
    small = paper_explicit_euler(
        ColumnModel(mat.preset_stack("pehd_6082", cells_per_layer=10)), TS, 0.2, dt_s=2e-4
    )
    assert np.all(np.isfinite(small)) and np.max(small) <= TS + 1e-6


def test_columns_in_a_batch_are_independent() -> None:
    model = ColumnModel(mat.preset_stack("pa6gf30_6082"))
    solver = FdmSolver(model)
    both = model.initial_state(2)
    one = model.initial_state(1)
    for _ in range(5):
        both, _ = solver.step(both, np.array([0.05, 0.02]), np.array([[260.0, 300.0]] * 3))
        one, _ = solver.step(one, 0.05, np.full((3, 1), 260.0))
    np.testing.assert_allclose(both[0], one[0], rtol=0, atol=1e-9)


def test_enthalpy_inverse_and_invalid_config() -> None:
    model = ColumnModel(mat.preset_stack("pehd_6082"))
    temp = np.linspace(20.0, 400.0, model.n_cells)
    np.testing.assert_allclose(
        model.temperature_from_enthalpy(model.enthalpy(temp)), temp, atol=1e-8
    )
    with pytest.raises(GridError, match="scheme"):
        SolverConfig(scheme="rk4")
    with pytest.raises(GridError):
        SolverConfig(picard_iterations=0)
