"""Linear time-varying MPC, shared by the temperature and the force controller.

The prediction model is discrete and affine,

    x[k+1] = A[k] x[k] + B[k] u[j(k)] + w[k],   y[k] = C x[k],   j(k) = min(k, n_c - 1),

so the inputs are blocked after the control horizon ``n_c``. The cost over the prediction
horizon ``n_p`` is

    sum_{k=1..n_p} |y[k] - r[k]|^2_Qy  +  sum_{j<n_c} m_j |u[j]|^2_R
    + sum_{j<n_c} |u[j] - u[j-1]|^2_S  +  rho_q |s|^2 + rho_l 1's,

with ``u[-1]`` the input applied last, ``m_j = 1`` except ``m_{n_c-1} = n_p - n_c + 1`` (the
blocked input is held to the end of the horizon) and ``s >= 0`` one slack per soft-bounded
output, shared by all stages (an exact L-infinity penalty: the soft bounds hold whenever they
can and the QP is always feasible). Inputs have hard box and rate bounds, outputs optional
hard bounds (which can make the QP infeasible: prefer soft ones).

The concerns live in their own modules: the configuration and result
(:mod:`~fpj_control.core.mpc_config`), the sparse formulation over states, inputs and slacks
(:mod:`~fpj_control.core.mpc_formulation`, built once), the condensing to the inputs and the
slack (:mod:`~fpj_control.core.condensing`, cached per model) and the QP solvers behind one
seam (:mod:`~fpj_control.core.qp_solver`). Each step is condensed and solved by DAQP,
warm-started from the previous step's active set shifted by one stage; OSQP solves the same
condensed QP when DAQP does not report an optimum. A step neither solves returns the safe
move and says why.
"""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from fpj_control.core.condensing import CondensedQp, Condenser
from fpj_control.core.mpc_config import FloatArray, MpcConfig, MpcResult, _vector, vec
from fpj_control.core.mpc_formulation import SparseQp
from fpj_control.core.qp_solver import DaqpSolver, OsqpSolver, QpSolution, QpSolver
from fpj_control.errors import MpcDataError

__all__ = ["LtvMpc", "MpcConfig", "MpcResult"]


class _StepData(NamedTuple):
    """One step's data as given (``a``, ``b``, ...) and per stage (``a_k``, ...)."""

    x0: FloatArray
    a: FloatArray
    b: FloatArray
    affine: FloatArray
    reference: FloatArray
    previous_input: FloatArray
    safe: FloatArray
    a_k: FloatArray
    b_k: FloatArray
    w_k: FloatArray
    r_k: FloatArray


#: largest magnitude of a finite QP datum (scaled units, O(1) in a sane step); OSQP reads
#: bounds beyond 1e30 as infinite, so data near it would silently change the problem
MAX_QP_MAGNITUDE = 1e15


def unusable_qp(condensed: CondensedQp) -> str:
    """Why a condensed QP cannot go to a solver ("" when it can).

    Not finite gradient, NaN bounds, a lower bound above its upper bound, or a finite datum
    beyond :data:`MAX_QP_MAGNITUDE` (the prediction of an unstable model or state estimate
    over the horizon).
    """
    gradient, lower, upper = condensed.gradient, condensed.lower, condensed.upper
    if not np.all(np.isfinite(gradient)):
        return "gradient not finite"
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
        return "bound not a number"
    if np.any(lower > upper):
        return "a lower bound above its upper bound"
    for name, values in (("gradient", gradient), ("bounds", np.concatenate((lower, upper)))):
        finite = values[np.isfinite(values)]
        if finite.size and float(np.max(np.abs(finite))) > MAX_QP_MAGNITUDE:
            return f"{name} beyond {MAX_QP_MAGNITUDE:.0e}"
    return ""


