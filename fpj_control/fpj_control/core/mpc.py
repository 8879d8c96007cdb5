"""Linear time-varying MPC over OSQP, shared by the temperature and the force controller.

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

The sparse QP over ``(x[0..n_p], u[0..n_c-1], s)`` is set up once; each step only writes the
values that change (the entries of ``A[k]``, ``B[k]`` inside their fixed sparsity pattern, the
initial state, the affine term, the references and the last input).

With ``MpcConfig.active_set`` (default) the step is solved exactly: the QP is condensed to the
inputs and the slack (its model part cached per ``A``, ``B``) and solved by the dual
active-set method (:class:`ActiveSetQp`), warm-started from the previous step's active set
shifted by one stage, and accepted only when its KKT conditions hold. OSQP solves the sparse
QP on a cold start (after :meth:`LtvMpc.reset`) and when the warm attempt does not converge;
its active set is then refined the same way. A step whose OSQP status is not
``OSQP_SOLVED`` returns the safe move and says why.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from fpj_control.errors import MpcConfigError, MpcDataError

FloatArray = NDArray[np.float64]


def _vector(value: ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` broadcast to a read-only float vector of ``size``."""
    arr = np.asarray(value, dtype=float)
    try:
        arr = np.broadcast_to(arr, (size,)).copy()
    except ValueError:
        msg = f"{name} must have {size} entries, got shape {arr.shape}"
        raise MpcConfigError(msg) from None
    arr.setflags(write=False)
    return arr


