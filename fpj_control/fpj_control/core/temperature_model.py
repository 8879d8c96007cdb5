"""Torque-adaptive model of the tool temperature T_F (Meyer et al. 2021, section 4).

Continuous model, eq. (16)-(18), states ``[n, T_F]``, input ``u = dn/dt``::

    dn/dt   = u
    dT_F/dt = c1 M n 2pi/60 / tau - T_F / tau + z,   z = (c2 v + c3 v^2 + c4 T_inf) / tau

(eq. (16) prints ``+T_F/tau``; eq. (7) and the ``-0.0991`` of eq. (18) fix the sign to minus.)
The dead time ``theta`` (0.128 s) sits between the speed and the temperature: the machine
follows the acceleration at once (``n`` is measured without delay), the heat reaches the
thermocouple and the TMS later, so ``T_F`` responds to ``n(t - theta)``. The exact
zero-order-hold discretisation with a fractional input delay gives the prediction model over

    x = [n, T_F, u[k-1], ..., u[k-d]],   d = ceil(theta / dt)

(see docs/control.md for the derivation and why not Pade). Parameters are read from and
written to YAML (``fpj_control/config/temperature_model_*.yaml``).

The project's own extension (not in the paper, off by default): a *slow mode*. The tool's
temperature relaxes with ``tau`` towards a mix of eq. (7)'s steady temperature and a slow
store ``T_s`` (the sheet and plastic around the friction zone warming up), which relaxes with
``tau_s`` towards the same steady temperature::

    tau   dT_F/dt = (1 - beta) T_eq + beta T_s - T_F,   T_eq = c1 P + c2 v + c3 v^2 + c4 T_inf
    tau_s dT_s/dt = T_eq - T_s

At rest ``T_F = T_s = T_eq``: the static map is eq. (7)'s; ``beta = 0`` is eq. (7) exactly.
With the slow mode the states are ``[n, T_F, u[k-1], ..., u[k-d], T_s]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from fpj_control.core.checks import require_finite_numbers, require_non_negative, require_positive
from fpj_control.core.model_file import (
    ModelFileFormat,
    config_path,
    read_model_file,
    write_model_file,
)
from fpj_control.errors import ModelParameterError

FloatArray = NDArray[np.float64]

#: the ``format`` key of a temperature model file
MODEL_FILE_FORMAT = "fpj_temperature_model"
#: the ``version`` written (and the highest read)
MODEL_FILE_VERSION = 2
RPM_TO_RAD_S = 2.0 * math.pi / 60.0

_PARAM_KEYS = (
    "c1_c_per_w",
    "c2_c_min_per_mm",
    "c3_c_min2_per_mm2",
    "c4",
    "tau_s",
    "ambient_temperature_c",
    "dead_time_s",
    "slow_fraction",
    "slow_time_constant_s",
)
#: the file layout (ambient temperature, dead time and the slow mode may be left out: defaults;
#: a version 1 file has no slow mode)
TEMPERATURE_MODEL_FILE = ModelFileFormat(
    name=MODEL_FILE_FORMAT,
    kind="temperature model",
    version=MODEL_FILE_VERSION,
    keys=_PARAM_KEYS,
    required=5,
    since={"slow_fraction": 2, "slow_time_constant_s": 2},
    header=(
        "# Tool-temperature model of fpj_control, Meyer et al. 2021 eq. (7)/(16)-(18).\n"
        "# c1 degC/W, c2 degC*min/mm, c3 degC*min^2/mm^2, c4 -, tau s, T_inf degC, dead time s,\n"
        "# slow mode (fpj's extension, 0 = eq. (7)): fraction beta -, time constant tau_s s\n"
    ),
)


@dataclass(frozen=True)
class TemperatureModelParams:
    """Parameters of eq. (7)/(16) and the dead time.

    Attributes:
        c1_c_per_w: c1 in degC/W (> 0).
        c2_c_min_per_mm: c2 in degC min/mm.
        c3_c_min2_per_mm2: c3 in degC min^2/mm^2.
        c4: c4, dimensionless (> 0).
        tau_s: time constant tau in s (> 0).
        ambient_temperature_c: T_inf in degC.
        dead_time_s: dead time between speed and measured temperature, s (>= 0).
        slow_fraction: ``beta``, the share of the steady temperature that reaches T_F through
            the slow store (0 <= beta < 1; 0 = eq. (7), no slow mode).
        slow_time_constant_s: ``tau_s`` of the slow store, s (> 0 when ``beta > 0``).
        material: material preset the parameters were identified for.
        source: where the numbers come from.
        fit: fit metrics written by the identification (name -> value).
    """

    c1_c_per_w: float
    c2_c_min_per_mm: float
    c3_c_min2_per_mm2: float
    c4: float
    tau_s: float
    ambient_temperature_c: float = 22.0
    dead_time_s: float = 0.128
    slow_fraction: float = 0.0
    slow_time_constant_s: float = 0.0
    material: str = ""
    source: str = ""
    fit: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check signs and finiteness (c1, c4, tau > 0 as in the paper's identification)."""
        require_finite_numbers(self, _PARAM_KEYS, error=ModelParameterError)
        require_positive(self, ("c1_c_per_w", "c4", "tau_s"), error=ModelParameterError)
        require_non_negative(
            self,
            ("dead_time_s", "slow_fraction", "slow_time_constant_s"),
            error=ModelParameterError,
        )
        if self.slow_fraction >= 1.0:
            msg = f"slow_fraction must be < 1, got {self.slow_fraction}"
            raise ModelParameterError(msg)
        if self.slow_fraction > 0.0 and self.slow_time_constant_s <= 0.0:
            msg = "slow_time_constant_s must be > 0 when slow_fraction > 0"
            raise ModelParameterError(msg)
        object.__setattr__(self, "fit", {str(k): float(v) for k, v in dict(self.fit).items()})

    @property
    def has_slow_mode(self) -> bool:
        """True when the model has the slow store ``T_s`` (``slow_fraction > 0``)."""
        return self.slow_fraction > 0.0


