"""Dense QP solvers behind one seam: ``min 1/2 v'Hv + g'v`` s.t. ``lower <= G v <= upper``.

The MPC core (:mod:`fpj_control.core.mpc`) condenses each step to such a QP (a few dozen
variables) and hands it to a :class:`QpSolver`:

- :class:`DaqpSolver` (default): DAQP, the dual active-set solver of Arnström, Bemporad and
  Axehill (2022), warm-started from an active set (the MPC passes the previous step's set,
  shifted by one stage). One DAQP workspace per ``(H, G)`` pair is kept, so a new step with
  the same model only updates ``g`` and the bounds. Rows may be *soft* (DAQP's own soft
  constraints: a violation ``s`` of a soft row costs ``w s + q s^2 / 2``, ``w`` and ``q``
  the soft weights).
- :class:`OsqpSolver`: OSQP (ADMM), dense or sparse; the MPC's fallback on its sparse QP when
  DAQP does not report an optimum (iteration limit, numerical trouble, infeasible).

Infinite bounds mean "no bound". Bounds equal at both sides are equalities.
"""

from __future__ import annotations

import enum
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Protocol

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
SideArray = NDArray[np.int8]

# DAQP's constraint flags (``sense``) and exit flags (see DAQP's documentation)
_DAQP_ACTIVE = 1
_DAQP_LOWER = 2
_DAQP_SOFT = 8
_DAQP_OPTIMAL = 1
_DAQP_SOFT_OPTIMAL = 2
_DAQP_INFEASIBLE = -1
_DAQP_ITERATION_LIMIT = -4
# OSQP's multipliers below this (relative to the largest) count as zero (row free)
_OSQP_ACTIVE_TOL = 1e-7


class QpStatus(enum.Enum):
    """Outcome of one solve."""

    OPTIMAL = "optimal"
    SOFT_OPTIMAL = "optimal, soft rows violated"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration limit"
    FAILED = "failed"

    @property
    def solved(self) -> bool:
        """The solution is the QP's optimum (to the solver's tolerances)."""
        return self in (QpStatus.OPTIMAL, QpStatus.SOFT_OPTIMAL)


@dataclass(frozen=True, eq=False)
class QpSolution:
    """The result of one solve.

    Attributes:
        x: the minimiser (n); meaningless unless ``status.solved``.
        multipliers: per row ``y`` with ``H x + g + G' y = 0`` (> 0 at an upper bound, < 0 at
            a lower bound, 0 when free).
        side: the active set per row: ``+1`` upper bound, ``-1`` lower bound, ``0`` free.
        status: the outcome.
        status_text: the status text ("solved" for an optimum, as in the MPC diagnostics).
        status_val: the solver's own status value.
        iterations: solver iterations.
        solver: which solver produced this ("daqp", "osqp").
    """

    x: FloatArray
    multipliers: FloatArray
    side: SideArray
    status: QpStatus
    status_text: str
    status_val: int
    iterations: int
    solver: str


class QpSolver(Protocol):
    """A dense QP solver; one instance serves a sequence of QPs of one MPC."""

    def solve(
        self,
        hessian: FloatArray,
        gradient: FloatArray,
        rows: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        warm: SideArray | None = None,
    ) -> QpSolution:
        """Solve ``min 1/2 x'Hx + g'x`` s.t. ``lower <= G x <= upper``.

        Args:
            hessian: ``H`` (n x n), symmetric positive (semi)definite. Pass the *same array
                object* again for the same matrix: solvers keep their factorisation per object.
            gradient: ``g`` (n).
            rows: ``G`` (m x n); like ``hessian``, the same object for the same matrix.
            lower: lower row bounds (m), ``-inf`` = none.
            upper: upper row bounds (m), ``inf`` = none.
            warm: a guess of the active set per row (``+1`` upper, ``-1`` lower, ``0`` free);
                ``None`` = from scratch. Solvers that cannot use it ignore it.
        """
        ...

    def reset(self) -> None:
        """Forget every factorisation and warm start (the next solve is as on a new solver)."""
        ...


def failed_solution(n: int, m: int, text: str, value: int, solver: str) -> QpSolution:
    """A solve that produced nothing (``n`` variables, ``m`` rows): status FAILED, ``text``."""
    return QpSolution(
        x=np.full(n, np.nan),
        multipliers=np.zeros(m),
        side=np.zeros(m, np.int8),
        status=QpStatus.FAILED,
        status_text=text,
        status_val=value,
        iterations=0,
        solver=solver,
    )


