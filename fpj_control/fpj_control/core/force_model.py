"""Plunge depth -> axial force model of the force MPC (Zhao et al.; Meyer et al. 2020).

Continuous model: two poles, one zero, a pure dead time and a gain that falls with the tool
temperature (hotter aluminium yields)::

    F_a(s) = K(T) (1 + s t_z) e^(-s theta) / ((1 + s t_1)(1 + s t_2)) E_t(s)
    K(T)   = max(K_ref + dK/dT D + c D^2, K_min),  D = T - T_ref          N/mm

The gain is the second-order expansion of a concave softening law about ``T_ref`` (a metal's
flow stress falls faster the hotter it is, so ``c <= 0``); below the parabola's vertex it is held
at the vertex value, so the gain never rises with temperature. ``c = 0`` is the linear gain.

The rational part is split into two first-order modes ``g_i / (1 + s t_i)`` (``g_1 + g_2 = 1``)
whose states ``z_1 + z_2 = F_a`` are in newtons. The exact zero-order-hold discretisation with
the fractional dead time ``theta = (d - 1) dt + f`` gives the prediction model over

    x = [z_1, z_2, u[k-1], ..., u[k-d]]

with the input ``u`` = commanded plunge depth, mm. The gain multiplies the delayed depth where it
enters the modes, so a gain scheduled per stage from the (predicted) temperature keeps the model
linear in the states (an LTV model). Parameters are read from and written to YAML
(``fpj_control/config/force_model_*.yaml``); ``fpj-identify-force`` (fpj_studies) fits them to step
tests on the simulated machine.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from fpj_control.core.checks import require_finite_numbers, require_non_negative
from fpj_control.core.model_file import (
    ModelFileFormat,
    config_path,
    read_model_file,
    write_model_file,
)
from fpj_control.core.temperature_model import delay_steps
from fpj_control.errors import ModelParameterError

FloatArray = NDArray[np.float64]

#: the ``format`` key of a force model file
FORCE_MODEL_FILE_FORMAT = "fpj_force_model"
#: the ``version`` written (and the highest read); version 1 files have no curvature (``c = 0``)
FORCE_MODEL_FILE_VERSION = 2

_PARAM_KEYS = (
    "gain_ref_n_per_mm",
    "gain_slope_n_per_mm_k",
    "reference_temperature_c",
    "gain_min_n_per_mm",
    "dead_time_s",
    "pole1_tau_s",
    "pole2_tau_s",
    "zero_tau_s",
    "gain_curvature_n_per_mm_k2",
)
#: the file layout (every parameter but the curvature required: version 1 files lack it)
FORCE_MODEL_FILE = ModelFileFormat(
    name=FORCE_MODEL_FILE_FORMAT,
    kind="force model",
    version=FORCE_MODEL_FILE_VERSION,
    keys=_PARAM_KEYS,
    required=len(_PARAM_KEYS) - 1,
    since={"gain_curvature_n_per_mm_k2": 2},
    header=(
        "# Plunge depth -> axial force model of fpj_control (two poles, one zero, dead time,\n"
        "# gain K(T) = max(K_ref + dK/dT D + c D^2, K_min), D = T - T_ref, held at the\n"
        "# vertex below it). N/mm, N/(mm K), N/(mm K^2), degC, s.\n"
        "# Written by fpj-identify-force (step tests on the simulated machine).\n"
    ),
)


@dataclass(frozen=True)
class ForceModelParams:
    """Parameters of the depth -> force model.

    Attributes:
        gain_ref_n_per_mm: static gain ``K_ref`` at ``reference_temperature_c``, N/mm (> 0).
        gain_slope_n_per_mm_k: ``dK/dT``, N/(mm K) (<= 0 for a softening metal).
        reference_temperature_c: ``T_ref``, degC.
        gain_min_n_per_mm: floor ``K_min`` of the gain, N/mm (> 0, <= K_ref).
        dead_time_s: ``theta`` from the depth command to the force, s (>= 0).
        pole1_tau_s: slow time constant ``t_1``, s.
        pole2_tau_s: fast time constant ``t_2``, s (``0 < t_2 < t_1``).
        zero_tau_s: zero time constant ``t_z``, s (>= 0).
        gain_curvature_n_per_mm_k2: ``c`` of the gain, N/(mm K^2) (<= 0: softening
            accelerates with temperature; 0 = linear gain).
        material: material preset the parameters were identified on.
        source: where the numbers come from.
        fit: fit metrics written by the identification (name -> value).
    """

    gain_ref_n_per_mm: float
    gain_slope_n_per_mm_k: float
    reference_temperature_c: float
    gain_min_n_per_mm: float
    dead_time_s: float
    pole1_tau_s: float
    pole2_tau_s: float
    zero_tau_s: float
    gain_curvature_n_per_mm_k2: float = 0.0
    material: str = ""
    source: str = ""
    fit: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check types, finiteness and signs."""
        require_finite_numbers(self, _PARAM_KEYS, error=ModelParameterError)
        if not 0.0 < self.gain_min_n_per_mm <= self.gain_ref_n_per_mm:
            msg = (
                f"need 0 < gain_min_n_per_mm <= gain_ref_n_per_mm, got "
                f"{self.gain_min_n_per_mm} and {self.gain_ref_n_per_mm}"
            )
            raise ModelParameterError(msg)
        if self.gain_slope_n_per_mm_k > 0.0:
            msg = (
                f"gain_slope_n_per_mm_k must be <= 0 (softening), got {self.gain_slope_n_per_mm_k}"
            )
            raise ModelParameterError(msg)
        if self.gain_curvature_n_per_mm_k2 > 0.0:
            msg = (
                "gain_curvature_n_per_mm_k2 must be <= 0 (softening accelerates with "
                f"temperature), got {self.gain_curvature_n_per_mm_k2}"
            )
            raise ModelParameterError(msg)
        require_non_negative(self, ("dead_time_s", "zero_tau_s"), error=ModelParameterError)
        if not 0.0 < self.pole2_tau_s < self.pole1_tau_s:
            msg = (
                f"need 0 < pole2_tau_s < pole1_tau_s, got {self.pole2_tau_s} and "
                f"{self.pole1_tau_s}"
            )
            raise ModelParameterError(msg)
        object.__setattr__(self, "fit", {str(k): float(v) for k, v in dict(self.fit).items()})