#: Table 2 of Meyer et al. 2021 (PE-HD 5 mm / EN AW-6082-T6 3 mm), dead time of section 5
TABLE2_PEHD_6082 = TemperatureModelParams(
    c1_c_per_w=0.250,
    c2_c_min_per_mm=-0.534,
    c3_c_min2_per_mm2=3.502e-4,
    c4=10.813,
    tau_s=10.096,
    ambient_temperature_c=22.0,
    dead_time_s=0.128,
    material="pehd_6082",
    source="Meyer et al. 2021, Table 2; dead time section 5",
)


def model_filename(material: str = "pehd_6082", *, slow_mode: bool = False) -> str:
    """The name of ``material``'s model file: eq. (7), or eq. (7) with the slow mode."""
    return f"temperature_model_{material}{'_slow_mode' if slow_mode else ''}.yaml"


def default_model_path(material: str = "pehd_6082", *, slow_mode: bool = False) -> Path:
    """The model file of ``material`` in the package's ``config`` folder (source tree)."""
    return config_path(model_filename(material, slow_mode=slow_mode))


def load_temperature_model(path: str | Path) -> TemperatureModelParams:
    """Read a model file written by :func:`save_temperature_model`.

    Raises:
        ModelFileError: the file is missing, not YAML, of another format or incomplete.
        ModelParameterError: the values are invalid (e.g. ``tau_s <= 0``).
    """
    return TemperatureModelParams(**read_model_file(path, TEMPERATURE_MODEL_FILE))


def save_temperature_model(path: str | Path, params: TemperatureModelParams) -> None:
    """Write ``params`` in the format :func:`load_temperature_model` reads."""
    write_model_file(path, TEMPERATURE_MODEL_FILE, params)


