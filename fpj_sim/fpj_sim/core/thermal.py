"""The thermal plant: eq. (7) with the power of eq. (15), integrated exactly at 1 kHz."""

from __future__ import annotations

import math

import numpy as np

from fpj_sim.core.materials import AMBIENT_C, ThermalPlantParams
from fpj_sim.core.signals import BoolArray, FloatArray, first_order_response

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def spindle_power_w(torque_nm: FloatArray | float, speed_rpm: FloatArray | float) -> FloatArray:
    """Spindle power ``P = M n 2 pi / 60``, W (eq. (15)); ``n`` in 1/min, ``M`` in N·m."""
    torque = np.asarray(torque_nm, dtype=np.float64)
    return torque * np.asarray(speed_rpm, dtype=np.float64) * RPM_TO_RAD_S


def equilibrium_temperature_c(
    params: ThermalPlantParams,
    power_w: FloatArray | float,
    feed_rate_mm_min: FloatArray | float,
    *,
    ambient_c: float = AMBIENT_C,
) -> FloatArray:
    """Right-hand side of eq. (7) without ``-T_F``: ``c1 P + c2 v + c3 v^2 + c4 T_inf``, degC.

    It is the temperature eq. (7) relaxes to (its steady state) for constant P and v.
    """
    v = np.asarray(feed_rate_mm_min, dtype=np.float64)
    return (
        params.c1_c_per_w * np.asarray(power_w, dtype=np.float64)
        + params.c2_c_min_per_mm * v
        + params.c3_c_min2_per_mm2 * v * v
        + params.c4 * ambient_c
    )


def temperature_rate_c_s(
    params: ThermalPlantParams,
    temperature_c: float,
    power_w: float,
    feed_rate_mm_min: float,
    *,
    ambient_c: float = AMBIENT_C,
) -> float:
    """``dT_F/dt`` of eq. (7), degC/s."""
    target = equilibrium_temperature_c(params, power_w, feed_rate_mm_min, ambient_c=ambient_c)
    return float((target - temperature_c) / params.tau_s)


class ThermalPlant:
    """Tool temperature T_F: eq. (7) while the tool rubs on the sheet, free cooling otherwise.

    In contact the exact exponential step of eq. (7) is taken with P and v held over each
    sample; out of contact the tool cools towards ambient with ``free_cooling_tau_s``
    (eq. (7) describes the joining process only; without contact there is no friction zone).
    """

    def __init__(
        self,
        params: ThermalPlantParams,
        *,
        sample_period_s: float,
        free_cooling_tau_s: float,
        ambient_c: float = AMBIENT_C,
    ) -> None:
        """Set up the plant at ambient temperature.

        Args:
            params: eq. (7) parameters.
            sample_period_s: integration step, s.
            free_cooling_tau_s: time constant of the tool cooling out of contact, s.
            ambient_c: T_inf, degC.
        """
        self.params = params
        self.ambient_c = ambient_c
        self.temperature_c = ambient_c
        self._decay_contact = math.exp(-sample_period_s / params.tau_s)
        self._decay_free = math.exp(-sample_period_s / free_cooling_tau_s)

    def reset(self, temperature_c: float | None = None) -> None:
        """Put the tool at ``temperature_c`` (ambient by default)."""
        self.temperature_c = self.ambient_c if temperature_c is None else temperature_c

    def step_block(
        self, power_w: FloatArray, feed_rate_mm_min: float, contact: BoolArray
    ) -> FloatArray:
        """Integrate one block of samples; returns the ``n + 1`` temperatures incl. the start.

        Args:
            power_w: friction power per sample, W.
            feed_rate_mm_min: feed rate over the block, mm/min.
            contact: per sample, whether the tool rubs on the sheet (bool array).
        """
        target = np.where(
            contact,
            equilibrium_temperature_c(
                self.params, power_w, feed_rate_mm_min, ambient_c=self.ambient_c
            ),
            self.ambient_c,
        )
        decay = np.where(contact, self._decay_contact, self._decay_free)
        temps = first_order_response(self.temperature_c, decay, target)
        self.temperature_c = float(temps[-1])
        return temps