def _matrix(value: ArrayLike, shape: tuple[int, int], name: str, dtype: type = float) -> NDArray:
    """``value`` as a read-only matrix of ``shape``."""
    arr = np.array(value, dtype=dtype)
    if arr.shape != shape:
        msg = f"{name} must have shape {shape}, got {arr.shape}"
        raise MpcConfigError(msg)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MpcConfig:
    """Sizes, horizons, weights, bounds and solver settings of one MPC.

    Vectors may be given as scalars (broadcast). Bounds may be infinite.

    Attributes:
        output_matrix: ``C`` (n_y x n_x), outputs ``y = C x``.
        prediction_horizon: ``n_p >= 1`` steps.
        control_horizon: ``1 <= n_c <= n_p`` free inputs; held after that.
        state_pattern: structural nonzeros of ``A[k]`` (n_x x n_x bool); ``None`` = dense.
        input_pattern: structural nonzeros of ``B[k]`` (n_x x n_u bool); ``None`` = dense.
        n_inputs: ``n_u``.
        output_weight: ``Qy`` diagonal (n_y), >= 0.
        input_weight: ``R`` diagonal (n_u), >= 0.
        input_rate_weight: ``S`` diagonal (n_u), >= 0.
        terminal_weight_factor: multiplies ``Qy`` at the last stage, >= 0.
        input_min, input_max: hard input bounds (n_u).
        input_rate_min, input_rate_max: hard bounds of ``u[j] - u[j-1]`` per step (n_u).
        output_min, output_max: hard output bounds (n_y) at stages 1..n_p.
        soft_output_min, soft_output_max: soft output bounds (n_y) at stages 1..n_p.
        soft_weight_linear, soft_weight_quadratic: slack penalties ``rho_l``, ``rho_q``.
        safe_input: the move returned when the QP is not solved (n_u).
        eps_abs, eps_rel: OSQP tolerances.
        max_iter: OSQP iteration limit.
        polish: OSQP solution polishing.
        active_set: solve each step exactly on an active set (see :class:`LtvMpc`): the
            condensed QP's KKT system on the previous step's active set, shifted by one stage,
            corrected by a few primal-dual active-set iterations and accepted only when the
            KKT conditions hold; OSQP runs (and its active set is refined the same way) when
            that does not converge. ``False``: OSQP alone.
        active_set_max_iter: active-set iterations per attempt, >= 1; ``None`` = four times
            the condensed QP's variables ``n_c n_u + n_s`` (the method adds at most one row
            per variable to the active set, plus the rows it drops again).
        state_scale, input_scale, output_scale: typical magnitudes (n_x, n_u, n_y; > 0). The
            QP is solved in ``x / state_scale``, ``u / input_scale``, ``y / output_scale``,
            which conditions it for OSQP; results are returned in the original units. The
            slack (and its penalties) is in scaled output units.
        solver_settings: further OSQP settings (e.g. ``rho``, ``alpha``,
            ``check_termination``, ``adaptive_rho_interval``).
    """

    output_matrix: ArrayLike
    prediction_horizon: int
    control_horizon: int
    n_inputs: int = 1
    state_pattern: ArrayLike | None = None
    input_pattern: ArrayLike | None = None
    output_weight: ArrayLike = 1.0
    input_weight: ArrayLike = 0.0
    input_rate_weight: ArrayLike = 0.0
    terminal_weight_factor: float = 1.0
    input_min: ArrayLike = -np.inf
    input_max: ArrayLike = np.inf
    input_rate_min: ArrayLike = -np.inf
    input_rate_max: ArrayLike = np.inf
    output_min: ArrayLike = -np.inf
    output_max: ArrayLike = np.inf
    soft_output_min: ArrayLike = -np.inf
    soft_output_max: ArrayLike = np.inf
    soft_weight_linear: float = 1.0e3
    soft_weight_quadratic: float = 1.0e2
    safe_input: ArrayLike = 0.0
    eps_abs: float = 1.0e-6
    eps_rel: float = 1.0e-6
    max_iter: int = 4000
    polish: bool = False
    active_set: bool = True
    active_set_max_iter: int | None = None
    state_scale: ArrayLike = 1.0
    input_scale: ArrayLike = 1.0
    output_scale: ArrayLike = 1.0
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    n_states: int = field(init=False)
    n_outputs: int = field(init=False)

    def __post_init__(self) -> None:
        """Validate and normalise every field (arrays become read-only numpy arrays)."""
        c = np.array(self.output_matrix, dtype=float)
        if c.ndim != 2 or 0 in c.shape:
            msg = f"output_matrix must be a non-empty 2-D matrix, got shape {c.shape}"
            raise MpcConfigError(msg)
        n_y, n_x = c.shape
        n_u = int(self.n_inputs)
        if n_u < 1:
            msg = f"n_inputs must be >= 1, got {self.n_inputs}"
            raise MpcConfigError(msg)
        n_p, n_c = int(self.prediction_horizon), int(self.control_horizon)
        if n_p < 1:
            msg = f"prediction_horizon n_p must be >= 1, got {self.prediction_horizon}"
            raise MpcConfigError(msg)
        if not 1 <= n_c <= n_p:
            msg = f"control_horizon n_c must be in [1, n_p={n_p}], got {self.control_horizon}"
            raise MpcConfigError(msg)
        put = object.__setattr__
        put(self, "n_states", n_x)
        put(self, "n_outputs", n_y)
        put(self, "n_inputs", n_u)
        put(self, "prediction_horizon", n_p)
        put(self, "control_horizon", n_c)
        put(self, "output_matrix", _matrix(c, (n_y, n_x), "output_matrix"))
        a_pat = np.ones((n_x, n_x), bool) if self.state_pattern is None else self.state_pattern
        b_pat = np.ones((n_x, n_u), bool) if self.input_pattern is None else self.input_pattern
        put(self, "state_pattern", _matrix(a_pat, (n_x, n_x), "state_pattern", bool))
        put(self, "input_pattern", _matrix(b_pat, (n_x, n_u), "input_pattern", bool))
        sizes = {"output": n_y, "input": n_u}
        for name, kind in (
            ("output_weight", "output"),
            ("input_weight", "input"),
            ("input_rate_weight", "input"),
        ):
            vec = _vector(getattr(self, name), sizes[kind], name)
            if not np.all(np.isfinite(vec)) or np.any(vec < 0):
                msg = f"{name} must be finite and >= 0, got {vec.tolist()}"
                raise MpcConfigError(msg)
            put(self, name, vec)
        for low, high, kind in (
            ("input_min", "input_max", "input"),
            ("input_rate_min", "input_rate_max", "input"),
            ("output_min", "output_max", "output"),
            ("soft_output_min", "soft_output_max", "output"),
        ):
            lo = _vector(getattr(self, low), sizes[kind], low)
            hi = _vector(getattr(self, high), sizes[kind], high)
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
                msg = f"bounds crossed or NaN: {low}={lo.tolist()} > {high}={hi.tolist()}"
                raise MpcConfigError(msg)
            put(self, low, lo)
            put(self, high, hi)
        for name, size in (("state_scale", n_x), ("input_scale", n_u), ("output_scale", n_y)):
            vec = _vector(getattr(self, name), size, name)
            if not np.all(np.isfinite(vec)) or np.any(vec <= 0):
                msg = f"{name} must be finite and > 0, got {vec.tolist()}"
                raise MpcConfigError(msg)
            put(self, name, vec)
        safe = _vector(self.safe_input, n_u, "safe_input")
        if not np.all(np.isfinite(safe)):
            msg = f"safe_input must be finite, got {safe.tolist()}"
            raise MpcConfigError(msg)
        put(self, "safe_input", safe)
        for name in ("terminal_weight_factor", "soft_weight_linear", "soft_weight_quadratic"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                msg = f"{name} must be finite and >= 0, got {value}"
                raise MpcConfigError(msg)
            put(self, name, value)
        for name in ("eps_abs", "eps_rel"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0:
                msg = f"{name} must be > 0, got {value}"
                raise MpcConfigError(msg)
            put(self, name, value)
        if int(self.max_iter) < 1:
            msg = f"max_iter must be >= 1, got {self.max_iter}"
            raise MpcConfigError(msg)
        put(self, "max_iter", int(self.max_iter))
        if self.active_set_max_iter is None:
            soft = np.isfinite(self.soft_output_min) | np.isfinite(self.soft_output_max)
            put(self, "active_set_max_iter", 4 * (n_c * n_u + int(np.count_nonzero(soft))))
        elif int(self.active_set_max_iter) < 1:
            msg = f"active_set_max_iter must be >= 1, got {self.active_set_max_iter}"
            raise MpcConfigError(msg)
        put(self, "active_set_max_iter", int(self.active_set_max_iter))
        put(self, "active_set", bool(self.active_set))


@dataclass(frozen=True, eq=False)
class MpcResult:
    """Outcome of one MPC step.

    Attributes:
        first_move: input to apply now (n_u); the safe move on a fallback.
        predicted_output: ``y[1..n_p]`` (n_p x n_y) of the plan (of the safe move on fallback).
        predicted_state: ``x[0..n_p]`` ((n_p + 1) x n_x).
        planned_input: ``u[0..n_p-1]`` (n_p x n_u), held after ``n_c``.
        status: OSQP status text (or why OSQP was not called).
        status_val: OSQP status value (0 when OSQP was not called).
        iterations: OSQP iterations.
        solve_time_s: wall time of the OSQP update and solve, s.
        cost: objective incl. the constant terms (NaN on fallback).
        fallback: the safe move was returned instead of the optimum.
        reason: why (empty when nominal).
        slack: soft-bound slack per output (n_y, zero where no soft bound).
        exact: the KKT conditions of the QP were verified on an active set: the plan is the
            QP's optimum to rounding (not only to OSQP's tolerances).
        active_set_iterations: KKT solves of the active-set method in this step.
    """

    first_move: FloatArray
    predicted_output: FloatArray
    predicted_state: FloatArray
    planned_input: FloatArray
    status: str
    status_val: int
    iterations: int
    solve_time_s: float
    cost: float
    fallback: bool
    reason: str
    slack: FloatArray
    exact: bool = False
    active_set_iterations: int = 0


# Tolerances of the KKT check, relative to the problem's scale (the scaled QP is O(1)).
_PRIMAL_TOL = 1e-9
_DUAL_TOL = 1e-9
_INVERSE_TOL = 1e-9
# condensed models kept (least recently used dropped first)
_MODEL_CACHE_SIZE = 8
_OSQP_ACTIVE_TOL = 1e-7


def _matrix_powers(a: FloatArray, count: int) -> FloatArray:
    """``a^0 .. a^(count - 1)`` stacked (count x n x n), by doubling (~log2(count) products)."""
    n = a.shape[0]
    out = np.empty((count, n, n))
    out[0] = np.eye(n)
    if count > 1:
        out[1] = a
    filled = min(count, 2)
    while filled < count:
        take = min(filled, count - filled)
        out[filled : filled + take] = out[:take] @ (out[filled - 1] @ a)
        filled += take
    return out


def _shifted_rows(start: int, blocks: int, size: int) -> NDArray[np.int64]:
    """Row of block ``b + 1`` for each row of ``blocks`` blocks of ``size`` rows from ``start``.

    The last block keeps its own rows: a plan one step later, seen from the new step.
    """
    src = np.minimum(np.arange(blocks) + 1, blocks - 1)
    return start + (src[:, None] * size + np.arange(size)[None, :]).ravel()


@dataclass(frozen=True, eq=False)
class ActiveSetSolution:
    """The optimum of a QP, verified on its active set.

    Attributes:
        v: the minimiser.
        active: the rows held at a bound.
        upper_bound: per held row, whether it is held at its upper bound (else the lower).
        lam: per held row, its multiplier in the one-sided form (>= 0).
        n_rows: the number of rows ``m`` of the QP.
        iterations: active-set iterations (one per equality solve or added/dropped row).
    """

    v: FloatArray
    active: NDArray[np.int64]
    upper_bound: NDArray[np.bool_]
    lam: FloatArray
    n_rows: int
    iterations: int

    @property
    def side(self) -> NDArray[np.int8]:
        """The active set per row: ``+1`` upper bound, ``-1`` lower bound, ``0`` free."""
        side = np.zeros(self.n_rows, np.int8)
        side[self.active] = np.where(self.upper_bound, 1, -1)
        return side

    @property
    def multipliers(self) -> FloatArray:
        """Per row ``y`` with ``H v + g + G' y = 0`` (> 0 at an upper bound, < 0 at a lower)."""
        y = np.zeros(self.n_rows)
        y[self.active] = np.where(self.upper_bound, self.lam, -self.lam)
        return y


class ActiveSetQp:
    """``min 1/2 v'Hv + g'v`` s.t. ``lower <= G v <= upper``, H positive definite, solved exactly.

    The dual active-set method of Goldfarb and Idnani (1983) with ``H^-1`` and ``H^-1 G'``
    computed once for ``H`` and ``G`` (they only change with the model), so that a solve
    for a new ``g`` and new bounds costs a few small products. It starts from the
    minimiser on a dual feasible working set (a guess, e.g. the previous step's active set,
    after dropping rows with negative multipliers; or none) and adds the most violated row,
    with partial steps that drop rows whose multiplier would change sign, until no row is
    violated. The result is then solved once more on its final active set alone (so it
    depends on that set only, not on the path) and accepted only when the KKT conditions
    hold: no row violated and the held rows at their bound to 1e-9 of the problem's scale,
    multipliers >= 0; stationarity holds by construction to the accuracy of ``H^-1``,
    which is checked once here (``|H H^-1 - I| <= 1e-9``).
    """

    def __init__(self, hessian: FloatArray, rows: FloatArray) -> None:
        """Factorise.

        Args:
            hessian: ``H`` (n x n), symmetric; ``ok`` is false unless it is positive definite
                and its inverse accurate.
            rows: ``G`` (m x n).
        """
        self.hessian = hessian
        self.rows = rows
        chol, info = lapack.dpotrf(hessian, lower=0, clean=1)
        chol_inv, info_inv = lapack.dtrtri(chol, lower=0)
        hinv = chol_inv @ chol_inv.T
        accurate = np.abs(hessian @ hinv - np.eye(hessian.shape[0])).max(initial=0.0)
        self.ok = info == 0 and info_inv == 0 and bool(accurate <= _INVERSE_TOL)
        self._hinv = hinv if self.ok else np.zeros_like(hessian)
        self._hinv_rows = rows @ self._hinv  # row i: (H^-1 G_i')'

    def _equality(
        self, v0: FloatArray, active: NDArray[np.int64], sign: FloatArray, bound: FloatArray
    ) -> tuple[FloatArray, FloatArray] | None:
        """Minimiser with the rows ``active`` held at ``bound``, and their multipliers.

        One-sided form ``n_j' v >= b_j`` with ``n_j = sign_j G_j``: ``H v + g = N' lam``,
        ``N v = b``, so ``lam = (N H^-1 N')^-1 (b - N v0)`` and ``v = v0 + H^-1 N' lam``.
        ``None`` when the held rows are linearly dependent.
        """
        if active.size == 0:
            return v0, np.zeros(0)
        normals = sign[:, None] * self.rows[active]
        hinv_normals = sign[:, None] * self._hinv_rows[active]
        _, lam, info = lapack.dposv(normals @ hinv_normals.T, bound - normals @ v0)
        if info != 0:
            return None
        return v0 + lam @ hinv_normals, lam

    def solve(
        self,
        gradient: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        side: NDArray[np.int8] | None = None,
        *,
        max_iter: int,
    ) -> tuple[ActiveSetSolution | None, int]:
        """Solve for ``g`` and the bounds.

        Args:
            gradient: ``g`` (n).
            lower: lower row bounds (m); ``-inf`` = none.
            upper: upper row bounds (m); ``inf`` = none.
            side: a guess of the active set per row (``+1`` upper, ``-1`` lower, ``0``
                free); ``None`` = start from the unconstrained minimiser.
            max_iter: active-set iterations at most.

        Returns:
            The verified solution (``None`` when ``H`` is not positive definite, the QP is
            infeasible, the iterations ran out or the final check failed) and the number of
            iterations.
        """
        if not self.ok:
            return None, 0
        rows, hinv_rows = self.rows, self._hinv_rows
        v0 = -(self._hinv @ gradient)
        # one-sided form n' v >= b: sign +1 holds the lower bound, -1 the upper one
        active = np.zeros(0, np.int64)
        signs = np.zeros(0)
        if side is not None:
            guess = side.nonzero()[0]
            at_upper = side[guess] > 0
            ok = np.isfinite(np.where(at_upper, upper[guess], lower[guess]))
            active, signs = guess[ok], 1.0 - 2.0 * at_upper[ok]
        iterations = 0
        # the minimiser on the guess, dropping rows until all multipliers are >= 0
        while True:
            iterations += 1
            bound = np.where(signs > 0, lower[active], -upper[active])
            solved = self._equality(v0, active, signs, bound)
            if solved is None:  # dependent guess: start from scratch
                active, signs = np.zeros(0, np.int64), np.zeros(0)
                solved = (v0, np.zeros(0))
            v, lam = solved
            if lam.size == 0 or lam.min() >= 0.0:
                break
            keep = np.arange(lam.size) != int(lam.argmin())
            active, signs = active[keep], signs[keep]
        value = rows @ v
        tol = _PRIMAL_TOL * (1.0 + float(abs(value).max(initial=0.0)))
        changed = False
        act, sgn = active.tolist(), signs.tolist()
        n = rows.shape[1]
        nrm, hnrm, schur = np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, 0))
        while True:
            slack_lo = value - lower
            slack_up = upper - value
            worst = np.minimum(slack_lo, slack_up)
            p = int(worst.argmin())
            if worst[p] >= -tol:
                break
            if not changed:  # the held rows' N, H^-1 N' (as rows), N H^-1 N', kept up to date
                changed = True
                nrm = signs[:, None] * rows[active]
                hnrm = signs[:, None] * hinv_rows[active]
                schur = nrm @ hnrm.T
            sign_p = 1.0 if slack_lo[p] < slack_up[p] else -1.0
            normal = sign_p * rows[p]
            direction = sign_p * hinv_rows[p]  # H^-1 n_p
            bound_p = lower[p] if sign_p > 0 else -upper[p]
            lam_p = 0.0
            while True:
                iterations += 1
                if iterations > max_iter:
                    return None, iterations
                if act:
                    coupling = nrm @ direction
                    _, r, info = lapack.dposv(schur, coupling)
                    if info != 0:
                        return None, iterations
                    z = direction - r @ hnrm
                else:
                    coupling = r = np.zeros(0)
                    z = direction
                curvature = float(z @ normal)
                t_dual, j = math.inf, -1
                blocking = (r > 0.0).nonzero()[0]
                if blocking.size:
                    ratios = lam[blocking] / r[blocking]
                    k = int(ratios.argmin())
                    t_dual, j = float(ratios[k]), int(blocking[k])
                dependent = curvature <= 1e-12 * float(direction @ normal)
                if dependent and j < 0:
                    return None, iterations  # infeasible
                t_primal = math.inf if dependent else (bound_p - float(normal @ v)) / curvature
                t = min(t_primal, t_dual)
                if not dependent:
                    v = v + t * z
                lam = lam - t * r
                lam_p += t
                if t_primal <= t_dual:  # add p
                    n_held = len(act)
                    grown = np.empty((n_held + 1, n_held + 1))
                    grown[:n_held, :n_held] = schur
                    grown[:n_held, n_held] = coupling
                    grown[n_held, :n_held] = coupling
                    grown[n_held, n_held] = float(direction @ normal)
                    schur = grown
                    nrm = np.vstack((nrm, normal))
                    hnrm = np.vstack((hnrm, direction))
                    act.append(p)
                    sgn.append(sign_p)
                    lam = np.append(lam, lam_p)
                    break
                keep = np.arange(len(act)) != j  # drop the blocking row j
                nrm, hnrm, lam = nrm[keep], hnrm[keep], lam[keep]
                schur = schur[keep][:, keep]
                del act[j], sgn[j]
            value = rows @ v
        active = np.asarray(act, dtype=np.int64)
        signs = np.asarray(sgn)
        bound = np.where(signs > 0, lower[active], -upper[active])
        if changed:  # clean solve on the final active set
            solved = self._equality(v0, active, signs, bound)
            if solved is None:
                return None, iterations
            v, lam = solved
            value = rows @ v
            if np.any(value < lower - tol) or np.any(value > upper + tol):
                return None, iterations
        if lam.size:  # KKT: multipliers >= 0, held rows at their bound
            held = signs * value[active] - bound
            if lam.min() < -_DUAL_TOL * (1.0 + float(abs(gradient).max())):
                return None, iterations
            if float(np.abs(held).max()) > tol:
                return None, iterations
        return ActiveSetSolution(
            v=v,
            active=active,
            upper_bound=signs < 0,
            lam=lam,
            n_rows=rows.shape[0],
            iterations=iterations,
        ), iterations


