"""System identification of the temperature model, section 4.2 of Meyer et al. 2021.

The parameters c1..c4 and tau of eq. (7) are fitted to measured step responses: each set is
simulated with explicit Euler on the measured power and the measured time steps (eq. 11–12),
starting from its first measured temperature, and the summed NRMSE (eq. 13) over all sets is
minimised with c1 > 0, c4 > 0, tau > 0.

How the minimum is found: for a fixed tau the Euler recursion is linear in (c1, c2, c3, c4), so
the sum of *squared* NRMSEs is a linear least-squares problem with a closed-form solution. A
bounded scalar search over tau on that inner solution gives a start that is close to the global
optimum without any initial guess; a bounded quasi-Newton polish then minimises the paper's
summed (not squared) NRMSE itself.

The model with the slow mode (fpj's extension, ``core/temperature_model.py``; not in the paper)
is fitted by :func:`fit_two_mode_model` the same way: explicit Euler of both stores on the
measured power, the slow store starting at the first measured temperature, the summed NRMSE
minimised over c1..c4, tau, beta and tau_s from the eq. (7) fit (a bounded least-squares
search on the squared NRMSEs from a few starts, then the same polish).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from fpj_control.core.temperature_model import TemperatureModelParams
from fpj_control.errors import ControlError, ModelParameterError

FloatArray = NDArray[np.float64]

#: search range of the time constant, s
TAU_RANGE_S = (0.5, 200.0)
#: search range of the fast time constant of the model with the slow mode, s
FAST_TAU_RANGE_S = (0.05, 200.0)
#: largest slow fraction beta the fit may return
SLOW_FRACTION_MAX = 0.99
#: Table 3 of the paper: κ_fit of Table 2's eq. (7) on the measured PS1–PS10, %
TABLE3_KAPPA_FIT_PERCENT = (85.54, 87.92, 85.84, 91.78, 93.23, 95.23, 96.06, 88.50, 91.74, 88.65)


class IdentificationError(ControlError):
    """The data cannot identify the model (too short, no excitation, bad values)."""


@dataclass(frozen=True)
class IdentificationSet:
    """One step-response experiment (one weld of Table 1), already cut to its window.

    Attributes:
        name: label, e.g. "PS5".
        time_s: sample times, s (strictly increasing).
        power_w: measured spindle power P(k) = M n 2π/60 at those times, W (eq. 15).
        temperature_c: measured T_F, °C.
        feed_rate_mm_min: feed rate v of the experiment, mm/min (constant, section 4.2).
        ambient_c: room temperature T_inf, °C (22 °C in the paper).
    """

    name: str
    time_s: FloatArray
    power_w: FloatArray
    temperature_c: FloatArray
    feed_rate_mm_min: float
    ambient_c: float = 22.0

    def __post_init__(self) -> None:
        arrays = [np.asarray(a, dtype=float) for a in (self.time_s, self.power_w)]
        arrays.append(np.asarray(self.temperature_c, dtype=float))
        n = arrays[0].size
        if any(a.ndim != 1 or a.size != n for a in arrays):
            msg = f"{self.name}: time, power and temperature must be 1-D arrays of one length"
            raise IdentificationError(msg)
        if n < 20:
            msg = f"{self.name}: only {n} samples in the window; at least 20 are needed"
            raise IdentificationError(msg)
        if not all(np.all(np.isfinite(a)) for a in arrays):
            msg = f"{self.name}: non-finite samples in the window"
            raise IdentificationError(msg)
        if np.any(np.diff(arrays[0]) <= 0.0):
            msg = f"{self.name}: sample times must increase strictly"
            raise IdentificationError(msg)
        if not np.isfinite(self.feed_rate_mm_min) or self.feed_rate_mm_min <= 0.0:
            msg = f"{self.name}: feed rate must be > 0 mm/min, got {self.feed_rate_mm_min}"
            raise IdentificationError(msg)
        for name, value in zip(("time_s", "power_w", "temperature_c"), arrays, strict=True):
            object.__setattr__(self, name, value)


def simulate_euler(
    params: TemperatureModelParams,
    time_s: ArrayLike,
    power_w: ArrayLike,
    feed_rate_mm_min: float,
    initial_temperature_c: float,
    ambient_c: float = 22.0,
) -> FloatArray:
    """Model temperature by explicit Euler on measured power and time steps, eq. (11)–(12).

    T_F(k+1) = T_F(k) + (c1 P(k) + c2 v + c3 v² + c4 T_inf − T_F(k)) / tau · Δt(k).

    With the slow mode (``params.slow_fraction > 0``) the slow store starts at
    ``initial_temperature_c`` and both are stepped the same way::

        T_s(k+1) = T_s(k) + (T_eq(k) − T_s(k)) / tau_s · Δt(k)
        T_F(k+1) = T_F(k) + ((1 − beta) T_eq(k) + beta T_s(k) − T_F(k)) / tau · Δt(k)

    Returns:
        T_model at every sample time, °C (the first equals ``initial_temperature_c``).
    """
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(power_w, dtype=float)
    gains, offsets = _euler_recursion(params.tau_s, t)
    drive = params.c1_c_per_w * p[:-1] + _feed_term(params, feed_rate_mm_min, ambient_c)
    if params.has_slow_mode:
        beta = params.slow_fraction
        gains_s, offsets_s = _euler_recursion(params.slow_time_constant_s, t)
        slow = _run_recursion(gains_s, offsets_s * drive, initial_temperature_c)
        drive = (1.0 - beta) * drive + beta * slow[:-1]
    return _run_recursion(gains, offsets * drive, initial_temperature_c)


def nrmse(measured_c: ArrayLike, model_c: ArrayLike) -> float:
    """Normalised root-mean-square error, eq. (13): ‖T_F − T_model‖ / ‖T_F − mean(T_F)‖."""
    measured = np.asarray(measured_c, dtype=float)
    spread = float(np.linalg.norm(measured - measured.mean()))
    if spread == 0.0:
        msg = "the measured temperature is constant: NRMSE is undefined (no excitation)"
        raise IdentificationError(msg)
    return float(np.linalg.norm(measured - np.asarray(model_c, dtype=float))) / spread


def kappa_fit_percent(measured_c: ArrayLike, model_c: ArrayLike) -> float:
    """Fit quality κ_fit = 100 (1 − NRMSE) in %, eq. (14)."""
    return 100.0 * (1.0 - nrmse(measured_c, model_c))


@dataclass(frozen=True)
class FitResult:
    """Identified parameters with the per-set quality (Table 2 and Table 3 forms)."""

    params: TemperatureModelParams
    set_names: tuple[str, ...]
    nrmse: tuple[float, ...]
    kappa_fit_percent: tuple[float, ...]
    summed_nrmse: float


def fit_temperature_model(
    sets: Sequence[IdentificationSet], *, tau_range_s: tuple[float, float] = TAU_RANGE_S
) -> FitResult:
    """Fit c1..c4 and tau of eq. (7) to the sets by minimising the summed NRMSE, eq. (13).

    Raises:
        IdentificationError: fewer than three feed rates (c2, c3, c4 not separable), a set
            without temperature excitation, or no admissible optimum.
    """
    _check_sets(sets)
    tau_start = optimize.minimize_scalar(
        lambda log_tau: _inner_least_squares(sets, float(np.exp(log_tau)))[1],
        bounds=tuple(np.log(tau_range_s)),
        method="bounded",
        options={"xatol": 1e-6},
    )
    tau0 = float(np.exp(tau_start.x))
    c0 = _inner_least_squares(sets, tau0)[0]
    x0 = np.array([c0[0], c0[1], c0[2], c0[3], tau0])
    bounds = [(1e-9, None), (None, None), (None, None), (1e-9, None), tau_range_s]
    x0 = np.clip(x0, [b[0] if b[0] is not None else -np.inf for b in bounds], None)
    scale = np.where(np.abs(x0) > 0, np.abs(x0), 1.0)
    polished = optimize.minimize(
        lambda z: _summed_nrmse(sets, z * scale),
        x0 / scale,
        method="L-BFGS-B",
        bounds=[
            (None if lo is None else lo / s, None if hi is None else hi / s)
            for (lo, hi), s in zip(bounds, scale, strict=True)
        ],
        options={"ftol": 1e-14, "gtol": 1e-10, "maxiter": 500},
    )
    x = polished.x * scale if polished.fun <= _summed_nrmse(sets, x0) else x0
    return _fit_result(sets, _params(x))


def fit_two_mode_model(
    sets: Sequence[IdentificationSet], *, eq7: FitResult | None = None
) -> FitResult:
    """Fit eq. (7) with the slow mode (c1..c4, tau, beta, tau_s) by the summed NRMSE, eq. (13).

    Starts from the eq. (7) fit (``eq7``, else :func:`fit_temperature_model` of the sets) and
    a few splits of its time constant into a fast and a slow one; a bounded least-squares
    search on the squared NRMSEs from each, then an L-BFGS-B polish of the summed NRMSE from
    the best. The result is never worse than the eq. (7) fit (``beta = 0`` is in the search
    space; the eq. (7) fit is returned when nothing beats it).

    Raises:
        IdentificationError: as :func:`fit_temperature_model`.
    """
    _check_sets(sets)
    base = eq7 if eq7 is not None else fit_temperature_model(sets)
    p = base.params
    c = [p.c1_c_per_w, p.c2_c_min_per_mm, p.c3_c_min2_per_mm2, p.c4]
    lower = np.array([1e-9, -np.inf, -np.inf, 1e-9, FAST_TAU_RANGE_S[0], 0.0, TAU_RANGE_S[0]])
    upper = np.array(
        [np.inf, np.inf, np.inf, np.inf, FAST_TAU_RANGE_S[1], SLOW_FRACTION_MAX, TAU_RANGE_S[1]]
    )
    scale = np.abs(np.array([*c, 1.0, 0.1, 10.0]))
    scale[scale == 0.0] = 1.0
    best_x, best_cost = None, math.inf
    for fast_share, beta in ((0.1, 0.8), (0.3, 0.5), (0.05, 0.9)):
        x0 = np.array([*c, fast_share * p.tau_s, beta, 2.0 * p.tau_s])
        x0 = np.clip(x0, lower, upper)
        sol = optimize.least_squares(
            lambda z: _two_mode_residuals(sets, z), x0, bounds=(lower, upper), x_scale=scale
        )
        cost = _summed_nrmse(sets, sol.x)
        if cost < best_cost:
            best_x, best_cost = sol.x, cost
    assert best_x is not None
    polished = optimize.minimize(
        lambda z: _summed_nrmse(sets, z * scale),
        best_x / scale,
        method="L-BFGS-B",
        bounds=list(zip(lower / scale, upper / scale, strict=True)),
        options={"ftol": 1e-14, "gtol": 1e-10, "maxiter": 500},
    )
    if polished.fun < best_cost:
        best_x, best_cost = polished.x * scale, float(polished.fun)
    if not best_cost < base.summed_nrmse:
        return base
    return _fit_result(sets, _params(best_x))


def evaluate_model(sets: Sequence[IdentificationSet], params: TemperatureModelParams) -> FitResult:
    """NRMSE and κ_fit of a given model on the sets, eq. (13)–(14); nothing is fitted.

    Each set is simulated as in the fit (explicit Euler on its measured power from its first
    measured temperature). The paper's Table 3 is this form for Table 2 on its measured
    PS1–PS10 (:data:`TABLE3_KAPPA_FIT_PERCENT`).

    Raises:
        IdentificationError: no sets, or a set without temperature excitation.
    """
    if not sets:
        msg = "no identification sets given"
        raise IdentificationError(msg)
    return _fit_result(sets, params)


def _check_sets(sets: Sequence[IdentificationSet]) -> None:
    """Three feed rates at least, and temperature excitation in every set."""
    if not sets:
        msg = "no identification sets given"
        raise IdentificationError(msg)
    feed_rates = {round(s.feed_rate_mm_min, 6) for s in sets}
    if len(feed_rates) < 3:
        msg = (
            f"sets at {len(feed_rates)} feed rate(s) only: c2, c3 and c4 of eq. (7) need at "
            "least three different feed rates"
        )
        raise IdentificationError(msg)
    for s in sets:
        nrmse(s.temperature_c, s.temperature_c)  # raises for a set without excitation


def _fit_result(sets: Sequence[IdentificationSet], params: TemperatureModelParams) -> FitResult:
    errors = tuple(nrmse(s.temperature_c, _simulate_set(params, s)) for s in sets)
    return FitResult(
        params=params,
        set_names=tuple(s.name for s in sets),
        nrmse=errors,
        kappa_fit_percent=tuple(100.0 * (1.0 - e) for e in errors),
        summed_nrmse=float(sum(errors)),
    )


def _params(x: ArrayLike) -> TemperatureModelParams:
    """(c1, c2, c3, c4, tau) of eq. (7), or with (beta, tau_s) of the slow mode appended."""
    values = [float(v) for v in np.asarray(x, dtype=float)]
    beta, tau_s = (values[5], values[6]) if len(values) == 7 else (0.0, 0.0)
    what = " with the slow mode" if len(values) == 7 else ""
    return TemperatureModelParams(
        c1_c_per_w=values[0],
        c2_c_min_per_mm=values[1],
        c3_c_min2_per_mm2=values[2],
        c4=values[3],
        tau_s=values[4],
        slow_fraction=beta,
        slow_time_constant_s=tau_s,
        source=f"fit by fpj_control.core.sysid{what} (summed NRMSE, eq. 13)",
    )


def _two_mode_residuals(sets: Sequence[IdentificationSet], x: ArrayLike) -> FloatArray:
    """Per-set normalised residuals (their squared sum is Σ NRMSE²)."""
    params = _params(x)
    parts = []
    for s in sets:
        model = _simulate_set(params, s)
        spread = float(np.linalg.norm(s.temperature_c - s.temperature_c.mean()))
        parts.append((model - s.temperature_c) / spread)
    out = np.concatenate(parts)
    return np.where(np.isfinite(out), out, 1e6)


def _feed_term(params: TemperatureModelParams, v: float, ambient_c: float) -> float:
    """The independent term c2 v + c3 v² + c4 T_inf of eq. (7), °C."""
    return params.c2_c_min_per_mm * v + params.c3_c_min2_per_mm2 * v * v + params.c4 * ambient_c


def _euler_recursion(tau_s: float, time_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """T(k+1) = g(k) T(k) + o(k) · drive(k) with g = 1 − Δt/tau, o = Δt/tau (eq. 12)."""
    dt = np.diff(time_s)
    return 1.0 - dt / tau_s, dt / tau_s


def _run_recursion(gains: FloatArray, inputs: FloatArray, initial: float) -> FloatArray:
    """x(0) = initial, x(k+1) = gains(k) x(k) + inputs(k), as one vectorised scan."""
    out = np.empty(gains.size + 1)
    out[0] = initial
    # closed form with cumulative products; guarded against underflow by the tau range
    prod = np.concatenate(([1.0], np.cumprod(gains)))
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = inputs / prod[1:]
    if np.all(np.isfinite(scaled)) and np.all(prod > 1e-250):
        out[1:] = prod[1:] * (initial + np.cumsum(scaled))
        return out
    x = initial
    for k, (g, u) in enumerate(zip(gains, inputs, strict=True)):
        x = g * x + u
        out[k + 1] = x
    return out


def _simulate_set(params: TemperatureModelParams, s: IdentificationSet) -> FloatArray:
    return simulate_euler(
        params, s.time_s, s.power_w, s.feed_rate_mm_min, s.temperature_c[0], s.ambient_c
    )


def _summed_nrmse(sets: Sequence[IdentificationSet], x: ArrayLike) -> float:
    """Eq. (13) summed over the sets for the parameters ``x`` of :func:`_params` (inf: invalid)."""
    try:
        params = _params(x)
    except ModelParameterError:
        return float("inf")
    total = 0.0
    for s in sets:
        model = _simulate_set(params, s)
        if not np.all(np.isfinite(model)):
            return float("inf")
        total += nrmse(s.temperature_c, model)
    return total


def _inner_least_squares(
    sets: Sequence[IdentificationSet], tau_s: float
) -> tuple[FloatArray, float]:
    """For fixed tau: (c1..c4) minimising Σ NRMSE², and that sum (linear least squares)."""
    rows, rhs = [], []
    for s in sets:
        gains, offsets = _euler_recursion(tau_s, s.time_s)
        v = s.feed_rate_mm_min
        # the model is T0 · Π g + Σ (linear in c): one basis trajectory per parameter
        basis = [
            _run_recursion(gains, offsets * s.power_w[:-1], 0.0),
            _run_recursion(gains, offsets * v, 0.0),
            _run_recursion(gains, offsets * v * v, 0.0),
            _run_recursion(gains, offsets * s.ambient_c, 0.0),
        ]
        free = _run_recursion(gains, np.zeros_like(gains), s.temperature_c[0])
        weight = 1.0 / np.linalg.norm(s.temperature_c - s.temperature_c.mean())
        rows.append(np.column_stack(basis) * weight)
        rhs.append((s.temperature_c - free) * weight)
    matrix, target = np.vstack(rows), np.concatenate(rhs)
    coef, *_ = np.linalg.lstsq(matrix, target, rcond=None)
    residual = float(np.sum((matrix @ coef - target) ** 2))
    return coef, residual
