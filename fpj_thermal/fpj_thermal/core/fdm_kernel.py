"""Compiled kernel of one FDM time step (``SolverConfig.backend = "compiled"``, the default).

The same arithmetic as :class:`fpj_thermal.core.fdm.FdmSolver`'s NumPy path, operation for
operation (table lookup, series conductances, Picard stages, the tridiagonal elimination of
LAPACK's ``dgtsv`` without row interchanges, which a diagonally dominant system never makes,
and the inverse H(T) lookup), written per column and cell and compiled by Numba: one call per
step instead of about a hundred NumPy calls, which dominate for the few hundred cells of an
estimator update. The NumPy path stays as the reference; ``tests/thermal`` checks that both
give the same temperatures and heat bit for bit.

Numba compiles on first use (cached on disk, ``cache=True``: next to this file, or in the
user's cache directory when that is not writable, ``NUMBA_CACHE_DIR``); import this module
only when the kernel is wanted. Division follows NumPy's semantics (``error_model="numpy"``:
inf and NaN, no exception), as the reference does.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: Δz, Δz/2, contact resistance per face, table offset and H shift per cell
KernelModel = tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray]
#: H, ΔH, λ, Δλ of the concatenated per-layer tables
KernelTables = tuple[FloatArray, FloatArray, FloatArray, FloatArray]
#: first table temperature, 1/step, step, entries per layer
KernelGrid = tuple[float, float, float, int]
#: bottom held (else adiabatic), its temperature
KernelBottom = tuple[bool, float]
KernelArgs = tuple[KernelModel, KernelTables, KernelGrid, KernelBottom]


@njit(cache=True, error_model="numpy")
def _properties(
    t: FloatArray,
    h_out: FloatArray,
    c_out: FloatArray,
    lam_out: FloatArray,
    tables: KernelTables,
    grid: tuple[float, float, int],
    offset: IntArray,
    shift: FloatArray,
) -> None:
    """H, C = dH/dT and λ of one column's cells (``ColumnModel.properties``)."""
    h_tab, dh_tab, lam_tab, dlam_tab = tables
    t_lo, inv_step, n_t = grid
    for i in range(t.size):
        x = (t[i] - t_lo) * inv_step
        j = int(x)
        j = min(j, n_t - 2)
        j = max(j, 0)
        frac = x - j
        k = j + offset[i]
        dh = dh_tab[k]
        h_out[i] = h_tab[k] + frac * dh - shift[i]
        c_out[i] = dh * inv_step
        lam_out[i] = lam_tab[k] + frac * dlam_tab[k]


@njit(cache=True, error_model="numpy")
def _conductances(
    lam: FloatArray,
    half_dz: FloatArray,
    face_r: FloatArray,
    bottom: bool,
    g: FloatArray,
) -> float:
    """Face conductances into ``g`` (bottom face last); returns surface → cell 0."""
    n = lam.size
    for i in range(n - 1):
        g[i] = 1.0 / (half_dz[i] / lam[i] + face_r[i] + half_dz[i + 1] / lam[i + 1])
    g[n - 1] = 1.0 / (half_dz[n - 1] / lam[n - 1]) if bottom else 0.0
    out: float = 1.0 / (half_dz[0] / lam[0])
    return out


@njit(cache=True, error_model="numpy")
def _inverse(
    query_h: FloatArray,
    guess_t: FloatArray,
    out_t: FloatArray,
    h_tab: FloatArray,
    dh_tab: FloatArray,
    grid: KernelGrid,
    offset: IntArray,
    shift: FloatArray,
) -> None:
    """T(H) (``ColumnModel.temperature_from_enthalpy``), searched from the index of a guess.

    H is strictly increasing within a layer's table, so the walk from the guess ends on the
    index ``searchsorted(side="right") - 1`` gives (clamped to the layer's table).
    """
    t_lo, inv_step, step, n_t = grid
    for i in range(query_h.size):
        q = query_h[i] + shift[i]
        first = offset[i]
        last = first + n_t - 2
        x = (guess_t[i] - t_lo) * inv_step
        j = int(x) + first if x > 0.0 else first
        j = min(max(j, first), last)
        while j > first and h_tab[j] > q:
            j -= 1
        while j < last and h_tab[j + 1] <= q:
            j += 1
        frac = (q - h_tab[j]) / dh_tab[j]
        out_t[i] = t_lo + ((j - first) + frac) * step


