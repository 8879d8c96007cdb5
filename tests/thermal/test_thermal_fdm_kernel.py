"""The compiled FDM step (fdm_kernel) against the NumPy reference: bit for bit the same."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

from fpj_thermal.core import materials as mat
from fpj_thermal.core.estimator import ToolPassEstimator
from fpj_thermal.core.fdm import ColumnModel, FdmSolver, SolverConfig
from fpj_thermal.core.tool_pass import ToolPassModel
from fpj_thermal.errors import GridError
from fpj_thermal.estimator_params import PARAMS, build


def held_bottom_stack() -> mat.LayerStack:
    """Two preset layers with a contact resistance and a held bottom (the kernel's branches)."""
    base = mat.preset_stack("pa6gf30_6082")
    return mat.LayerStack(
        base.layers[:2], contact_resistance_m2k_w=(2e-4,), bottom_temperature_c=35.0
    )


STACKS = {
    "pehd_6082": lambda: mat.preset_stack("pehd_6082"),
    "ppscf_2024": lambda: mat.preset_stack("ppscf_2024", cells_per_layer=17),
    "held bottom": held_bottom_stack,
}


def solvers(stack: mat.LayerStack, scheme: str, picard: int) -> tuple[FdmSolver, FdmSolver]:
    """The NumPy reference and the compiled kernel on the same grid and settings."""
    pair = [
        FdmSolver(
            ColumnModel(
                stack,
                config=SolverConfig(scheme=scheme, backend=b, picard_iterations=picard),
            )
        )
        for b in ("numpy", "compiled")
    ]
    return pair[0], pair[1]


@pytest.mark.parametrize("stack_name", sorted(STACKS))
@pytest.mark.parametrize("scheme", ["trbdf2", "euler"])
@pytest.mark.parametrize("picard", [1, 3])
def test_compiled_step_equals_the_numpy_step_bit_for_bit(
    stack_name: str, scheme: str, picard: int
) -> None:
    reference, compiled = solvers(STACKS[stack_name](), scheme, picard)
    rng = np.random.default_rng(7)
    n = reference.model.n_cells
    # through the melting peak and beyond both ends of the tables (linear extrapolation)
    temp = rng.uniform(-80.0, 950.0, (23, n))
    for _ in range(15):
        dt = rng.uniform(1e-4, 0.5, 23)
        surface = rng.uniform(20.0, 420.0, (3, 23))
        t_ref, q_ref = reference.step(temp, dt, surface)
        t_cmp, q_cmp = compiled.step(temp, dt, surface)
        np.testing.assert_array_equal(t_cmp, t_ref)
        np.testing.assert_array_equal(q_cmp, q_ref)
        temp = t_ref
    # a scalar step and surface temperature, one column, the scheme overridden per step
    other = "euler" if scheme == "trbdf2" else "trbdf2"
    one = temp[:1]
    np.testing.assert_array_equal(
        compiled.step(one, 0.05, 240.0, scheme=other)[0],
        reference.step(one, 0.05, 240.0, scheme=other)[0],
    )
    # no columns at all
    assert compiled.step(np.empty((0, n)), np.empty(0), np.empty((3, 0)))[0].shape == (0, n)


def test_the_estimator_gives_the_same_states_on_both_backends() -> None:
    stack = mat.preset_stack("pehd_6082")
    runs = []
    for backend in ("numpy", "compiled"):
        est = ToolPassEstimator(ToolPassModel(stack, config=SolverConfig(backend=backend)))
        period, k, x, out = 1.0 / 220.0, 0, 0.0, []
        est.update(0.0, 0.0, 300.0)
        for i in range(1, 80):
            t = 0.1 * i
            n = int(t / period) + 1
            samples = 240.0 + 8.0 * np.sin(0.7 * np.arange(k, n) * period)
            est.add_samples(k * period, period, samples)
            k = n
            x += 300.0 / 60.0 * 0.1
            s = est.update(t, x, 300.0)
            out.append((s.joining_temperature_c, s.melt_layer_thickness_mm, *s.peak_temperature_c))
        runs.append(np.array(out))
    assert np.isfinite(runs[0][-1]).all()
    np.testing.assert_array_equal(runs[1], runs[0])


def test_backend_is_validated_and_selectable_on_the_node() -> None:
    with pytest.raises(GridError, match="backend"):
        SolverConfig(backend="cuda")
    values = {p.name: p.default for p in PARAMS}
    assert values["fdm_backend"] == "compiled"
    assert build({**values, "fdm_backend": "numpy"})["fdm_backend"] == "numpy"
    with pytest.raises(ValueError, match="backend must be one of"):
        build({**values, "fdm_backend": "fortran"})


def test_a_zero_pivot_is_a_grid_error_on_both_backends() -> None:
    # no heat capacity and no conductance: the first cell's pivot is 0
    stack = mat.preset_stack("pehd_6082", cells_per_layer=5)
    for backend in ("numpy", "compiled"):
        model = ColumnModel(stack, config=SolverConfig(backend=backend))
        solver = FdmSolver(model)
        model._dh[:] = 0.0
        model._lam[:] = 0.0
        model._dlam[:] = 0.0
        with (
            np.errstate(divide="ignore", invalid="ignore"),
            pytest.raises(GridError, match="tridiagonal solve failed"),
        ):
            solver.step(model.initial_state(1), 0.1, 240.0, scheme="euler")


def test_solver_config_stays_a_frozen_dataclass() -> None:
    cfg = SolverConfig()
    assert cfg.backend == "compiled"
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.backend = "numpy"  # type: ignore[misc]


def test_without_numba_the_compiled_backend_is_a_clear_error_and_numpy_works(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba -> ImportError
    monkeypatch.delitem(sys.modules, "fpj_thermal.core.fdm_kernel", raising=False)
    stack = mat.preset_stack("pehd_6082", cells_per_layer=5)
    with pytest.raises(GridError, match=r"needs Numba.*use 'numpy'"):
        FdmSolver(ColumnModel(stack))
    solver = FdmSolver(ColumnModel(stack, config=SolverConfig(backend="numpy")))
    assert np.isfinite(solver.step(solver.model.initial_state(1), 0.1, 240.0)[0]).all()
