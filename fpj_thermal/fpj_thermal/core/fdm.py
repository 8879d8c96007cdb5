"""Conservative 1D finite-volume heat conduction through the layer stack, batched over columns.

Eq. (21) in 1D, written for the volumetric enthalpy H(T) = ∫ ρ(T)·c_p(T) dT so that
temperature-dependent properties and the melting peak stay conservative:

    ∂H/∂t = ∂/∂z (λ(T) ∂T/∂z),     H(T) = ∫_{T_0}^{T} ρ c_p dT'.

Cells are uniform within a layer. The conductance of a face between cells i and i+1 is the
series (harmonic) combination ``1 / (Δz_i/(2λ_i) + R_c + Δz_{i+1}/(2λ_{i+1}))``, so the flux is
continuous across material interfaces (the paper's eq. (25) with α(T_i) is not). Boundaries:
Dirichlet T_F on the heated surface (conductance 2λ_0/Δz_0 to the first cell centre),
adiabatic bottom.

Time integration: TR-BDF2 (trapezoidal stage to t + γΔt, BDF2 stage to t + Δt,
γ = 2 − √2), second order and L-stable, so it is bounded for any step and damps the initial
step of T_F; implicit Euler is kept as an option. The nonlinearity is handled by Picard
linearisation H(T) ≈ H(T_k) + C(T_k)(T − T_k) with λ lagged at T_k. Many columns (material
points) are solved at once as one tridiagonal system whose couplings between columns are 0.

The paper's explicit Euler (eq. (24)-(25)) is kept as a baseline (:func:`paper_explicit_euler`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dgtsv as _gtsv

from fpj_thermal.core.materials import LayerStack
from fpj_thermal.errors import GridError

if TYPE_CHECKING:
    from fpj_thermal.core.fdm_kernel import KernelArgs

FloatArray = NDArray[np.float64]

#: TR-BDF2 stage fraction γ = 2 − √2
GAMMA = 2.0 - math.sqrt(2.0)
#: fractions of a step at which a TR-BDF2 step needs the surface temperature
STAGE_FRACTIONS = (0.0, GAMMA, 1.0)
SCHEMES = ("trbdf2", "euler")
#: "compiled": the Numba kernel of ``fdm_kernel`` (same arithmetic, one call per step);
#: "numpy": the vectorised reference
BACKENDS = ("compiled", "numpy")
_H_SHIFT = 1e11  # J/m³, larger than the range of any H table


@dataclass(frozen=True)
class SolverConfig:
    """Settings of the time integration and of the property tables.

    Attributes:
        scheme: ``"trbdf2"`` (default) or ``"euler"`` (implicit Euler).
        backend: ``"compiled"`` (default, :mod:`fpj_thermal.core.fdm_kernel`) or ``"numpy"``
            (the reference); both give the same results bit for bit.
        picard_iterations: linear solves per implicit stage (1 = properties lagged).
        table_step_k: spacing of the tabulated H(T), λ(T), K.
        table_range_c: range of the tables, degC (linear extrapolation beyond).
    """

    scheme: str = "trbdf2"
    backend: str = "compiled"
    picard_iterations: int = 1
    table_step_k: float = 0.25
    table_range_c: tuple[float, float] = (-50.0, 900.0)

    def __post_init__(self) -> None:
        """Validate."""
        if self.scheme not in SCHEMES:
            msg = f"scheme must be one of {SCHEMES}, got {self.scheme!r}"
            raise GridError(msg)
        if self.backend not in BACKENDS:
            msg = f"backend must be one of {BACKENDS}, got {self.backend!r}"
            raise GridError(msg)
        if not (isinstance(self.picard_iterations, int) and 1 <= self.picard_iterations <= 20):
            msg = f"picard_iterations must be an int in [1, 20], got {self.picard_iterations}"
            raise GridError(msg)
        if not (math.isfinite(self.table_step_k) and 0.01 <= self.table_step_k <= 5.0):
            msg = f"table_step_k must be in [0.01, 5] K, got {self.table_step_k}"
            raise GridError(msg)
        lo, hi = self.table_range_c
        if not (math.isfinite(lo) and math.isfinite(hi) and hi - lo >= 100.0):
            msg = f"table_range_c must span >= 100 K, got {self.table_range_c}"
            raise GridError(msg)


class ColumnModel:
    """The discretised stack: cells, tabulated H(T) and λ(T), face conductances, T_J."""

    def __init__(self, stack: LayerStack, *, config: SolverConfig | None = None) -> None:
        """Build the grid and the property tables of ``stack``.

        Args:
            stack: the layers.
            config: table spacing and range (default :class:`SolverConfig`).
        """
        self.stack = stack
        self.config = config or SolverConfig()
        dz: list[float] = []
        mat: list[int] = []
        first: list[int] = []
        for k, layer in enumerate(stack.layers):
            first.append(len(dz))
            dz += [layer.thickness_mm * 1e-3 / layer.cells] * layer.cells
            mat += [k] * layer.cells
        self.dz_m = np.asarray(dz)
        self.n_cells = self.dz_m.size
        self.layer_of_cell = np.asarray(mat)
        self.layer_first_cell = tuple(first)
        edges = np.concatenate(([0.0], np.cumsum(self.dz_m)))
        #: cell centres below the heated surface, mm
        self.depth_mm = 0.5 * (edges[:-1] + edges[1:]) * 1e3
        rc = np.zeros(self.n_cells - 1)
        for k, r in enumerate(stack.contact_resistance_m2k_w):
            rc[first[k + 1] - 1] = r
        self.face_resistance_m2k_w = rc
        j = stack.joint_interface
        #: the cells on either side of the joint interface (metal, plastic)
        self.joint_cells = (first[j + 1] - 1, first[j + 1])
        self.joint_depth_mm = stack.joint_depth_mm
        p0 = first[j + 1]
        self.plastic_cells = slice(p0, p0 + stack.layers[j + 1].cells)
        self._build_tables()

    def _build_tables(self) -> None:
        lo, hi = self.config.table_range_c
        step = self.config.table_step_k
        grid = lo + step * np.arange(round((hi - lo) / step) + 1)
        t0 = self.stack.initial_temperature_c
        h_rows, lam_rows = [], []
        for k, layer in enumerate(self.stack.layers):
            mat = layer.material
            cap = mat.volumetric_heat_capacity(grid, latent_heat=self.stack.latent_heat)
            h = np.concatenate(([0.0], np.cumsum(0.5 * (cap[1:] + cap[:-1]) * step)))
            h -= np.interp(t0, grid, h)  # H(T_0) = 0
            # layer k's table is shifted by k * _H_SHIFT so the concatenation stays increasing
            # and one searchsorted inverts H(T) for every cell (temperature_from_enthalpy)
            h_rows.append(h + k * _H_SHIFT)
            lam_rows.append(mat.conductivity(grid))
        self._t_lo = float(lo)
        self._step = step
        self._inv_step = 1.0 / step
        self._n_t = grid.size
        h_tab = np.concatenate(h_rows)
        lam_tab = np.concatenate(lam_rows)
        self._h = h_tab
        self._dh = np.append(np.diff(h_tab), 1.0)
        self._lam = lam_tab
        self._dlam = np.append(np.diff(lam_tab), 0.0)
        self._offset = self.layer_of_cell * self._n_t
        self._offset_last = self._offset + self._n_t - 2
        self._shift = self.layer_of_cell * _H_SHIFT
        self._half_dz = 0.5 * self.dz_m

    def kernel_arguments(self) -> KernelArgs:
        """The grid and the tables as ``fdm_kernel.step_columns`` takes them."""
        t_bottom = self.stack.bottom_temperature_c
        return (
            (self.dz_m, self._half_dz, self.face_resistance_m2k_w, self._offset, self._shift),
            (self._h, self._dh, self._lam, self._dlam),
            (self._t_lo, self._inv_step, self._step, int(self._n_t)),
            (t_bottom is not None, float("nan") if t_bottom is None else float(t_bottom)),
        )

    def _lookup(self, temperature_c: FloatArray) -> tuple[FloatArray, FloatArray]:
        x = (temperature_c - self._t_lo) * self._inv_step
        j = x.astype(np.int64)
        np.minimum(j, self._n_t - 2, out=j)
        np.maximum(j, 0, out=j)
        return j + self._offset, x - j

    def enthalpy(self, temperature_c: ArrayLike) -> FloatArray:
        """Volumetric enthalpy H(T) relative to the initial temperature, J/m³ (per cell)."""
        idx, frac = self._lookup(np.asarray(temperature_c, dtype=float))
        out: FloatArray = self._h[idx] + frac * self._dh[idx] - self._shift
        return out

    def properties(self, temperature_c: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per cell: H(T) in J/m³, C = dH/dT = ρc_p (apparent) in J/(m³·K), λ in W/(m·K)."""
        idx, frac = self._lookup(temperature_c)
        dh = self._dh[idx]
        h = self._h[idx] + frac * dh - self._shift
        return h, dh * self._inv_step, self._lam[idx] + frac * self._dlam[idx]

    def temperature_from_enthalpy(self, enthalpy_j_m3: FloatArray) -> FloatArray:
        """T(H), the inverse of :meth:`enthalpy` (H is strictly increasing), degC."""
        query = enthalpy_j_m3 + self._shift
        j = np.searchsorted(self._h, query, side="right") - 1
        np.minimum(j, self._offset_last, out=j)
        np.maximum(j, self._offset, out=j)
        frac = (query - self._h[j]) / self._dh[j]
        out: FloatArray = self._t_lo + (j - self._offset + frac) * self._step
        return out

    def _cell_conductivity(self, temperature_c: FloatArray, cell: int) -> FloatArray:
        x = (temperature_c - self._t_lo) * self._inv_step
        j = np.maximum(np.minimum(x.astype(np.int64), self._n_t - 2), 0)
        idx = j + self._offset[cell]
        out: FloatArray = self._lam[idx] + (x - j) * self._dlam[idx]
        return out

    def conductivity(self, temperature_c: FloatArray) -> FloatArray:
        """λ(T) per cell, W/(m·K)."""
        idx, frac = self._lookup(np.asarray(temperature_c, dtype=float))
        out: FloatArray = self._lam[idx] + frac * self._dlam[idx]
        return out

    def conductances(self, conductivity_w_mk: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Face conductances from per-cell λ, W/(m²·K): surface→cell 0 (...,), cell i→i+1 (..., n).

        Series resistances Δz_i/(2λ_i) + R_c + Δz_{i+1}/(2λ_{i+1}); the last entry of the
        second array is the bottom face: 0 when adiabatic, else 2λ/Δz to the held bottom.
        """
        half_r = self._half_dz / conductivity_w_mk
        g = np.empty_like(half_r)
        g[..., :-1] = 1.0 / (half_r[..., :-1] + self.face_resistance_m2k_w + half_r[..., 1:])
        g[..., -1] = 0.0 if self.stack.bottom_temperature_c is None else 1.0 / half_r[..., -1]
        return 1.0 / half_r[..., 0], g

    def joint_temperature(self, temperature_c: FloatArray) -> FloatArray:
        """T_J: temperature on the plastic side of the joint interface, degC (flux-continuous)."""
        i_m, i_p = self.joint_cells
        t_m, t_p = temperature_c[..., i_m], temperature_c[..., i_p]
        r_m = self._half_dz[i_m] / self._cell_conductivity(t_m, i_m)
        r_p = self._half_dz[i_p] / self._cell_conductivity(t_p, i_p)
        q = (t_m - t_p) / (r_m + self.face_resistance_m2k_w[i_m] + r_p)
        out: FloatArray = t_p + q * r_p
        return out

    def stored_energy_j_m2(self, temperature_c: FloatArray) -> FloatArray:
        """Heat stored per unit area relative to the initial state, Σ H·Δz, J/m²."""
        out: FloatArray = self.enthalpy(temperature_c) @ self.dz_m
        return out

    def initial_state(self, columns: int | None = None) -> FloatArray:
        """Uniform initial temperatures, shape (n,) or (columns, n), degC."""
        shape = (self.n_cells,) if columns is None else (columns, self.n_cells)
        return np.full(shape, self.stack.initial_temperature_c)


class FdmSolver:
    """One time step of the finite-volume model for a batch of columns."""

    def __init__(self, model: ColumnModel) -> None:
        """Bind to ``model`` (its config selects the scheme and the backend)."""
        self.model = model
        self.config = model.config
        self._kernel_args: KernelArgs | None = None
        if self.config.backend == "compiled":
            try:
                import fpj_thermal.core.fdm_kernel  # noqa: F401
            except ImportError as exc:
                msg = f"FDM backend 'compiled' needs Numba ({exc}); install it or use 'numpy'"
                raise GridError(msg) from exc
            self._kernel_args = model.kernel_arguments()
            # load (or, the first time on a machine, compile) the kernel now, not in a step
            self.step(model.initial_state(1), 1e-3, model.stack.initial_temperature_c)

    def _step_compiled(
        self, t_n: FloatArray, dt: FloatArray, surf: FloatArray, euler: bool
    ) -> tuple[FloatArray, FloatArray]:
        from fpj_thermal.core.fdm_kernel import step_columns

        assert self._kernel_args is not None
        model_args, tables, grid, bottom = self._kernel_args
        t_new, heat = step_columns(
            np.ascontiguousarray(t_n),
            np.ascontiguousarray(dt),
            np.ascontiguousarray(surf),
            euler,
            self.config.picard_iterations,
            model_args,
            tables,
            grid,
            bottom,
            GAMMA,
        )
        if np.isnan(heat).any():
            msg = "tridiagonal solve failed (zero pivot)"
            raise GridError(msg)
        return t_new, heat

    def _stage(
        self, start: FloatArray, rhs_j_m2: FloatArray, beta_dt: FloatArray, surface_c: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Solve H(T)·Δz − βΔt·F(T) = R for T by Picard linearisation.

        Each linear solve gives T_lin; the enthalpy the linearised equation conserved,
        H_k + C_k·(T_lin − T_k), is then mapped back to T through the exact inverse of H(T),
        so the stored energy equals the counted heat flow whatever the number of iterations.

        Returns:
            T (m, n), H (m, n) and the surface flux that entered the equation (m,), W/m².
        """
        model = self.model
        m, n = start.shape
        dz = model.dz_m
        bdt = beta_dt[:, None]
        t_bottom = model.stack.bottom_temperature_c
        t_k = start
        for _ in range(self.config.picard_iterations):
            h_k, c_k, lam_k = model.properties(t_k)
            g_top, g = model.conductances(lam_k)
            diag = c_k * dz / bdt + g
            diag[:, 0] += g_top
            diag[:, 1:] += g[:, :-1]
            rhs = (rhs_j_m2 - (h_k - c_k * t_k) * dz) / bdt
            rhs[:, 0] += g_top * surface_c
            if t_bottom is not None:
                rhs[:, -1] += g[:, -1] * t_bottom
            off = -g.ravel()[:-1]
            off[n - 1 :: n] = 0.0  # no coupling between columns
            _, _, _, t_lin, info = _gtsv(off, diag.ravel(), off, rhs.ravel())
            if info != 0:
                msg = f"tridiagonal solve failed (LAPACK info {info})"
                raise GridError(msg)
            t_lin = t_lin.reshape(m, n)
            h_new = h_k + c_k * (t_lin - t_k)
            t_k = model.temperature_from_enthalpy(h_new)
        return t_k, h_new, g_top * (surface_c - t_lin[:, 0])

    def step(
        self,
        temperature_c: FloatArray,
        dt_s: ArrayLike,
        surface_c: ArrayLike,
        *,
        scheme: str | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Advance columns by ``dt_s``.

        TR-BDF2 is not monotone right after a jump of T_F (its trapezoidal stage overshoots
        by a few kelvin in the first cells when α·Δt/Δz² ≫ 1); implicit Euler is (M-matrix),
        so callers start a pass with a few implicit Euler steps (``scheme="euler"``).

        Args:
            temperature_c: cell temperatures, shape (m, n), degC.
            dt_s: step per column, s (scalar or (m,)).
            surface_c: T_F per column at the fractions :data:`STAGE_FRACTIONS` of the step,
                shape (3, m) (implicit Euler uses the last row only), degC.
            scheme: override of the configured scheme for this step.

        Returns:
            The new temperatures (m, n) and the heat that entered through the heated surface
            during the step (m,), J/m², as the scheme counts it (with an adiabatic bottom the
            stored energy grows by exactly this).
        """
        model = self.model
        t_n = np.asarray(temperature_c, dtype=float)
        m = t_n.shape[0]
        dt = np.asarray(dt_s, dtype=float)
        if dt.ndim == 0:
            dt = np.full(m, float(dt))
        surf = np.asarray(surface_c, dtype=float)
        if surf.shape != (3, m):
            surf = np.broadcast_to(surf, (3, m))
        euler = (scheme or self.config.scheme) == "euler"
        if self._kernel_args is not None:
            return self._step_compiled(t_n, dt, surf, euler)
        dz = model.dz_m
        h_n, _, lam_n = model.properties(t_n)
        h_n = h_n * dz
        if euler:
            t_new, _, q_new = self._stage(t_n, h_n, dt, surf[2])
            return t_new, dt * q_new
        # trapezoidal stage: explicit half uses the fluxes at t_n
        g_top, g = model.conductances(lam_n)
        flow = g[:, :-1] * (t_n[:, 1:] - t_n[:, :-1])
        div_n = np.zeros_like(t_n)
        div_n[:, :-1] += flow
        div_n[:, 1:] -= flow
        q_n = g_top * (surf[0] - t_n[:, 0])
        div_n[:, 0] += q_n
        if model.stack.bottom_temperature_c is not None:
            div_n[:, -1] += g[:, -1] * (model.stack.bottom_temperature_c - t_n[:, -1])
        half = 0.5 * GAMMA * dt
        t_mid, h_mid, q_mid = self._stage(t_n, h_n + half[:, None] * div_n, half, surf[1])
        # BDF2 stage
        w = 1.0 / (GAMMA * (2.0 - GAMMA))
        rhs = w * (h_mid * dz - (1.0 - GAMMA) ** 2 * h_n)
        beta = (1.0 - GAMMA) / (2.0 - GAMMA) * dt
        t_new, _, q_new = self._stage(t_mid, rhs, beta, surf[2])
        w_end = (1.0 - GAMMA) / (2.0 - GAMMA)
        heat = dt * ((q_n + q_mid) / (2.0 * (2.0 - GAMMA)) + w_end * q_new)
        return t_new, heat


def paper_temperature_rate(
    model: ColumnModel, temperature_c: FloatArray, surface_c: float
) -> FloatArray:
    """dT_i/dt = α(T_i)·((T_{i+1} − T_i)/Δz² − (T_i − T_{i−1})/Δz²), eq. (25), K/s.

    Nodes at the cell centres, each with its own layer's Δz and α(T_i) = λ/(ρc_p) (eq. (23)),
    T_{−1} = T_F (surface) and T_{n} = T_{n−1} (adiabatic bottom), as in the paper.
    """
    _, cap, lam = model.properties(temperature_c)
    alpha = lam / cap
    up = np.concatenate(([surface_c], temperature_c[:-1]))
    down = np.concatenate((temperature_c[1:], temperature_c[-1:]))
    out: FloatArray = alpha * ((down - temperature_c) - (temperature_c - up)) / model.dz_m**2
    return out


def explicit_euler_step(
    temperature_c: FloatArray, rate_k_s: FloatArray, dt_s: float
) -> FloatArray:
    """T_i(t + Δt) = T_i(t) + dT_i/dt·Δt, eq. (24)."""
    return temperature_c + rate_k_s * dt_s


def explicit_stability_number(model: ColumnModel, temperature_c: FloatArray, dt_s: float) -> float:
    """Max α·Δt/Δz² of the explicit scheme (stable only below 1/2)."""
    _, cap, lam = model.properties(temperature_c)
    return float(np.max(lam / cap * dt_s / model.dz_m**2))


def paper_explicit_euler(
    model: ColumnModel, surface_c: float, duration_s: float, *, dt_s: float = 1e-3
) -> FloatArray:
    """The paper's scheme (eq. (24)-(25)) over ``duration_s``: the baseline, (n,) degC.

    Stops early (returning the blown-up state) once a temperature is non-finite or beyond
    1e6 degC, which happens within a few steps at the paper's settings (α·Δt/Δz² ≈ 20).
    """
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        msg = f"dt_s must be > 0, got {dt_s}"
        raise GridError(msg)
    t = model.initial_state()
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(round(duration_s / dt_s)):
            t = explicit_euler_step(t, paper_temperature_rate(model, t, surface_c), dt_s)
            if not np.all(np.isfinite(t)) or np.max(np.abs(t)) > 1e6:
                break
    return t