@overload
def power_w(torque_nm: float, speed_rpm: float) -> float: ...
@overload
def power_w(torque_nm: NDArray[np.float64], speed_rpm: ArrayLike) -> NDArray[np.float64]: ...
@overload
def power_w(torque_nm: ArrayLike, speed_rpm: NDArray[np.float64]) -> NDArray[np.float64]: ...
def power_w(torque_nm: ArrayLike, speed_rpm: ArrayLike) -> float | NDArray[np.float64]:
    """Spindle power ``P = M n 2pi/60`` in W, eq. (15) (the one definition outside the plant).

    Scalars give a float, arrays an array (element-wise).
    """
    if np.ndim(torque_nm) == 0 and np.ndim(speed_rpm) == 0:
        return float(np.asarray(torque_nm)) * float(np.asarray(speed_rpm)) * RPM_TO_RAD_S
    power: NDArray[np.float64] = np.asarray(torque_nm, dtype=float) * np.asarray(
        speed_rpm, dtype=float
    )
    return power * RPM_TO_RAD_S


def tool_temperature_rate_c_s(
    params: TemperatureModelParams,
    *,
    temperature_c: float,
    speed_rpm: float,
    torque_nm: float,
    feed_rate_mm_min: float,
) -> float:
    """``dT_F/dt`` in K/s, eq. (7) with ``P`` from eq. (15)."""
    v = feed_rate_mm_min
    return (
        params.c1_c_per_w * power_w(torque_nm, speed_rpm)
        + params.c2_c_min_per_mm * v
        + params.c3_c_min2_per_mm2 * v * v
        + params.c4 * params.ambient_temperature_c
        - temperature_c
    ) / params.tau_s


def steady_state_temperature_c(
    params: TemperatureModelParams, *, speed_rpm: float, torque_nm: float, feed_rate_mm_min: float
) -> float:
    """T_F where eq. (7) is at rest, degC."""
    return params.tau_s * tool_temperature_rate_c_s(
        params,
        temperature_c=0.0,
        speed_rpm=speed_rpm,
        torque_nm=torque_nm,
        feed_rate_mm_min=feed_rate_mm_min,
    )


def feed_disturbance_c_s(params: TemperatureModelParams, feed_rate_mm_min: float) -> float:
    """``z = (c2 v + c3 v^2 + c4 T_inf) / tau`` in K/s, eq. (16)/(17)."""
    return tool_temperature_rate_c_s(
        params, temperature_c=0.0, speed_rpm=0.0, torque_nm=0.0, feed_rate_mm_min=feed_rate_mm_min
    )