class LtvMpc:
    """Linear time-varying MPC: the QP is laid out once in ``__init__``; ``step`` solves one."""

    def __init__(
        self,
        config: MpcConfig,
        *,
        solver: QpSolver | None = None,
        fallback_solver: QpSolver | None = None,
    ) -> None:
        """Lay out the QP and create the solvers.

        Args:
            config: sizes, horizons, weights, bounds and solver settings.
            solver: the primary solver; ``None`` = DAQP with ``config.qp_iter_limit``.
            fallback_solver: solves (the sparse QP of) a step the primary solver does not;
                ``None`` = OSQP with the configured OSQP settings.
        """
        self.config = config
        cfg = config
        self._qp = SparseQp(cfg)
        self._condenser = Condenser(self._qp)
        self._solver: QpSolver = solver or DaqpSolver(iter_limit=int(cfg.qp_iter_limit or 1))
        self._fallback_solver: QpSolver = fallback_solver or OsqpSolver(
            eps_abs=cfg.eps_abs,
            eps_rel=cfg.eps_rel,
            max_iter=cfg.max_iter,
            polishing=cfg.polish,
            **dict(cfg.solver_settings),
        )
        self._last_a: FloatArray | None = None
        self._last_b: FloatArray | None = None
        self._side: NDArray[np.int8] | None = None
        self._last_condensed: CondensedQp | None = None
        self._last_data: tuple[FloatArray, ...] | None = None

    def reset(self) -> None:
        """Forget the warm start, the cached models and the solvers' state.

        Afterwards a solve depends only on its own data, not on what was solved before:
        controllers call it when they (re)activate, so that a weld's result does not depend on
        the steps solved before it (lock-step runs stay identical for a seed).
        """
        self._last_a = self._last_b = None
        self._side = None
        self._condenser.reset()
        self._solver.reset()
        self._fallback_solver.reset()

    def qp_data(self) -> tuple[sp.csc_matrix, FloatArray, sp.csc_matrix, FloatArray, FloatArray]:
        """The sparse QP of the last step ``(P upper triangle, q, A, l, u)``, scaled.

        For solving it with another solver (references, benchmarks); the first move is
        ``x[first_move_index]`` times ``config.input_scale``.
        """
        if self._last_data is None:
            msg = "no step with finite data solved yet"
            raise MpcDataError(msg)
        return self._qp.matrices(*self._last_data)

    def condensed_qp_data(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None:
        """The condensed QP of the last step ``(H, g, G, lower, upper)``, scaled.

        ``min 1/2 v'Hv + g'v`` s.t. ``lower <= G v <= upper`` over ``v = (u[0..n_c-1], s)``
        (the states eliminated; the same optimum as :meth:`qp_data`); the first move is
        ``v[:n_u]`` times ``config.input_scale``. ``None`` when the last step had no finite
        data.
        """
        qp = self._last_condensed
        if qp is None:
            return None
        return (
            qp.model.hessian.copy(),
            qp.gradient.copy(),
            qp.model.rows.copy(),
            qp.lower.copy(),
            qp.upper.copy(),
        )

    @property
    def first_move_index(self) -> slice:
        """Where the first move sits in the sparse QP's variables."""
        return slice(self._qp.u_off, self._qp.u_off + self.config.n_inputs)

    @property
    def n_variables(self) -> int:
        """Number of sparse QP variables."""
        return int(self._qp.n_var)

    @property
    def n_constraints(self) -> int:
        """Number of sparse QP constraint rows."""
        return int(self._qp.l.size)

    def _stages(self, value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
        """``value`` as one array per stage: broadcast ``shape`` or ``(n_p, *shape)``."""
        arr = np.asarray(value, dtype=float)
        n_p = self.config.prediction_horizon
        if arr.shape == shape:
            out = np.empty((n_p, *shape))
            out[...] = arr
            return out
        if arr.shape == (n_p, *shape):
            return arr
        msg = f"{name} must have shape {shape} or {(n_p, *shape)}, got {arr.shape}"
        raise MpcDataError(msg)

    def simulate(
        self,
        x0: ArrayLike,
        a: ArrayLike,
        b: ArrayLike,
        inputs: ArrayLike,
        *,
        affine: ArrayLike | None = None,
    ) -> FloatArray:
        """States ``x[0..n_p]`` of the prediction model for ``inputs`` (n_p x n_u or n_u)."""
        cfg = self.config
        n_x, n_u = cfg.n_states, cfg.n_inputs
        a_k = self._stages(a, (n_x, n_x), "a")
        b_k = self._stages(b, (n_x, n_u), "b")
        w_k = self._stages(np.zeros(n_x) if affine is None else affine, (n_x,), "affine")
        u_k = self._stages(inputs, (n_u,), "inputs")
        x = np.empty((cfg.prediction_horizon + 1, n_x))
        x[0] = np.asarray(x0, dtype=float)
        for k in range(cfg.prediction_horizon):
            x[k + 1] = a_k[k] @ x[k] + b_k[k] @ u_k[k] + w_k[k]
        return x

    def _fallback(
        self,
        reason: str,
        status: str,
        status_val: int,
        *,
        x0: FloatArray,
        a: ArrayLike,
        b: ArrayLike,
        affine: ArrayLike | None,
        safe: FloatArray,
        iterations: int = 0,
        solve_time_s: float = 0.0,
    ) -> MpcResult:
        cfg = self.config
        n_p = cfg.prediction_horizon
        if np.all(np.isfinite(x0)):
            states = self.simulate(x0, a, b, safe, affine=affine)
        else:
            states = np.full((n_p + 1, cfg.n_states), np.nan)
        return MpcResult(
            first_move=safe.copy(),
            predicted_output=states[1:] @ self._qp.c.T,
            predicted_state=states,
            planned_input=np.tile(safe, (n_p, 1)),
            status=status,
            status_val=status_val,
            iterations=iterations,
            solve_time_s=solve_time_s,
            cost=float("nan"),
            fallback=True,
            reason=reason,
            slack=np.zeros(cfg.n_outputs),
        )

    def step(
        self,
        x0: ArrayLike,
        a: ArrayLike,
        b: ArrayLike,
        *,
        reference: ArrayLike,
        affine: ArrayLike | None = None,
        previous_input: ArrayLike | None = None,
        safe_input: ArrayLike | None = None,
        output_min: ArrayLike | None = None,
        output_max: ArrayLike | None = None,
        soft_output_min: ArrayLike | None = None,
        soft_output_max: ArrayLike | None = None,
    ) -> MpcResult:
        """Solve one MPC step.

        Args:
            x0: current state (n_x).
            a: ``A`` (n_x x n_x) for all stages or per stage (n_p x n_x x n_x).
            b: ``B`` (n_x x n_u) or per stage (n_p x n_x x n_u).
            reference: output reference (n_y) or per stage 1..n_p (n_p x n_y).
            affine: ``w`` (n_x) or per stage (n_p x n_x); ``None`` = zero.
            previous_input: the input applied last (n_u); ``None`` = the safe input.
            safe_input: the move on a fallback (n_u); ``None`` = ``config.safe_input``.
            output_min: hard lower output bounds of this step, (n_y) or per stage
                (n_p x n_y), replacing the configured ones; only outputs configured with a
                finite hard bound have constraint rows (others are ignored). ``None`` = the
                configured bounds.
            output_max: hard upper output bounds, like ``output_min``.
            soft_output_min: soft lower output bounds, like ``output_min``.
            soft_output_max: soft upper output bounds, like ``output_min``.

        Returns:
            The result; ``fallback`` is set (with the safe move) when the data are not finite
            or neither DAQP nor the OSQP fallback solves the QP.
        """
        d = self._read(x0, a, b, reference, affine, previous_input, safe_input)
        raw = (d.x0, d.a, d.b, d.affine, d.reference, d.previous_input)
        if not all(np.isfinite(arr).all() for arr in raw):
            names = ("x0", "a", "b", "affine", "reference", "previous_input")
            bad = [n for n, arr in zip(names, raw, strict=True) if not np.all(np.isfinite(arr))]
            self._last_condensed = self._last_data = None
            return self._fallback(
                f"non-finite MPC data: {', '.join(bad)}",
                "not solved: non-finite data",
                0,
                x0=d.x0,
                a=np.nan_to_num(d.a_k),
                b=np.nan_to_num(d.b_k),
                affine=np.nan_to_num(d.w_k),
                safe=d.safe,
            )
        t0 = time.perf_counter()
        qp = self._qp
        scaled = (
            d.x0 / qp.sx,
            d.a_k,
            d.b_k,
            d.w_k / qp.sx,
            d.r_k / qp.sy,
            d.previous_input / qp.su,
        )
        qp.set_rate_origin(scaled[5])
        if output_min is not None or output_max is not None:
            qp.set_output_bounds(False, output_min, output_max)
        if soft_output_min is not None or soft_output_max is not None:
            qp.set_output_bounds(True, soft_output_min, soft_output_max)
        lti = d.a.ndim == 2 and d.b.ndim == 2 and d.affine.ndim == 1
        same_model = self._same_model(d.a, d.b)
        condensed = self._condenser.condense(*scaled, lti=lti, same_model=same_model)
        problem = unusable_qp(condensed)
        if problem:
            # finite data whose prediction leaves the float range (a state estimate or model
            # far outside any process): no solver can take it, so the safe move
            self._last_condensed = self._last_data = None
            self._side = None
            return self._fallback(
                f"unusable QP ({problem}): safe move",
                "not solved: unusable QP",
                0,
                x0=d.x0,
                a=d.a_k,
                b=d.b_k,
                affine=d.w_k,
                safe=d.safe,
                solve_time_s=time.perf_counter() - t0,
            )
        self._last_condensed, self._last_data = condensed, scaled
        solution, tried = self._solve(condensed)
        if not solution.status.solved:
            self._side = None
            return self._fallback(
                f"solver status {solution.status_text} ({solution.status_val}): safe move",
                solution.status_text,
                solution.status_val,
                x0=d.x0,
                a=d.a_k,
                b=d.b_k,
                affine=d.w_k,
                safe=d.safe,
                iterations=sum(s.iterations for s in tried),
                solve_time_s=time.perf_counter() - t0,
            )
        self._side = solution.side
        return self._result(condensed, solution, tried, time.perf_counter() - t0)

    def _read(
        self,
        x0: ArrayLike,
        a: ArrayLike,
        b: ArrayLike,
        reference: ArrayLike,
        affine: ArrayLike | None,
        previous_input: ArrayLike | None,
        safe_input: ArrayLike | None,
    ) -> _StepData:
        """The step's data as float arrays, checked for shape (not for finiteness)."""
        cfg = self.config
        n_x, n_u = cfg.n_states, cfg.n_inputs
        safe = (
            vec(cfg.safe_input) if safe_input is None else _vector(safe_input, n_u, "safe_input")
        )
        x0_v = np.asarray(x0, dtype=float)
        if x0_v.shape != (n_x,):
            msg = f"x0 must have shape ({n_x},), got {x0_v.shape}"
            raise MpcDataError(msg)
        a_in, b_in = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        w_in = np.zeros(n_x) if affine is None else np.asarray(affine, dtype=float)
        r_in = np.asarray(reference, dtype=float)
        u_prev = safe if previous_input is None else np.asarray(previous_input, dtype=float)
        if u_prev.shape != (n_u,):
            msg = f"previous_input must have shape ({n_u},), got {u_prev.shape}"
            raise MpcDataError(msg)
        return _StepData(
            x0=x0_v,
            a=a_in,
            b=b_in,
            affine=w_in,
            reference=r_in,
            previous_input=u_prev,
            safe=safe,
            a_k=self._stages(a_in, (n_x, n_x), "a"),
            b_k=self._stages(b_in, (n_x, n_u), "b"),
            w_k=self._stages(w_in, (n_x,), "affine"),
            r_k=self._stages(r_in, (cfg.n_outputs,), "reference"),
        )

    def _same_model(self, a: FloatArray, b: FloatArray) -> bool:
        """Whether ``A``, ``B`` are those of the last step (then remembered)."""
        same = (
            self._last_a is not None
            and self._last_b is not None
            and np.array_equal(a, self._last_a)
            and np.array_equal(b, self._last_b)
        )
        if not same:
            self._last_a, self._last_b = a.copy(), b.copy()
        return same

    def _solve(self, condensed: CondensedQp) -> tuple[QpSolution, list[QpSolution]]:
        """DAQP on the condensed QP (warm from the shifted active set), else OSQP.

        The fallback solves the sparse QP (ADMM converges better on it than on the dense
        condensed one); its inequality rows are the condensed rows, so its solution and
        multipliers map over by slicing.
        """
        model = condensed.model
        warm = None if self._side is None else self._side[self._qp.shifted]
        first = self._solver.solve(
            model.hessian,
            condensed.gradient,
            model.rows,
            condensed.lower,
            condensed.upper,
            warm=warm,
        )
        if first.status.solved or self._last_data is None:
            return first, [first]
        qp = self._qp
        sparse = self._fallback_solver.solve(*qp.matrices(*self._last_data))
        second = dataclasses.replace(
            sparse,
            x=sparse.x[qp.u_off :],
            multipliers=sparse.multipliers[qp.ineq0 :],
            side=sparse.side[qp.ineq0 :],
        )
        return second, [first, second]

    def _result(
        self,
        condensed: CondensedQp,
        solution: QpSolution,
        tried: list[QpSolution],
        solve_time_s: float,
    ) -> MpcResult:
        """The plan of a solved step, in the original units."""
        cfg = self.config
        qp, model = self._qp, condensed.model
        n_p, n_c, n_x, n_u = (
            cfg.prediction_horizon,
            cfg.control_horizon,
            cfg.n_states,
            cfg.n_inputs,
        )
        v = solution.x
        n_uv = n_c * n_u
        states_s = (model.free_map @ condensed.drive + model.gain @ v[:n_uv]).reshape(n_p + 1, n_x)
        cost = float(0.5 * v @ model.hessian @ v + condensed.gradient @ v + condensed.const)
        states = states_s * qp.sx
        blocks = v[:n_uv].reshape(n_c, n_u) * qp.su
        slack = np.zeros(cfg.n_outputs)
        slack[qp.soft_idx] = v[n_uv:]
        return MpcResult(
            first_move=np.minimum(np.maximum(blocks[0], cfg.input_min), cfg.input_max),
            predicted_output=states[1:] @ qp.c.T,
            predicted_state=states,
            planned_input=blocks[qp.stage_block],
            status=solution.status_text,
            status_val=solution.status_val,
            iterations=sum(s.iterations for s in tried),
            solve_time_s=solve_time_s,
            cost=cost,
            fallback=False,
            reason="",
            slack=slack,
            exact=solution.solver == "daqp",
            active_set_iterations=sum(s.iterations for s in tried if s.solver == "daqp"),
            solver=solution.solver,
        )
