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
initial state, the affine term, the references and the last input) and warm-starts OSQP.
A step whose status is not ``OSQP_SOLVED`` returns the safe move and says why.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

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
        n_x, n_u = cfg.n_states, cfg.n_inputs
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
        # input bounds
        ab.add(row + np.arange(n_c * n_u), self._u_off + np.arange(n_c * n_u), 1.0)
        lower.append(np.tile(self._u_min, n_c))
        upper.append(np.tile(self._u_max, n_c))
        row += n_c * n_u
        # input rate bounds (row block j: u_j - u_{j-1}; u_{-1} = u_prev)
        self._rate_rows: slice | None = None
        if np.any(rate):
            self._rate_rows = slice(row, row + n_u)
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
        for k in range(1, n_p + 1):
            for i in hard_idx:
                nz = np.flatnonzero(c_mat[i])
                ab.add(row, self._x_off + k * n_x + nz, c_mat[i, nz])
                row += 1
        lower.append(np.tile(cfg.output_min[hard_idx] / self._sy[hard_idx], n_p))
        upper.append(np.tile(cfg.output_max[hard_idx] / self._sy[hard_idx], n_p))
        # soft output bounds: y_i + s_i >= lo_i and y_i - s_i <= hi_i
        self._soft_rows = slice(row, row + 2 * n_p * n_s)
        for k in range(1, n_p + 1):
            for m, i in enumerate(self._soft_idx):
                nz = np.flatnonzero(c_mat[i])
                for sign in (1.0, -1.0):
                    ab.add(row, self._x_off + k * n_x + nz, c_mat[i, nz])
                    ab.add(row, self._s_off + m, sign)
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
        # the values OSQP is set up with (its scaling derives from them): the same on reset
        self._setup_values = (a_mat.copy(), self._q.copy(), self._l.copy(), self._u.copy())
        self._setup_solver()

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
        a_mat = self._a_template.copy()
        a_mat.data = self._ax.copy()
        return self._p_mat.copy(), self._q.copy(), a_mat, self._l.copy(), self._u.copy()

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
        n_y = cfg.n_outputs
        if soft:
            idx, rows = self._soft_idx, self._soft_rows
            lo_cfg, hi_cfg = cfg.soft_output_min, cfg.soft_output_max
        else:
            idx, rows = self._hard_idx, self._hard_rows
            lo_cfg, hi_cfg = cfg.output_min, cfg.output_max
        lo = self._stages(lo_cfg if low is None else low, (n_y,), "lower output bound")
        hi = self._stages(hi_cfg if high is None else high, (n_y,), "upper output bound")
        lo_s = lo[:, idx] / self._sy[idx]
        hi_s = hi[:, idx] / self._sy[idx]
        if np.any(np.isnan(lo_s)) or np.any(np.isnan(hi_s)) or np.any(lo_s > hi_s):
            msg = "step output bounds are NaN or crossed"
            raise MpcDataError(msg)
        if soft:
            self._l[rows.start : rows.stop : 2] = lo_s.ravel()
            self._u[rows.start + 1 : rows.stop : 2] = hi_s.ravel()
        else:
            self._l[rows] = lo_s.ravel()
            self._u[rows] = hi_s.ravel()

    def _stages(self, value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
        """``value`` as one array per stage: broadcast ``shape`` or ``(n_p, *shape)``."""
        arr = np.asarray(value, dtype=float)
        n_p = self.config.prediction_horizon
        if arr.shape == shape:
            return np.broadcast_to(arr, (n_p, *shape))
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
        a_k = self._stages(a, (n_x, n_x), "a")
        b_k = self._stages(b, (n_x, n_u), "b")
        w_k = self._stages(np.zeros(n_x) if affine is None else affine, (n_x,), "affine")
        r_k = self._stages(reference, (n_y,), "reference")
        u_prev = safe if previous_input is None else np.asarray(previous_input, dtype=float)
        if u_prev.shape != (n_u,):
            msg = f"previous_input must have shape ({n_u},), got {u_prev.shape}"
            raise MpcDataError(msg)
        data = (x0_v, a_k, b_k, w_k, r_k, u_prev)
        if not all(np.all(np.isfinite(arr)) for arr in data):
            names = ("x0", "a", "b", "affine", "reference", "previous_input")
            bad = [n for n, arr in zip(names, data, strict=True) if not np.all(np.isfinite(arr))]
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
        a_r, a_c = self._a_rc
        b_r, b_c = self._b_rc
        a_vals = a_k[:, a_r, a_c] * self._a_scale[a_r, a_c]
        b_vals = b_k[:, b_r, b_c] * self._b_scale[b_r, b_c]
        update: dict[str, FloatArray] = {}
        if (
            self._last_a is None
            or not np.array_equal(a_vals, self._last_a)
            or not np.array_equal(b_vals, self._last_b)
        ):
            self._ax[self._a_pos] = a_vals
            self._ax[self._b_pos] = b_vals
            self._last_a, self._last_b = a_vals.copy(), b_vals.copy()
            update["Ax"] = self._ax
        x0_s = x0_v / self._sx
        u_prev_s = u_prev / self._su
        self._l[self._init_rows] = x0_s
        self._u[self._init_rows] = x0_s
        minus_w = -(w_k / self._sx).ravel()
        self._l[self._dyn_rows] = minus_w
        self._u[self._dyn_rows] = minus_w
        if self._rate_rows is not None:
            self._l[self._rate_rows] = u_prev_s + self._du_min
            self._u[self._rate_rows] = u_prev_s + self._du_max
        r_s = r_k / self._sy
        if output_min is not None or output_max is not None:
            self._set_bounds(False, output_min, output_max)
        if soft_output_min is not None or soft_output_max is not None:
            self._set_bounds(True, soft_output_min, soft_output_max)
        q_x = r_s @ self._qr
        q_x[-1] *= cfg.terminal_weight_factor
        self._q[self._x_off + n_x : self._u_off] = q_x.ravel()
        self._q[self._u_off : self._u_off + n_u] = -2.0 * self._r_w * u_prev_s
        self._solver.update(q=self._q, l=self._l, u=self._u, **update)
        res = self._solver.solve(raise_error=False)
        solve_time_s = time.perf_counter() - t0
        info = res.info
        if info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return self._fallback(
                f"solver status {info.status} ({info.status_val}): safe move",
                str(info.status),
                int(info.status_val),
                x0=x0_v,
                a=a_k,
                b=b_k,
                affine=w_k,
                safe=safe,
                iterations=int(info.iter),
                solve_time_s=solve_time_s,
            )
        sol = res.x
        states = sol[self._x_off : self._u_off].reshape(n_p + 1, n_x) * self._sx
        blocks = sol[self._u_off : self._s_off].reshape(n_c, n_u) * self._su
        first = np.clip(blocks[0], cfg.input_min, cfg.input_max)
        slack = np.zeros(n_y)
        slack[self._soft_idx] = sol[self._s_off :]
        fac = np.ones(n_p)
        fac[-1] = cfg.terminal_weight_factor
        const = float(np.sum(fac[:, None] * self._w_out * r_s**2))
        const += float(np.sum(self._r_w * u_prev_s**2))
        return MpcResult(
            first_move=first,
            predicted_output=states[1:] @ self._c.T,
            predicted_state=states.copy(),
            planned_input=blocks[self._stage_block].copy(),
            status=str(info.status),
            status_val=int(info.status_val),
            iterations=int(info.iter),
            solve_time_s=solve_time_s,
            cost=float(info.obj_val) + const,
            fallback=False,
            reason="",
            slack=slack,
        )
