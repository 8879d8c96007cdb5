"""Torque and axial force of the tool on the aluminium sheet.

- Softening: the flow stress of the aluminium falls with temperature in the Johnson-Cook form
  ``1 - T*^m``, ``T* = (T - T_inf) / (T_solidus - T_inf)``; both the friction coefficient and
  the plunge stiffness follow it (the self-regulating effect of section 4.2).
- Torque of a flat tool face: ``M = (2/3) mu(T) F_a R_eff``.
- Force: depth -> static force ``k(T) max(E_t, 0)`` (no force above the surface), then two
  poles, one zero and a pure dead time (Zhao et al., section 2.2), plus the spindle run-out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fpj_sim.core.materials import AMBIENT_C, TOOL_DIAMETER_MM, Aluminium, Mechanics
from fpj_sim.core.plant_table import TOOL_RUNOUT_MM
from fpj_sim.core.signals import FloatArray, first_order_response
from fpj_sim.errors import ConfigError


def softening_factor(
    temperature_c: FloatArray | float, aluminium: Aluminium, mechanics: Mechanics
) -> FloatArray:
    """Flow-stress factor ``max(1 - T*^m, floor)`` of the aluminium (1 at ambient)."""
    span = aluminium.solidus_c - AMBIENT_C
    t_star = np.clip((np.asarray(temperature_c, dtype=float) - AMBIENT_C) / span, 0.0, 1.0)
    return np.maximum(1.0 - t_star**mechanics.softening_exponent, mechanics.minimum_softening)


def friction_torque_nm(
    axial_force_n: FloatArray | float,
    friction_coefficient: FloatArray | float,
    *,
    effective_radius_mm: float = TOOL_DIAMETER_MM / 2.0,
) -> FloatArray:
    """Torque of a flat tool face ``M = (2/3) mu F_a R_eff``, N·m (uniform contact pressure)."""
    force = np.asarray(axial_force_n, dtype=np.float64)
    return (
        (2.0 / 3.0)
        * np.asarray(friction_coefficient, dtype=np.float64)
        * force
        * (effective_radius_mm * 1e-3)
    )


@dataclass(frozen=True)
class ForceDynamics:
    """Plunge depth -> axial force dynamics ``(1 + s tz) e^(-s theta) / ((1 + s t1)(1 + s t2))``.

    Attributes:
        dead_time_s: pure dead time theta, s.
        pole1_tau_s: slow time constant t1, s.
        pole2_tau_s: fast time constant t2, s.
        zero_tau_s: zero time constant tz, s (between t2 and t1: monotone step response).
        runout_amplitude_mm: axial run-out of the tool face (sinusoid at n/60), mm; the
            calibrated tool's by default (``core/plant_table.py``).
    """

    dead_time_s: float = 0.08
    pole1_tau_s: float = 0.15
    pole2_tau_s: float = 0.03
    zero_tau_s: float = 0.05
    runout_amplitude_mm: float = TOOL_RUNOUT_MM

    def __post_init__(self) -> None:
        if not (self.dead_time_s >= 0 and self.pole1_tau_s > self.pole2_tau_s > 0):
            msg = f"force dynamics need dead time >= 0 and t1 > t2 > 0: {self}"
            raise ConfigError(msg)
        if not (0 <= self.zero_tau_s < self.pole1_tau_s and self.runout_amplitude_mm >= 0):
            msg = f"force dynamics need 0 <= tz < t1 and run-out >= 0: {self}"
            raise ConfigError(msg)

    def partial_fraction_gains(self) -> tuple[float, float]:
        """Gains (g1, g2) of ``g1/(1 + s t1) + g2/(1 + s t2)`` equal to the rational part."""
        span = self.pole1_tau_s - self.pole2_tau_s
        return (
            (self.pole1_tau_s - self.zero_tau_s) / span,
            (self.zero_tau_s - self.pole2_tau_s) / span,
        )


class ForcePlant:
    """Axial force from the plunge depth at the sample rate, with dead time and run-out."""

    def __init__(self, dynamics: ForceDynamics, *, sample_period_s: float) -> None:
        """Create the plant at rest (tool above the sheet).

        Args:
            dynamics: the transfer function and the run-out.
            sample_period_s: sample period, s.
        """
        self.dynamics = dynamics
        self.delay_samples = round(dynamics.dead_time_s / sample_period_s)
        self._decay = (
            math.exp(-sample_period_s / dynamics.pole1_tau_s),
            math.exp(-sample_period_s / dynamics.pole2_tau_s),
        )
        self._gains = dynamics.partial_fraction_gains()
        self.reset(depth_mm=-1.0)

    def reset(self, *, depth_mm: float) -> None:
        """Forget the history: the depth has been ``depth_mm`` for a long time, no force."""
        self._history = np.full(self.delay_samples, float(depth_mm))
        self._states = [0.0, 0.0]

    def step_block(
        self, depth_mm: FloatArray, stiffness_n_per_mm: float, runout_phase_rad: FloatArray
    ) -> FloatArray:
        """True axial force per sample for the depths of one block, N (never negative).

        Args:
            depth_mm: the plunge depth at each sample, mm below the surface.
            stiffness_n_per_mm: static stiffness k(T) over the block, N/mm.
            runout_phase_rad: spindle angle at each sample, rad.
        """
        n = len(depth_mm)
        joined = np.concatenate((self._history, depth_mm))
        delayed = joined[:n]
        self._history = joined[n:] if self.delay_samples else self._history
        static = stiffness_n_per_mm * np.maximum(delayed, 0.0)
        dynamic = np.zeros(n)
        for i, (decay, gain) in enumerate(zip(self._decay, self._gains, strict=True)):
            states = first_order_response(self._states[i], decay, gain * static)
            self._states[i] = float(states[-1])
            dynamic += states[:-1]
        runout = stiffness_n_per_mm * self.dynamics.runout_amplitude_mm * np.sin(runout_phase_rad)
        return np.maximum(dynamic + np.where(dynamic > 0.0, runout, 0.0), 0.0)