def side_from_multipliers(y: FloatArray, lower: FloatArray, upper: FloatArray) -> SideArray:
    """The active set of multipliers ``y`` (sign convention of :class:`QpSolution`)."""
    side = np.zeros(y.size, np.int8)
    side[(y > 0.0) & (upper < np.inf)] = 1
    side[(y < 0.0) & (lower > -np.inf)] = -1
    return side


class DaqpSolver:
    """DAQP (dual active-set) with warm start from an active set; see :class:`QpSolver`."""

    def __init__(
        self,
        *,
        iter_limit: int = 1000,
        primal_tol: float = 1e-9,
        soft_rows: NDArray[np.bool_] | None = None,
        soft_weight_linear: float = 0.0,
        soft_weight_quadratic: float = 1e6,
        cache_size: int = 8,
    ) -> None:
        """Configure.

        Args:
            iter_limit: DAQP iterations per solve (>= 1).
            primal_tol: DAQP's primal feasibility tolerance (in the QP's own units).
            soft_rows: per row of ``G``, whether it is soft (DAQP's soft constraints);
                ``None`` = all hard. Must match ``m`` of every QP solved.
            soft_weight_linear: ``w``, the linear cost per unit violation of a soft row.
            soft_weight_quadratic: ``q``, the violation ``s`` also costs ``q s^2 / 2``.
            cache_size: DAQP workspaces kept (one per distinct ``(H, G)``).
        """
        if int(iter_limit) < 1:
            msg = f"iter_limit must be >= 1, got {iter_limit}"
            raise ValueError(msg)
        if not soft_weight_quadratic > 0.0 or not soft_weight_linear >= 0.0:
            msg = "soft weights: linear must be >= 0 and quadratic > 0"
            raise ValueError(msg)
        self._settings = {"iter_limit": int(iter_limit), "primal_tol": float(primal_tol)}
        self._soft = None if soft_rows is None else np.asarray(soft_rows, bool).copy()
        self._rho_soft = 1.0 / float(soft_weight_quadratic)
        self._w_soft = float(soft_weight_linear)
        self._cache_size = int(cache_size)
        self._models: OrderedDict[int, tuple[FloatArray, FloatArray, daqp.Model]] = OrderedDict()

    def reset(self) -> None:
        """Drop every DAQP workspace."""
        self._models.clear()

    def _sense(
        self, warm: SideArray | None, lower: FloatArray, upper: FloatArray
    ) -> NDArray[np.int32]:
        """DAQP's row flags: soft rows, and the warm active set (bounds that exist only)."""
        sense = np.zeros(lower.size, np.int32)
        if self._soft is not None:
            sense[self._soft] = _DAQP_SOFT
        if warm is not None:
            sense[(warm > 0) & (upper < np.inf)] |= _DAQP_ACTIVE
            sense[(warm < 0) & (lower > -np.inf)] |= _DAQP_ACTIVE | _DAQP_LOWER
        return sense

    def _model(
        self,
        hessian: FloatArray,
        gradient: FloatArray,
        rows: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        sense: NDArray[np.int32],
    ) -> tuple[daqp.Model, int]:
        """The workspace of ``(H, G)`` with this QP's data written, and the setup exit flag."""
        key = id(hessian)
        entry = self._models.get(key)
        if entry is not None and entry[0] is hessian and entry[1] is rows:
            self._models.move_to_end(key)
            model = entry[2]
            flag = model.update(f=gradient, bupper=upper, blower=lower, sense=sense)
            return model, int(flag)
        model = daqp.Model()
        model.settings = self._settings
        flag = model.setup(hessian, gradient, rows, upper, lower, sense)[0]
        if self._soft is not None and flag >= 0:
            m = rows.shape[0]
            rho = np.full(m, self._rho_soft)
            w = np.full(m, self._w_soft)
            model.soft_weights(rho_l=rho, rho_u=rho, w_l=w, w_u=w)
        self._models[key] = (hessian, rows, model)
        if len(self._models) > self._cache_size:
            self._models.popitem(last=False)
        return model, int(flag)

    def solve(
        self,
        hessian: FloatArray,
        gradient: FloatArray,
        rows: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        warm: SideArray | None = None,
    ) -> QpSolution:
        """Solve (see :meth:`QpSolver.solve`); the warm active set seeds DAQP's working set."""
        m = rows.shape[0]
        sense = self._sense(warm, lower, upper)
        model, flag = self._model(hessian, gradient, rows, lower, upper, sense)
        if flag < 0:
            return failed_solution(
                hessian.shape[0], m, f"daqp setup failed ({flag})", flag, "daqp"
            )
        x, _, exitflag, info = model.solve()
        y = np.asarray(info["lam"], dtype=float)
        status = {
            _DAQP_OPTIMAL: QpStatus.OPTIMAL,
            _DAQP_SOFT_OPTIMAL: QpStatus.SOFT_OPTIMAL,
            _DAQP_INFEASIBLE: QpStatus.INFEASIBLE,
            _DAQP_ITERATION_LIMIT: QpStatus.ITERATION_LIMIT,
        }.get(int(exitflag), QpStatus.FAILED)
        return QpSolution(
            x=np.asarray(x, dtype=float),
            multipliers=y,
            side=side_from_multipliers(y, lower, upper),
            status=status,
            status_text="solved" if status.solved else f"daqp {status.value}",
            status_val=int(exitflag),
            iterations=int(info["iterations"]),
            solver="daqp",
        )