def force_gain_n_per_mm(params: ForceModelParams, temperature_c: ArrayLike) -> FloatArray:
    """Static gain ``K(T) = max(K_ref + dK/dT D + c D^2, K_min)``, ``D = T - T_ref``, N/mm.

    With ``c < 0`` the parabola peaks at ``D_v = -dK/dT / (2 c)`` (at or below ``T_ref``);
    colder than that the gain keeps its peak value, so it never rises with temperature.
    """
    delta = np.asarray(temperature_c, dtype=float) - params.reference_temperature_c
    slope = params.gain_slope_n_per_mm_k
    curvature = params.gain_curvature_n_per_mm_k2
    if curvature < 0.0:
        delta = np.maximum(delta, -slope / (2.0 * curvature))
    gain = params.gain_ref_n_per_mm + slope * delta + curvature * delta * delta
    return np.maximum(gain, params.gain_min_n_per_mm)


def modal_gains(params: ForceModelParams) -> tuple[float, float]:
    """``(g_1, g_2)`` with ``(1 + s t_z)/((1 + s t_1)(1 + s t_2)) = sum g_i/(1 + s t_i)``."""
    span = params.pole1_tau_s - params.pole2_tau_s
    return (
        (params.pole1_tau_s - params.zero_tau_s) / span,
        (params.zero_tau_s - params.pole2_tau_s) / span,
    )


@dataclass(frozen=True, eq=False)
class DiscreteForceModel:
    """The unit-gain part of the discrete model over one step ``dt``.

    ``z_i[k+1] = decay_i z_i[k] + K[k] (new_i u[k-d+1] + old_i u[k-d])`` (for ``d = 0``:
    ``K[k] new_i u[k]``), ``F = z_1 + z_2``.

    Attributes:
        decay: ``exp(-dt / t_i)`` (2).
        new_input: weights of the newer delayed input (2).
        old_input: weights of the older delayed input (2).
        delay_steps: ``d``.
        step_s: ``dt``, s.
    """

    decay: FloatArray
    new_input: FloatArray
    old_input: FloatArray
    delay_steps: int
    step_s: float

    @property
    def n_states(self) -> int:
        """``2 + d``."""
        return 2 + self.delay_steps


def discretize_force_model(params: ForceModelParams, *, step_s: float) -> DiscreteForceModel:
    """Exact ZOH discretisation of the two modes with the fractional dead time.

    Over one step the delayed depth is ``u[k-d]`` for the first ``f`` seconds and
    ``u[k-d+1]`` for the remaining ``dt - f`` (``theta = (d - 1) dt + f``), so mode ``i`` gets
    ``g_i (1 - e^{-(dt-f)/t_i})`` of the newer and ``g_i (e^{-(dt-f)/t_i} - e^{-dt/t_i})`` of
    the older input.
    """
    d, frac = delay_steps(params.dead_time_s, step_s)
    taus = np.array([params.pole1_tau_s, params.pole2_tau_s])
    gains = np.array(modal_gains(params))
    decay = np.exp(-step_s / taus)
    if d == 0:
        new = gains * (1.0 - decay)
        old = np.zeros(2)
    else:
        rest = np.exp(-(step_s - frac) / taus)
        new = gains * (1.0 - rest)
        old = gains * (rest - decay)
    return DiscreteForceModel(
        decay=decay, new_input=new, old_input=old, delay_steps=d, step_s=step_s
    )