def continuous_matrices(
    params: TemperatureModelParams, torque_nm: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``A(M)``, ``B``, ``E`` of eq. (18): ``d[n, T_F]/dt = A(M) x + B u + E z``.

    ``A(M) = [[0, 0], [c1 M 2pi/60 / tau, -1/tau]]``, ``B = [1, 0]^T``, ``E = [0, 1]^T``.
    """
    a21 = params.c1_c_per_w * torque_nm * RPM_TO_RAD_S / params.tau_s
    a = np.array([[0.0, 0.0], [a21, -1.0 / params.tau_s]])
    return a, np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])


def delay_steps(dead_time_s: float, step_s: float) -> tuple[int, float]:
    """Split a dead time into ``d`` steps: ``theta = (d - 1) dt + frac``, ``0 < frac <= dt``.

    Returns ``(0, 0.0)`` for no dead time.
    """
    if step_s <= 0.0 or not math.isfinite(step_s):
        msg = f"step_s must be > 0, got {step_s}"
        raise ModelParameterError(msg)
    if dead_time_s <= 0.0:
        return 0, 0.0
    d = max(1, math.ceil(dead_time_s / step_s - 1e-9))
    return d, dead_time_s - (d - 1) * step_s


def _zoh_eq18(a21: float, lam: float, h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact ZOH of eq. (18) over ``h``: ``Phi = e^{A h}``, ``Gamma = int e^{A s} B``, ``Gz``.

    Closed form for ``A = [[0, 0], [a21, -lam]]`` with ``g(h) = (1 - e^{-lam h}) / lam``:
    ``Phi = [[1, 0], [a21 g, e^{-lam h}]]``, ``Gamma = [h, a21 (h - g) / lam]``,
    ``Gz = [0, g]`` (the effect of a constant ``z``).
    """
    e = math.exp(-lam * h)
    g = -math.expm1(-lam * h) / lam
    phi = np.array([[1.0, 0.0], [a21 * g, e]])
    gamma = np.array([h, a21 * (h - g) / lam])
    return phi, gamma, np.array([0.0, g])


@dataclass(frozen=True, eq=False)
class DiscreteTemperatureModel:
    """Discrete prediction model ``x[k+1] = A x[k] + B u[k] + w + g d`` over one step.

    States ``x = [n, T_F, u[k-1], ..., u[k-d]]`` (and ``T_s`` last with the slow mode);
    ``d`` (degC) is an additive disturbance of
    the steady temperature (it enters like ``z``: ``dT_F/dt += d / tau``).

    Attributes:
        a: ``A`` (n_x x n_x).
        b: ``B`` (n_x x 1).
        affine: ``w`` from the feed rate and the ambient, eq. (16) (n_x).
        disturbance_gain: ``g``, the effect of ``d`` = 1 K over one step (n_x).
        step_s: the step ``dt``, s.
        delay_steps: ``d``.
    """

    a: FloatArray
    b: FloatArray
    affine: FloatArray
    disturbance_gain: FloatArray
    step_s: float
    delay_steps: int


def state_patterns(
    n_delay: int, *, slow_mode: bool = False
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Structural nonzeros of ``A`` and ``B`` of :func:`discretize` for ``d = n_delay``.

    With ``slow_mode`` the last state is the slow store ``T_s``.
    """
    n_x = 2 + n_delay + (1 if slow_mode else 0)
    a = np.zeros((n_x, n_x), bool)
    b = np.zeros((n_x, 1), bool)
    a[0, 0] = True
    rows = (1, n_x - 1) if slow_mode else (1,)
    for row in rows:
        a[row, :] = True
        if n_delay <= 1:
            b[row, 0] = True
    b[0, 0] = True
    if n_delay >= 1:
        b[2, 0] = True
        for i in range(1, n_delay):
            a[2 + i, 1 + i] = True
    return a, b


def n_states(params: TemperatureModelParams, n_delay: int) -> int:
    """Number of model states: ``n``, ``T_F``, ``d`` delayed inputs and ``T_s`` if any."""
    return 2 + n_delay + (1 if params.has_slow_mode else 0)


def continuous_two_mode_matrices(
    params: TemperatureModelParams, torque_nm: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``A(M)``, ``B``, ``E`` of the model with the slow mode over ``[n, T_F, T_s]``.

    ``d[n, T_F, T_s]/dt = A(M) x + B u + E z`` with ``z`` as in eq. (16)/(17) (K/s, the
    steady-temperature part ``c2 v + c3 v^2 + c4 T_inf`` over ``tau``; the disturbance ``d``
    enters as ``d / tau``): eq. (18) with ``T_F``'s input split into ``(1 - beta)`` direct
    and ``beta`` through ``T_s``; ``beta = 0`` gives eq. (18)'s ``A``, ``B``, ``E``.
    """
    beta = params.slow_fraction
    tau, tau_s = params.tau_s, params.slow_time_constant_s
    p_per_rpm = params.c1_c_per_w * torque_nm * RPM_TO_RAD_S  # degC of T_eq per 1/min
    a = np.array(
        [
            [0.0, 0.0, 0.0],
            [(1.0 - beta) * p_per_rpm / tau, -1.0 / tau, beta / tau],
            [p_per_rpm / tau_s, 0.0, -1.0 / tau_s],
        ]
    )
    b = np.array([[1.0], [0.0], [0.0]])
    e = np.array([[0.0], [1.0 - beta], [tau / tau_s]])
    return a, b, e


def _zoh_two_mode(
    params: TemperatureModelParams, torque_nm: float, h: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact ZOH over ``h`` of the model with the slow mode (matrix exponential).

    Returns ``Phi = e^{A h}`` (3 x 3), ``Gamma = int e^{A s} B`` and ``Gz = int e^{A s} E``
    (per K/s of ``z``), from the exponential of the block matrix ``[[A, B, E], [0, 0, 0]]``.
    """
    a, b, e = continuous_two_mode_matrices(params, torque_nm)
    block = np.zeros((5, 5))
    block[:3, :3] = a
    block[:3, 3:4] = b
    block[:3, 4:5] = e
    m = expm(block * h)
    return m[:3, :3], m[:3, 3], m[:3, 4]


def _thermal_zoh(
    params: TemperatureModelParams, torque_nm: float, h: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``Phi``, ``Gamma``, ``Gz`` over ``h`` of the thermal part ``[n, T_F]`` (``, T_s``).

    ``Gz`` is the effect of a constant ``z`` = 1 K/s (eq. (16)) held over ``h``.
    """
    if params.has_slow_mode:
        return _zoh_two_mode(params, torque_nm, h)
    a_c, _, _ = continuous_matrices(params, torque_nm)
    return _zoh_eq18(float(a_c[1, 0]), 1.0 / params.tau_s, h)


def discretize(
    params: TemperatureModelParams,
    *,
    torque_nm: float,
    feed_rate_mm_min: float,
    step_s: float,
) -> DiscreteTemperatureModel:
    """Exact ZOH discretisation of eq. (18) at the torque ``M`` with the dead time.

    With ``theta = (d - 1) dt + f`` and ``n_d[k] = n(k dt - theta)``, over one step
    ``T[k+1] = Phi21 n_d[k] + Phi22 T[k] + Gamma_T(dt - f) u[k-d+1]
    + (Phi(dt - f) Gamma(f))_T u[k-d] + Gz_T z``, and ``n_d[k] = n[k] - dt (u[k-1] + ...
    + u[k-d+1]) - f u[k-d]`` eliminates ``n_d``. With the slow mode the same holds for each
    thermal row (``T_F`` and ``T_s``, the last state).
    """
    d, frac = delay_steps(params.dead_time_s, step_s)
    n_x = n_states(params, d)
    phi, gamma, gz = _thermal_zoh(params, torque_nm, step_s)
    # thermal rows: (row of the thermal block, row of x); columns of T_F / T_s in x
    rows = ((1, 1), (2, n_x - 1)) if params.has_slow_mode else ((1, 1),)
    a = np.zeros((n_x, n_x))
    b = np.zeros((n_x, 1))
    a[0, 0] = 1.0
    b[0, 0] = step_s
    for j, row in rows:
        a[row, 0] = phi[j, 0]
        for jj, col in rows:
            a[row, col] = phi[j, jj]
    if d == 0:
        for j, row in rows:
            b[row, 0] = gamma[j]
    else:
        phi_rest, gamma_new, _ = _thermal_zoh(params, torque_nm, step_s - frac)
        _, gamma_old, _ = _thermal_zoh(params, torque_nm, frac)
        g_old_all = phi_rest @ gamma_old
        for j, row in rows:
            g_new = gamma_new[j]
            g_old = float(g_old_all[j])
            # n_d = n - dt * (u[k-1] + ... + u[k-d+1]) - frac * u[k-d]
            for i in range(1, d):
                a[row, 1 + i] = -phi[j, 0] * step_s
            a[row, 1 + d] = -phi[j, 0] * frac + g_old
            if d == 1:
                b[row, 0] = g_new
            else:
                a[row, d] += g_new
        b[2, 0] = 1.0
        for i in range(1, d):
            a[2 + i, 1 + i] = 1.0
    z = feed_disturbance_c_s(params, feed_rate_mm_min)
    lam = 1.0 / params.tau_s
    affine = np.zeros(n_x)
    gain = np.zeros(n_x)
    for j, row in rows:
        affine[row] = gz[j] * z
        gain[row] = gz[j] * lam
    return DiscreteTemperatureModel(
        a=a, b=b, affine=affine, disturbance_gain=gain, step_s=step_s, delay_steps=d
    )