@njit(cache=True, error_model="numpy")
def _stage(
    start: FloatArray,
    rhs_j_m2: FloatArray,
    beta_dt: float,
    surface_c: float,
    model: KernelModel,
    tables: KernelTables,
    grid: KernelGrid,
    bottom: KernelBottom,
    picard: int,
    t_out: FloatArray,
    h_out: FloatArray,
) -> float:
    """One Picard-linearised implicit stage of one column (``FdmSolver._stage``)."""
    dz, half_dz, face_r, offset, shift = model
    t_lo, inv_step, _, n_t = grid
    has_bottom, t_bottom = bottom
    n = start.size
    h_k = np.empty(n)
    c_k = np.empty(n)
    lam_k = np.empty(n)
    g = np.empty(n)
    d = np.empty(n)
    b = np.empty(n)
    t_lin = np.empty(n)
    t_k = start.copy()
    g_top = 0.0
    for _ in range(picard):
        _properties(t_k, h_k, c_k, lam_k, tables, (t_lo, inv_step, n_t), offset, shift)
        g_top = _conductances(lam_k, half_dz, face_r, has_bottom, g)
        for i in range(n):
            d[i] = c_k[i] * dz[i] / beta_dt + g[i]
            b[i] = (rhs_j_m2[i] - (h_k[i] - c_k[i] * t_k[i]) * dz[i]) / beta_dt
        d[0] += g_top
        for i in range(1, n):
            d[i] += g[i - 1]
        b[0] += g_top * surface_c
        if has_bottom:
            b[n - 1] += g[n - 1] * t_bottom
        # dgtsv (LAPACK) with sub- and superdiagonal -g[i]: no interchange (|d| >= |g|)
        for i in range(n - 1):
            if d[i] == 0.0:
                return np.nan
            fact = -g[i] / d[i]
            d[i + 1] = d[i + 1] - fact * -g[i]
            b[i + 1] = b[i + 1] - fact * b[i]
        if d[n - 1] == 0.0:
            return np.nan
        b[n - 1] = b[n - 1] / d[n - 1]
        if n > 1:
            b[n - 2] = (b[n - 2] - -g[n - 2] * b[n - 1]) / d[n - 2]
        for i in range(n - 3, -1, -1):
            b[i] = (b[i] - -g[i] * b[i + 1] - 0.0 * b[i + 2]) / d[i]
        for i in range(n):
            t_lin[i] = b[i]
            h_out[i] = h_k[i] + c_k[i] * (t_lin[i] - t_k[i])
        _inverse(h_out, t_lin, t_k, tables[0], tables[1], grid, offset, shift)
    t_out[:] = t_k
    out: float = g_top * (surface_c - t_lin[0])
    return out


@njit(cache=True, error_model="numpy")
def step_columns(
    temperature_c: FloatArray,
    dt_s: FloatArray,
    surface_c: FloatArray,
    euler: bool,
    picard: int,
    model: KernelModel,
    tables: KernelTables,
    grid: KernelGrid,
    bottom: KernelBottom,
    gamma: float,
) -> tuple[FloatArray, FloatArray]:
    """``FdmSolver.step`` for columns (m, n): new temperatures and surface heat (m,), J/m².

    Returns NaN heat for a column whose elimination met a zero pivot.
    """
    dz, half_dz, face_r, offset, shift = model
    t_lo, inv_step, _, n_t = grid
    has_bottom, t_bottom = bottom
    m, n = temperature_c.shape
    t_new = np.empty((m, n))
    heat = np.empty(m)
    h_n = np.empty(n)
    c_n = np.empty(n)
    lam_n = np.empty(n)
    g = np.empty(n)
    rhs = np.empty(n)
    t_mid = np.empty(n)
    h_mid = np.empty(n)
    h_scratch = np.empty(n)
    half_coeff = 0.5 * gamma
    w = 1.0 / (gamma * (2.0 - gamma))
    w_bdf = (1.0 - gamma) ** 2
    beta_coeff = (1.0 - gamma) / (2.0 - gamma)
    flux_den = 2.0 * (2.0 - gamma)
    for col in range(m):
        t_n = temperature_c[col]
        dt = dt_s[col]
        _properties(t_n, h_n, c_n, lam_n, tables, (t_lo, inv_step, n_t), offset, shift)
        for i in range(n):
            h_n[i] = h_n[i] * dz[i]
        if euler:
            q_new = _stage(
                t_n,
                h_n,
                dt,
                surface_c[2, col],
                model,
                tables,
                grid,
                bottom,
                picard,
                t_new[col],
                h_scratch,
            )
            heat[col] = dt * q_new
            continue
        g_top = _conductances(lam_n, half_dz, face_r, has_bottom, g)
        half = half_coeff * dt
        for i in range(n):
            rhs[i] = 0.0
        for i in range(n - 1):
            rhs[i] += g[i] * (t_n[i + 1] - t_n[i])
        for i in range(1, n):
            rhs[i] -= g[i - 1] * (t_n[i] - t_n[i - 1])
        q_n = g_top * (surface_c[0, col] - t_n[0])
        rhs[0] += q_n
        if has_bottom:
            rhs[n - 1] += g[n - 1] * (t_bottom - t_n[n - 1])
        for i in range(n):
            rhs[i] = h_n[i] + half * rhs[i]
        q_mid = _stage(
            t_n, rhs, half, surface_c[1, col], model, tables, grid, bottom, picard, t_mid, h_mid
        )
        for i in range(n):
            rhs[i] = w * (h_mid[i] * dz[i] - w_bdf * h_n[i])
        beta = beta_coeff * dt
        q_new = _stage(
            t_mid,
            rhs,
            beta,
            surface_c[2, col],
            model,
            tables,
            grid,
            bottom,
            picard,
            t_new[col],
            h_scratch,
        )
        heat[col] = dt * ((q_n + q_mid) / flux_den + beta_coeff * q_new)
    return t_new, heat