def force_state_patterns(n_delay: int) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Structural nonzeros of ``A`` and ``B`` of :func:`force_matrices` for ``d = n_delay``."""
    n_x = 2 + n_delay
    a = np.zeros((n_x, n_x), bool)
    b = np.zeros((n_x, 1), bool)
    a[0, 0] = a[1, 1] = True
    if n_delay == 0:
        b[:2, 0] = True
        return a, b
    b[2, 0] = True
    for i in range(1, n_delay):
        a[2 + i, 1 + i] = True
    a[:2, 1 + n_delay] = True  # u[k-d]
    if n_delay == 1:
        b[:2, 0] = True
    else:
        a[:2, n_delay] = True  # u[k-d+1]
    return a, b


def force_matrices(
    model: DiscreteForceModel, gains_n_per_mm: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """``A[k]``, ``B[k]`` per stage for the gains ``K[k]`` (one per stage, N/mm).

    Returns:
        ``A`` (n_stages x n_x x n_x) and ``B`` (n_stages x n_x x 1).
    """
    k = np.atleast_1d(np.asarray(gains_n_per_mm, dtype=float))
    d = model.delay_steps
    n_x = model.n_states
    a = np.zeros((k.size, n_x, n_x))
    b = np.zeros((k.size, n_x, 1))
    a[:, 0, 0] = model.decay[0]
    a[:, 1, 1] = model.decay[1]
    new = k[:, None] * model.new_input[None, :]
    old = k[:, None] * model.old_input[None, :]
    if d == 0:
        b[:, :2, 0] = new
        return a, b
    b[:, 2, 0] = 1.0
    for i in range(1, d):
        a[:, 2 + i, 1 + i] = 1.0
    a[:, :2, 1 + d] = old
    if d == 1:
        b[:, :2, 0] = new
    else:
        a[:, :2, d] = new
    return a, b


def steady_state(model: DiscreteForceModel, gain_n_per_mm: float, depth_mm: float) -> FloatArray:
    """The state at rest after the depth has stayed at ``depth_mm`` for long (gain ``K``)."""
    x = np.full(model.n_states, float(depth_mm))
    total = model.new_input + model.old_input
    x[:2] = gain_n_per_mm * depth_mm * total / (1.0 - model.decay)
    return x


def simulate_force_n(
    params: ForceModelParams,
    depth_mm: ArrayLike,
    temperature_c: ArrayLike,
    *,
    step_s: float,
) -> FloatArray:
    """Model force ``F[0..N]`` (N) for depths ``u[0..N-1]`` (mm) held over each step.

    Starts at rest at ``u[0]`` and the gain of ``T[0]``; the gain of step ``k`` is
    ``K(T[k])``. ``F[k]`` is the force at the start of step ``k``. Vectorised (one linear
    filter per mode), used by the identification.
    """
    u = np.asarray(depth_mm, dtype=float)
    gains = force_gain_n_per_mm(params, np.broadcast_to(temperature_c, u.shape))
    model = discretize_force_model(params, step_s=step_s)
    d = model.delay_steps
    padded = np.concatenate((np.full(d, u[0]), u))
    newer = padded[1 : u.size + 1] if d else u
    older = padded[: u.size]
    x0 = steady_state(model, float(gains[0]), float(u[0]))
    force = np.full(u.size + 1, x0[0] + x0[1])
    force[1:] = 0.0
    for i in range(2):
        drive = gains * (model.new_input[i] * newer + model.old_input[i] * older)
        states, _ = lfilter([1.0], [1.0, -model.decay[i]], drive, zi=[model.decay[i] * x0[i]])
        force[1:] += states
    return force


def default_force_model_path(material: str = "pehd_6082") -> Path:
    """The force model file of ``material`` in the package's ``config`` folder (source tree)."""
    return config_path(f"force_model_{material}.yaml")


def load_force_model(path: str | Path) -> ForceModelParams:
    """Read a model file written by :func:`save_force_model`.

    Raises:
        ModelFileError: the file is missing, not YAML, of another format or incomplete.
        ModelParameterError: the values are invalid (e.g. ``pole2_tau_s >= pole1_tau_s``).
    """
    return ForceModelParams(**read_model_file(path, FORCE_MODEL_FILE))


def save_force_model(path: str | Path, params: ForceModelParams) -> None:
    """Write ``params`` in the format :func:`load_force_model` reads."""
    write_model_file(path, FORCE_MODEL_FILE, params)