@dataclass(frozen=True, eq=False)
class _CondensedModel:
    """The parts of the condensed QP that depend only on the model ``A[k]``, ``B[k]``.

    With ``d = (x0, w)`` (``w`` one vector for a model constant over the horizon, else per
    stage): the states ``x[0..n_p]`` (stacked) are ``free_map @ d + gain @ u``; the weighted
    outputs' free response is
    ``cost_map @ d``, the shift of the inequality rows' bounds ``shift_map @ d``; ``qp``
    holds ``H`` and the rows ``G``.
    """

    lti: bool
    free_map: FloatArray
    gain: FloatArray
    cost_map: FloatArray
    weighted_gain: FloatArray
    shift_map: FloatArray
    qp: ActiveSetQp


@dataclass(frozen=True, eq=False)
class _CondensedQp:
    """One step's QP over ``v = (u[0..n_c-1], s)`` (scaled), the states eliminated.

    ``1/2 v'Hv + g'v + const`` is the MPC cost; ``drive`` is ``(x0, w)``.
    """

    model: _CondensedModel
    gradient: FloatArray
    lower: FloatArray
    upper: FloatArray
    const: float
    drive: FloatArray


class _CscBuilder:
    """Collects (row, col, value) entries; builds a CSC matrix that keeps explicit zeros."""

    def __init__(self) -> None:
        self.rows: list[NDArray[np.int64]] = []
        self.cols: list[NDArray[np.int64]] = []
        self.vals: list[FloatArray] = []
        self.count = 0

    def add(self, rows: ArrayLike, cols: ArrayLike, vals: ArrayLike) -> NDArray[np.int64]:
        """Add entries; returns their ids (to find their data positions later)."""
        r = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        c = np.broadcast_to(np.asarray(cols, dtype=np.int64), r.shape)
        v = np.broadcast_to(np.asarray(vals, dtype=float), r.shape)
        self.rows.append(r)
        self.cols.append(c.copy())
        self.vals.append(v.copy())
        ids = np.arange(self.count, self.count + r.size)
        self.count += r.size
        return ids

    def build(self, shape: tuple[int, int]) -> tuple[sp.csc_matrix, NDArray[np.int64]]:
        """The matrix and, per entry id, its position in ``data``."""
        rows = np.concatenate(self.rows) if self.rows else np.zeros(0, np.int64)
        cols = np.concatenate(self.cols) if self.cols else np.zeros(0, np.int64)
        vals = np.concatenate(self.vals) if self.vals else np.zeros(0)
        order = np.lexsort((rows, cols))
        keys = cols[order] * shape[0] + rows[order]
        if np.any(np.diff(keys) == 0):
            msg = "internal error: duplicate QP matrix entries"
            raise MpcConfigError(msg)
        indptr = np.searchsorted(cols[order], np.arange(shape[1] + 1)).astype(np.int64)
        mat = sp.csc_matrix((vals[order], rows[order], indptr), shape=shape)
        position = np.empty_like(order)
        position[order] = np.arange(order.size)
        return mat, position