class OsqpSolver:
    """OSQP (ADMM) on a dense or sparse QP; see :class:`QpSolver`.

    One OSQP solver is kept while the matrices keep their sparsity pattern: a new QP then
    only updates the values that changed (``q``, ``l``, ``u`` always, ``P``, ``A`` when they
    differ). OSQP warm-starts from its own previous iterate; the ``warm`` active set is not
    used.
    """

    def __init__(self, **settings: Any) -> None:
        """Configure.

        Args:
            **settings: OSQP settings (e.g. ``eps_abs``, ``eps_rel``, ``max_iter``,
                ``polishing``, ``rho``, ``scaling``, ``check_termination``).
        """
        self._settings: dict[str, Any] = {"verbose": False, "warm_starting": True, **settings}
        self._solver: osqp.OSQP | None = None
        self._p: sp.csc_matrix | None = None
        self._a: sp.csc_matrix | None = None

    def reset(self) -> None:
        """Drop the solver (its factorisation, step size and warm start)."""
        self._solver = None
        self._p = self._a = None

    @staticmethod
    def _same_pattern(old: sp.csc_matrix | None, new: sp.csc_matrix) -> bool:
        return (
            old is not None
            and old.shape == new.shape
            and np.array_equal(old.indptr, new.indptr)
            and np.array_equal(old.indices, new.indices)
        )

    def solve(
        self,
        hessian: FloatArray | sp.spmatrix,
        gradient: FloatArray,
        rows: FloatArray | sp.spmatrix,
        lower: FloatArray,
        upper: FloatArray,
        warm: SideArray | None = None,
    ) -> QpSolution:
        """Solve (see :meth:`QpSolver.solve`); ``hessian`` and ``rows`` may be sparse."""
        del warm  # OSQP warm-starts from its own iterate
        p = sp.triu(sp.csc_matrix(hessian), format="csc")
        a = sp.csc_matrix(rows)
        p.sort_indices()
        a.sort_indices()
        try:
            if (
                self._solver is None
                or not self._same_pattern(self._p, p)
                or not self._same_pattern(self._a, a)
            ):
                self._solver = osqp.OSQP(algebra="builtin")  # the default probes others
                self._solver.setup(p, gradient, a, lower, upper, **self._settings)
            else:
                values: dict[str, FloatArray] = {"q": gradient, "l": lower, "u": upper}
                if self._p is None or not np.array_equal(self._p.data, p.data):
                    values["Px"] = p.data
                if self._a is None or not np.array_equal(self._a.data, a.data):
                    values["Ax"] = a.data
                self._solver.update(**values)
        except (osqp.OSQPException, ValueError) as exc:
            # OSQP rejects data it cannot take (lower > upper, NaN) by raising: a failed
            # solve, and the next QP sets up from scratch
            self.reset()
            return failed_solution(
                p.shape[0], a.shape[0], f"osqp data rejected ({exc!r})", -1, "osqp"
            )
        self._p, self._a = p, a
        res = self._solver.solve(raise_error=False)
        info = res.info
        value = int(info.status_val)
        if value == osqp.SolverStatus.OSQP_SOLVED:
            status = QpStatus.OPTIMAL
        elif value == osqp.SolverStatus.OSQP_MAX_ITER_REACHED:
            status = QpStatus.ITERATION_LIMIT
        elif value == osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE:
            status = QpStatus.INFEASIBLE
        else:
            status = QpStatus.FAILED
        m = a.shape[0]
        y = np.nan_to_num(np.asarray(res.y, dtype=float)) if res.y is not None else np.zeros(m)
        tol = _OSQP_ACTIVE_TOL * (1.0 + float(np.max(np.abs(y), initial=0.0)))
        x = np.full(a.shape[1], np.nan) if res.x is None else np.asarray(res.x, dtype=float)
        return QpSolution(
            x=x,
            multipliers=y,
            side=side_from_multipliers(np.where(np.abs(y) > tol, y, 0.0), lower, upper),
            status=status,
            status_text=str(info.status),
            status_val=value,
            iterations=int(info.iter),
            solver="osqp",
        )