class LtvMpc:
    """Linear time-varying MPC; the QP is built once in ``__init__``, ``step`` updates values."""

    def __init__(self, config: MpcConfig) -> None:
        """Build the sparse QP and set up OSQP.

        Args:
            config: sizes, horizons, weights, bounds and solver settings.
        """
        self.config = config
        cfg = config
        n_x, n_u, n_y = cfg.n_states, cfg.n_inputs, cfg.n_outputs
        n_p, n_c = cfg.prediction_horizon, cfg.control_horizon
        self._sx = np.asarray(cfg.state_scale)
        self._su = np.asarray(cfg.input_scale)
        self._sy = np.asarray(cfg.output_scale)
        self._c = np.asarray(cfg.output_matrix)
        # everything below is in scaled variables
        c_mat = self._c * self._sx[None, :] / self._sy[:, None]
        self._a_scale = self._sx[None, :] / self._sx[:, None]
        self._b_scale = self._su[None, :] / self._sx[:, None]
        self._w_out = np.asarray(cfg.output_weight) * self._sy**2
        self._r_w = np.asarray(cfg.input_rate_weight) * self._su**2
        self._u_min = cfg.input_min / self._su
        self._u_max = cfg.input_max / self._su
        self._du_min = cfg.input_rate_min / self._su
        self._du_max = cfg.input_rate_max / self._su
        soft = np.isfinite(cfg.soft_output_min) | np.isfinite(cfg.soft_output_max)
        hard = np.isfinite(cfg.output_min) | np.isfinite(cfg.output_max)
        rate = np.isfinite(cfg.input_rate_min) | np.isfinite(cfg.input_rate_max)
        self._soft_idx = np.flatnonzero(soft)
        n_s = self._soft_idx.size
        self._x_off = 0
        self._u_off = (n_p + 1) * n_x
        self._s_off = self._u_off + n_c * n_u
        n_var = self._s_off + n_s
        self._n_var = n_var
        stage_block = np.minimum(np.arange(n_p), n_c - 1)
        self._stage_block = stage_block

        # --- cost (upper triangle of P) ---
        pb = _CscBuilder()
        w_out = np.diag(self._w_out)
        q_state = 2.0 * c_mat.T @ w_out @ c_mat
        self._qr = -2.0 * w_out @ c_mat  # maps a reference r to the state part of q
        iu, ju = np.triu_indices(n_x)
        for k in range(1, n_p + 1):
            fac = cfg.terminal_weight_factor if k == n_p else 1.0
            base = self._x_off + k * n_x
            pb.add(base + iu, base + ju, fac * q_state[iu, ju])
        mult = np.ones(n_c)
        mult[-1] = n_p - n_c + 1
        r_w = self._r_w
        s_w = np.asarray(cfg.input_weight) * self._su**2
        for j in range(n_c):
            base = self._u_off + j * n_u
            after = 1.0 if j < n_c - 1 else 0.0
            diag = 2.0 * (mult[j] * s_w + r_w * (1.0 + after))
            pb.add(base + np.arange(n_u), base + np.arange(n_u), diag)
            if j > 0:
                pb.add(base - n_u + np.arange(n_u), base + np.arange(n_u), -2.0 * r_w)
        if n_s:
            idx = self._s_off + np.arange(n_s)
            pb.add(idx, idx, 2.0 * cfg.soft_weight_quadratic)
        p_mat, _ = pb.build((n_var, n_var))

        # --- constraints ---
        ab = _CscBuilder()
        row = 0
        lower: list[FloatArray] = []
        upper: list[FloatArray] = []
        # initial state
        ab.add(row + np.arange(n_x), self._x_off + np.arange(n_x), 1.0)
        self._init_rows = slice(row, row + n_x)
        lower.append(np.zeros(n_x))
        upper.append(np.zeros(n_x))
        row += n_x
        # dynamics: A x_k + B u_j(k) - x_{k+1} = -w_k
        a_r, a_c = np.nonzero(np.asarray(cfg.state_pattern))
        b_r, b_c = np.nonzero(np.asarray(cfg.input_pattern))
        self._a_rc = (a_r, a_c)
        self._b_rc = (b_r, b_c)
        a_ids, b_ids = [], []
        self._dyn_rows = slice(row, row + n_p * n_x)
        for k in range(n_p):
            xk = self._x_off + k * n_x
            a_ids.append(ab.add(row + a_r, xk + a_c, 1.0))
            b_ids.append(ab.add(row + b_r, self._u_off + stage_block[k] * n_u + b_c, 1.0))
            ab.add(row + np.arange(n_x), xk + n_x + np.arange(n_x), -1.0)
            row += n_x
        lower.append(np.zeros(n_p * n_x))
        upper.append(np.zeros(n_p * n_x))
        # inequality rows (the condensed QP of the active-set method has exactly these);
        # shifted: the row of the same constraint one stage later (warm start)
        self._ineq0 = row
        shifted = [_shifted_rows(0, n_c, n_u)]
        out_rows: list[int] = []
        out_idx: list[int] = []
        # input bounds
        ab.add(row + np.arange(n_c * n_u), self._u_off + np.arange(n_c * n_u), 1.0)
        lower.append(np.tile(self._u_min, n_c))
        upper.append(np.tile(self._u_max, n_c))
        row += n_c * n_u
        # input rate bounds (row block j: u_j - u_{j-1}; u_{-1} = u_prev)
        self._rate_rows: slice | None = None
        if np.any(rate):
            self._rate_rows = slice(row, row + n_u)
            shifted.append(_shifted_rows(row - self._ineq0, n_c, n_u))
            for j in range(n_c):
                base = self._u_off + j * n_u
                ab.add(row + np.arange(n_u), base + np.arange(n_u), 1.0)
                if j > 0:
                    ab.add(row + np.arange(n_u), base - n_u + np.arange(n_u), -1.0)
                row += n_u
            lower.append(np.tile(self._du_min, n_c))
            upper.append(np.tile(self._du_max, n_c))
        # hard output bounds
        hard_idx = np.flatnonzero(hard)
        self._hard_idx = hard_idx
        self._hard_rows = slice(row, row + n_p * hard_idx.size)
        shifted.append(_shifted_rows(row - self._ineq0, n_p, hard_idx.size))
        for k in range(1, n_p + 1):
            for i in hard_idx:
                nz = np.flatnonzero(c_mat[i])
                ab.add(row, self._x_off + k * n_x + nz, c_mat[i, nz])
                out_rows.append(row - self._ineq0)
                out_idx.append((k - 1) * n_y + i)
                row += 1
        lower.append(np.tile(cfg.output_min[hard_idx] / self._sy[hard_idx], n_p))
        upper.append(np.tile(cfg.output_max[hard_idx] / self._sy[hard_idx], n_p))
        # soft output bounds: y_i + s_i >= lo_i and y_i - s_i <= hi_i
        self._soft_rows = slice(row, row + 2 * n_p * n_s)
        shifted.append(_shifted_rows(row - self._ineq0, n_p, 2 * n_s))
        for k in range(1, n_p + 1):
            for m, i in enumerate(self._soft_idx):
                nz = np.flatnonzero(c_mat[i])
                for sign in (1.0, -1.0):
                    ab.add(row, self._x_off + k * n_x + nz, c_mat[i, nz])
                    ab.add(row, self._s_off + m, sign)
                    out_rows.append(row - self._ineq0)
                    out_idx.append((k - 1) * n_y + i)
                    row += 1
        s_y = self._sy[self._soft_idx]
        soft_lo = np.column_stack(
            [cfg.soft_output_min[self._soft_idx] / s_y, np.full(n_s, -np.inf)]
        ).ravel()
        soft_hi = np.column_stack(
            [np.full(n_s, np.inf), cfg.soft_output_max[self._soft_idx] / s_y]
        ).ravel()
        lower.append(np.tile(soft_lo, n_p))
        upper.append(np.tile(soft_hi, n_p))
        # slack >= 0
        if n_s:
            shifted.append(row - self._ineq0 + np.arange(n_s))
            ab.add(row + np.arange(n_s), self._s_off + np.arange(n_s), 1.0)
            lower.append(np.zeros(n_s))
            upper.append(np.full(n_s, np.inf))
            row += n_s
        a_mat, position = ab.build((row, n_var))
        self._a_pos = position[np.concatenate(a_ids)].reshape(n_p, a_r.size)
        self._b_pos = position[np.concatenate(b_ids)].reshape(n_p, b_r.size)
        self._ax = a_mat.data.copy()
        self._a_template = a_mat
        self._p_mat = p_mat
        self._l = np.concatenate(lower)
        self._u = np.concatenate(upper)
        self._q = np.zeros(n_var)
        self._q[self._s_off :] = cfg.soft_weight_linear
        self._last_a: FloatArray | None = None
        self._last_b: FloatArray | None = None
        self._osqp_ax_current = True
        self._pending: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._init_condensed(p_mat, a_mat, np.concatenate(shifted), out_rows, out_idx)
        # the values OSQP is set up with (its scaling derives from them): the same on reset
        self._setup_values = (a_mat.copy(), self._q.copy(), self._l.copy(), self._u.copy())
        self._setup_solver()

    def _init_condensed(
        self,
        p_mat: sp.csc_matrix,
        a_mat: sp.csc_matrix,
        shifted: NDArray[np.int64],
        out_rows: list[int],
        out_idx: list[int],
    ) -> None:
        """The parts of the condensed QP that do not change (from the sparse QP itself).

        Args:
            p_mat: upper triangle of the sparse cost matrix.
            a_mat: the sparse constraint matrix (its input and slack columns are constant in
                the inequality rows).
            shifted: per inequality row, the row of the same constraint one stage later.
            out_rows: the inequality rows on an output, ...
            out_idx: ... and which output ``(k - 1) n_y + i`` of stage ``k`` they bound.
        """
        cfg = self.config
        n_u = cfg.n_inputs
        n_p, n_c = cfg.prediction_horizon, cfg.control_horizon
        self._n_u_vars = n_c * n_u
        self._a_mask = self._a_scale * np.asarray(cfg.state_pattern, float)
        self._b_mask = self._b_scale * np.asarray(cfg.input_pattern, float)
        p_full = (p_mat + p_mat.T - sp.diags(p_mat.diagonal())).tocsc()
        self._h_static = p_full[self._u_off :, self._u_off :].toarray()
        self._g_static = self._q[self._u_off :].copy()  # the slack's linear weight
        self._rows_static = a_mat[self._ineq0 :, self._u_off :].toarray()
        if shifted.size != self._rows_static.shape[0]:
            msg = "internal error: the shift table does not match the inequality rows"
            raise MpcConfigError(msg)
        self._shift = shifted
        self._out_rows = np.asarray(out_rows, dtype=np.int64)
        self._out_idx = np.asarray(out_idx, dtype=np.int64)
        fac = np.ones(n_p)
        fac[-1] = cfg.terminal_weight_factor
        weights = (fac[:, None] * self._w_out[None, :]).ravel()
        self._cost_idx = np.flatnonzero(weights > 0)
        self._cost_w = weights[self._cost_idx]
        # LTI input response, gathered from the doubling's columns (see _condensed_model):
        # block j < n_c - 1 acts on x[k] through A^(k-1-j) B, the held last block through
        # S_(k-n_c+1) B; S_0 B = 0 stands for "no effect"
        n_x, n_y = cfg.n_states, cfg.n_outputs
        width = 2 * n_x + 2 * n_u
        k = np.arange(n_p + 1)[:, None]
        j = np.arange(n_c)[None, :]
        zero = 2 * n_x + n_u
        col = np.where(k - 1 - j >= 0, (k - 1 - j) * width + 2 * n_x, zero)
        held = k[:, 0] - n_c + 1
        col[:, -1] = np.where(held >= 1, held * width + zero, zero)
        col = col[:, None, :, None] + np.arange(n_u)[None, None, None, :]  # (k, 1, j, c)
        row_len = (n_p + 1) * width
        self._lti_gather = (np.arange(n_x)[None, :, None, None] * row_len + col).reshape(
            (n_p + 1) * n_x, n_c * n_u
        )
        self._lti_gather_y = (np.arange(n_y)[None, :, None, None] * row_len + col[1:]).reshape(
            n_p * n_y, n_c * n_u
        )
        self._block_cols = [slice(b * n_u, (b + 1) * n_u) for b in self._stage_block]
        self._c_scaled = self._c * self._sx[None, :] / self._sy[:, None]
        self._side: NDArray[np.int8] | None = None
        self._model: _CondensedModel | None = None
        self._model_current = False
        self._models: dict[tuple[bool, bytes, bytes], _CondensedModel] = {}
        self._last_condensed: _CondensedQp | None = None

    def reset(self) -> None:
        """Forget the warm start and OSQP's adapted step size: set the solver up anew.

        Afterwards a solve depends only on its own data, not on what was solved before:
        controllers call it when they (re)activate, so that a weld's result does not depend on
        the steps solved before it (lock-step runs stay identical for a seed). Resetting OSQP's
        warm start and rho in place is not enough for that: its factorisation keeps rounding
        differences of the earlier updates.
        """
        self._setup_solver()

    def _setup_solver(self) -> None:
        """Create the OSQP solver on the QP's values (once: later steps update values)."""
        cfg = self.config
        a_mat, q, lower, upper = self._setup_values
        self._last_a = self._last_b = None
        self._osqp_ax_current = False
        self._side = None
        self._model = None
        self._model_current = False
        self._models = {}
        self._solver = osqp.OSQP(algebra="builtin")  # the default probes for other algebras
        self._solver.setup(
            self._p_mat,
            q,
            a_mat,
            lower,
            upper,
            eps_abs=cfg.eps_abs,
            eps_rel=cfg.eps_rel,
            max_iter=cfg.max_iter,
            polishing=cfg.polish,
            warm_starting=True,
            verbose=False,
            **dict(cfg.solver_settings),
        )

    def qp_data(self) -> tuple[sp.csc_matrix, FloatArray, sp.csc_matrix, FloatArray, FloatArray]:
        """The QP of the last step ``(P upper triangle, q, A, l, u)`` in scaled variables.

        For solving it with another solver (benchmarks); the first move is
        ``x[first_move_index]`` times ``config.input_scale``.
        """
        self._write_pending()
        a_mat = self._a_template.copy()
        a_mat.data = self._ax.copy()
        return self._p_mat.copy(), self._q.copy(), a_mat, self._l.copy(), self._u.copy()

    def condensed_qp_data(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray] | None:
        """The condensed QP of the last step ``(H, g, G, lower, upper)``, scaled.

        ``min 1/2 v'Hv + g'v`` s.t. ``lower <= G v <= upper`` over ``v = (u[0..n_c-1], s)``
        (the states eliminated; the same optimum as :meth:`qp_data`); the first move is
        ``v[:n_u]`` times ``config.input_scale``. ``None`` when the last step did not
        condense (``active_set`` off, or no finite data).
        """
        qp = self._last_condensed
        if qp is None:
            return None
        return (
            qp.model.qp.hessian.copy(),
            qp.gradient.copy(),
            qp.model.qp.rows.copy(),
            qp.lower.copy(),
            qp.upper.copy(),
        )

    @property
    def first_move_index(self) -> slice:
        """Where the first move sits in the QP variables."""
        return slice(self._u_off, self._u_off + self.config.n_inputs)

    @property
    def n_variables(self) -> int:
        """Number of QP variables."""
        return self._n_var

    @property
    def n_constraints(self) -> int:
        """Number of QP constraint rows."""
        return self._l.size

    def _set_bounds(self, soft: bool, low: ArrayLike | None, high: ArrayLike | None) -> None:
        """Write the hard (or soft) output bounds of this step into ``l`` and ``u``."""
        cfg = self.config
        n_y, n_p = cfg.n_outputs, cfg.prediction_horizon
        if soft:
            idx, rows = self._soft_idx, self._soft_rows
            lo_cfg, hi_cfg = cfg.soft_output_min, cfg.soft_output_max
        else:
            idx, rows = self._hard_idx, self._hard_rows
            lo_cfg, hi_cfg = cfg.output_min, cfg.output_max
        scale = self._sy[idx]
        scaled = []
        for value, name in ((low, "lower output bound"), (high, "upper output bound")):
            arr = np.asarray((lo_cfg, hi_cfg)[len(scaled)] if value is None else value, float)
            if arr.shape == (n_y,):
                tiled = np.empty((n_p, idx.size))
                tiled[...] = arr[idx] / scale
                scaled.append(tiled.ravel())
            elif arr.shape == (n_p, n_y):
                scaled.append((arr[:, idx] / scale).ravel())
            else:
                msg = f"{name} must have shape {(n_y,)} or {(n_p, n_y)}, got {arr.shape}"
                raise MpcDataError(msg)
        lo_s, hi_s = scaled
        if not (lo_s <= hi_s).all():  # also false for NaN
            msg = "step output bounds are NaN or crossed"
            raise MpcDataError(msg)
        if soft:
            self._l[rows.start : rows.stop : 2] = lo_s
            self._u[rows.start + 1 : rows.stop : 2] = hi_s
        else:
            self._l[rows] = lo_s
            self._u[rows] = hi_s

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
            predicted_output=states[1:] @ self._c.T,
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
            or OSQP does not report ``OSQP_SOLVED``.
        """
        cfg = self.config
        n_x, n_u, n_y = cfg.n_states, cfg.n_inputs, cfg.n_outputs
        n_p, n_c = cfg.prediction_horizon, cfg.control_horizon
        safe = cfg.safe_input if safe_input is None else _vector(safe_input, n_u, "safe_input")
        x0_v = np.asarray(x0, dtype=float)
        if x0_v.shape != (n_x,):
            msg = f"x0 must have shape ({n_x},), got {x0_v.shape}"
            raise MpcDataError(msg)
        a_in = np.asarray(a, dtype=float)
        b_in = np.asarray(b, dtype=float)
        w_in = np.zeros(n_x) if affine is None else np.asarray(affine, dtype=float)
        r_in = np.asarray(reference, dtype=float)
        a_k = self._stages(a_in, (n_x, n_x), "a")
        b_k = self._stages(b_in, (n_x, n_u), "b")
        w_k = self._stages(w_in, (n_x,), "affine")
        r_k = self._stages(r_in, (n_y,), "reference")
        u_prev = safe if previous_input is None else np.asarray(previous_input, dtype=float)
        if u_prev.shape != (n_u,):
            msg = f"previous_input must have shape ({n_u},), got {u_prev.shape}"
            raise MpcDataError(msg)
        data = (x0_v, a_in, b_in, w_in, r_in, u_prev)
        if not all(np.isfinite(arr).all() for arr in data):
            names = ("x0", "a", "b", "affine", "reference", "previous_input")
            bad = [n for n, arr in zip(names, data, strict=True) if not np.all(np.isfinite(arr))]
            self._last_condensed = None
            return self._fallback(
                f"non-finite MPC data: {', '.join(bad)}",
                "not solved: non-finite data",
                0,
                x0=x0_v,
                a=np.nan_to_num(a_k),
                b=np.nan_to_num(b_k),
                affine=np.nan_to_num(w_k),
                safe=safe,
            )
        t0 = time.perf_counter()
        if (
            self._last_a is None
            or not np.array_equal(a_in, self._last_a)
            or not np.array_equal(b_in, self._last_b)
        ):
            a_r, a_c = self._a_rc
            b_r, b_c = self._b_rc
            self._ax[self._a_pos] = a_k[:, a_r, a_c] * self._a_scale[a_r, a_c]
            self._ax[self._b_pos] = b_k[:, b_r, b_c] * self._b_scale[b_r, b_c]
            self._last_a, self._last_b = a_in.copy(), b_in.copy()
            self._osqp_ax_current = False
            self._model_current = False
        x0_s = x0_v / self._sx
        u_prev_s = u_prev / self._su
        w_s = w_k / self._sx
        r_s = r_k / self._sy
        if self._rate_rows is not None:
            self._l[self._rate_rows] = u_prev_s + self._du_min
            self._u[self._rate_rows] = u_prev_s + self._du_max
        if output_min is not None or output_max is not None:
            self._set_bounds(False, output_min, output_max)
        if soft_output_min is not None or soft_output_max is not None:
            self._set_bounds(True, soft_output_min, soft_output_max)
        # the rows and costs only OSQP needs are written when OSQP (or qp_data) needs them
        self._pending = (x0_s, w_s, r_s, u_prev_s)

        exact: ActiveSetSolution | None = None
        qp: _CondensedQp | None = None
        as_iter = 0
        if cfg.active_set:
            lti = a_in.ndim == 2 and b_in.ndim == 2 and w_in.ndim == 1
            qp = self._condense(x0_s, a_k, b_k, w_s, r_s, u_prev_s, lti=lti)
            if self._side is not None:
                exact, as_iter = self._active_set(qp, self._side[self._shift])
        self._last_condensed = qp
        osqp_iter = 0
        if exact is None:
            info, sol = self._solve_osqp()
            osqp_iter = int(info.iter)
            if info.status_val != osqp.SolverStatus.OSQP_SOLVED:
                self._side = None
                return self._fallback(
                    f"solver status {info.status} ({info.status_val}): safe move",
                    str(info.status),
                    int(info.status_val),
                    x0=x0_v,
                    a=a_k,
                    b=b_k,
                    affine=w_k,
                    safe=safe,
                    iterations=osqp_iter + as_iter,
                    solve_time_s=time.perf_counter() - t0,
                )
            if qp is not None:
                guess = self._osqp_side(sol.y[self._ineq0 :], qp)
                exact, more = self._active_set(qp, guess)
                as_iter += more
                self._side = guess if exact is None else exact.side
        else:
            self._side = exact.side
        iterations = osqp_iter + as_iter
        if exact is not None and qp is not None:
            u_s = exact.v[: self._n_u_vars]
            model = qp.model
            states_s = (model.free_map @ qp.drive + model.gain @ u_s).reshape(n_p + 1, n_x)
            slack_s = exact.v[self._n_u_vars :]
            hess = qp.model.qp.hessian
            cost = float(0.5 * exact.v @ hess @ exact.v + qp.gradient @ exact.v + qp.const)
            status, status_val = "solved", int(osqp.SolverStatus.OSQP_SOLVED)
        else:
            x_sol = sol.x
            states_s = x_sol[self._x_off : self._u_off].reshape(n_p + 1, n_x)
            u_s = x_sol[self._u_off : self._s_off]
            slack_s = x_sol[self._s_off :]
            fac = np.ones(n_p)
            fac[-1] = cfg.terminal_weight_factor
            cost = float(info.obj_val) + float(np.sum(fac[:, None] * self._w_out * r_s**2))
            cost += float(np.sum(self._r_w * u_prev_s**2))
            status, status_val = str(info.status), int(info.status_val)
        solve_time_s = time.perf_counter() - t0
        states = states_s * self._sx
        blocks = u_s.reshape(n_c, n_u) * self._su
        first = np.minimum(np.maximum(blocks[0], cfg.input_min), cfg.input_max)
        slack = np.zeros(n_y)
        slack[self._soft_idx] = slack_s
        return MpcResult(
            first_move=first,
            predicted_output=states[1:] @ self._c.T,
            predicted_state=states,
            planned_input=blocks[self._stage_block],
            status=status,
            status_val=status_val,
            iterations=iterations,
            solve_time_s=solve_time_s,
            cost=cost,
            fallback=False,
            reason="",
            slack=slack,
            exact=exact is not None,
            active_set_iterations=as_iter,
        )

    def _write_pending(self) -> None:
        """Write this step's initial state, affine term and references into the sparse QP."""
        if self._pending is None:
            return
        x0_s, w_s, r_s, u_prev_s = self._pending
        self._pending = None
        cfg = self.config
        n_x, n_u = cfg.n_states, cfg.n_inputs
        self._l[self._init_rows] = x0_s
        self._u[self._init_rows] = x0_s
        minus_w = -w_s.ravel()
        self._l[self._dyn_rows] = minus_w
        self._u[self._dyn_rows] = minus_w
        q_x = r_s @ self._qr
        q_x[-1] *= cfg.terminal_weight_factor
        self._q[self._x_off + n_x : self._u_off] = q_x.ravel()
        self._q[self._u_off : self._u_off + n_u] = -2.0 * self._r_w * u_prev_s

    def _solve_osqp(self) -> tuple[Any, Any]:
        """Hand this step's values to OSQP (``Ax`` only when it changed) and solve."""
        self._write_pending()
        if self._osqp_ax_current:
            self._solver.update(q=self._q, l=self._l, u=self._u)
        else:
            self._solver.update(q=self._q, l=self._l, u=self._u, Ax=self._ax)
            self._osqp_ax_current = True
        res = self._solver.solve(raise_error=False)
        return res.info, res

    def _condensed_model(self, a_k: FloatArray, b_k: FloatArray, *, lti: bool) -> _CondensedModel:
        """The model part of the condensed QP (rebuilt only when ``A``, ``B`` change).

        A model constant over the horizon (``lti``) takes the powers ``A^k`` and ``A^k B``
        by doubling (~log2(n_p) products, no loop over the stages); a time-varying one the
        stage recursion of the sensitivities to ``x0``, ``w`` and ``u``.
        """
        cfg = self.config
        n_x, n_u, n_y = cfg.n_states, cfg.n_inputs, cfg.n_outputs
        n_p = cfg.prediction_horizon
        n_uv = self._n_u_vars
        eye = np.eye(n_x)
        if lti:
            # aug^k [X; Y] = [A^k X + S_k Y; Y] with aug = [[A, I], [0, I]], S_k = sum_{m<k} A^m:
            # the columns k width + (.) of ``seq`` are A^k, S_k, A^k B, S_k B
            width = 2 * n_x + 2 * n_u
            aug = np.zeros((2 * n_x, 2 * n_x))
            aug[:n_x, :n_x] = a_k[0] * self._a_mask
            aug[:n_x, n_x:] = eye
            aug[n_x:, n_x:] = eye
            b_s = b_k[0] * self._b_mask
            seq = np.zeros((2 * n_x, (n_p + 1) * width))
            seq[:n_x, :n_x] = eye
            seq[n_x:, n_x : 2 * n_x] = eye
            seq[:n_x, 2 * n_x : 2 * n_x + n_u] = b_s
            seq[n_x:, 2 * n_x + n_u : width] = b_s
            filled, power = 1, aug
            while filled < n_p + 1:
                take = min(filled, n_p + 1 - filled)
                seq[:, filled * width : (filled + take) * width] = power @ seq[:, : take * width]
                filled += take
                power = power @ power
            top = seq[:n_x]
            free_map = (
                top.reshape(n_x, n_p + 1, width)[:, :, : 2 * n_x]
                .transpose(1, 0, 2)
                .reshape(-1, 2 * n_x)
            )
            gain = top.ravel()[self._lti_gather]  # (n_p + 1) n_x x n_c n_u
            y_gain = (self._c_scaled @ top).ravel()[self._lti_gather_y]
        else:
            a_s = a_k * self._a_mask
            b_s = b_k * self._b_mask
            n_free = n_x + n_p * n_x
            sens = np.zeros((n_p + 1, n_x, n_free + n_uv))
            sens[0, :, :n_x] = eye
            for k in range(n_p):
                nxt = a_s[k] @ sens[k]
                nxt[:, n_x + k * n_x : n_x + (k + 1) * n_x] += eye
                nxt[:, n_free + self._block_cols[k].start : n_free + self._block_cols[k].stop] += (
                    b_s[k]
                )
                sens[k + 1] = nxt
            free_map = sens[:, :, :n_free].reshape(-1, n_free)
            stacked = sens[1:, :, n_free:].transpose(1, 0, 2).reshape(n_x, n_p * n_uv)
            gain = sens[:, :, n_free:].reshape(-1, n_uv)
            y_gain = (
                (self._c_scaled @ stacked)
                .reshape(n_y, n_p, n_uv)
                .transpose(1, 0, 2)
                .reshape(-1, n_uv)
            )
        g_cost = y_gain[self._cost_idx]
        weighted = self._cost_w[:, None] * g_cost
        hessian = self._h_static.copy()
        hessian[:n_uv, :n_uv] += 2.0 * (g_cost.T @ weighted)
        rows = self._rows_static.copy()
        rows[self._out_rows, :n_uv] = y_gain[self._out_idx]
        n_drive = free_map.shape[1]
        y_map = (self._c_scaled @ free_map[n_x:].reshape(n_p, n_x, n_drive)).reshape(-1, n_drive)
        shift_map = np.zeros((rows.shape[0], n_drive))
        shift_map[self._out_rows] = y_map[self._out_idx]
        return _CondensedModel(
            lti=lti,
            free_map=free_map,
            gain=gain,
            cost_map=y_map[self._cost_idx],
            weighted_gain=weighted,
            shift_map=shift_map,
            qp=ActiveSetQp(hessian, rows),
        )

    def _condense(
        self,
        x0_s: FloatArray,
        a_k: FloatArray,
        b_k: FloatArray,
        w_s: FloatArray,
        r_s: FloatArray,
        u_prev_s: FloatArray,
        *,
        lti: bool,
    ) -> _CondensedQp:
        """This step's QP with the states eliminated, over ``v = (u[0..n_c-1], s)``.

        Its inequality rows are the sparse QP's, in the same order and scaling (so OSQP's
        multipliers are theirs); the bounds come from the sparse QP's ``l``, ``u``.
        """
        cfg = self.config
        model = self._model
        if model is None or model.lti != lti or not self._model_current:
            # a few recent models are kept: a scheduled model (quantised torque) takes only
            # a handful of values, so most steps find theirs
            key = (lti, a_k.tobytes(), b_k.tobytes())
            model = self._models.pop(key, None)
            if model is None:
                model = self._condensed_model(a_k, b_k, lti=lti)
            self._models[key] = model
            if len(self._models) > _MODEL_CACHE_SIZE:
                del self._models[next(iter(self._models))]
            self._model = model
            self._model_current = True
        drive = np.concatenate((x0_s, w_s[0] if lti else w_s.ravel()))
        err = model.cost_map @ drive - r_s.ravel()[self._cost_idx]
        gradient = self._g_static.copy()
        gradient[: self._n_u_vars] += 2.0 * (err @ model.weighted_gain)
        gradient[: cfg.n_inputs] -= 2.0 * self._r_w * u_prev_s
        const = float(self._cost_w @ err**2) + float(self._r_w @ u_prev_s**2)
        shift = model.shift_map @ drive
        return _CondensedQp(
            model=model,
            gradient=gradient,
            lower=self._l[self._ineq0 :] - shift,
            upper=self._u[self._ineq0 :] - shift,
            const=const,
            drive=drive,
        )

    def _active_set(
        self, qp: _CondensedQp, side: NDArray[np.int8] | None
    ) -> tuple[ActiveSetSolution | None, int]:
        """The exact solve of the condensed QP from the working set ``side``."""
        return qp.model.qp.solve(
            qp.gradient, qp.lower, qp.upper, side, max_iter=self.config.active_set_max_iter
        )

    @staticmethod
    def _osqp_side(y: FloatArray, qp: _CondensedQp) -> NDArray[np.int8]:
        """The working set OSQP found: the rows with a multiplier clearly off zero."""
        tol = _OSQP_ACTIVE_TOL * (1.0 + float(np.max(np.abs(y), initial=0.0)))
        side = np.zeros(y.size, np.int8)
        side[(y > tol) & np.isfinite(qp.upper)] = 1
        side[(y < -tol) & np.isfinite(qp.lower)] = -1
        return side
