"""The temperature model run as a plant: the "nominal model as plant" of tests and benchmarks.

Integrates eq. (7) (through :func:`steady_state_temperature_c`) on a fine grid with the dead
time as a true delay of the speed, independent of the controller's ZOH discretisation, and
samples it like the machine does: the tool temperature at the TMS rate, the torque at 1 kHz
with an optional spindle run-out sinusoid at ``n/60`` Hz and noise.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fpj_control.core.filters import SampleBlock
from fpj_control.core.temperature_model import (
    TemperatureModelParams,
    steady_state_temperature_c,
)
from fpj_control.errors import ModelParameterError

#: torque as a function of (tool temperature degC, speed 1/min) -> N*m
TorqueLaw = Callable[[float, float], float]


@dataclass(frozen=True, eq=False)
class PlantSamples:
    """What the plant produced over one :meth:`TemperaturePlant.advance`."""

    temperature: SampleBlock
    torque: SampleBlock
    speed_rpm: float
    feed_rate_mm_min: float
    t_s: float


class TemperaturePlant:
    """Spindle speed and tool temperature of eq. (7) with the dead time, sampled."""

    def __init__(
        self,
        params: TemperatureModelParams,
        *,
        speed_rpm: float,
        temperature_c: float,
        torque_nm: float | TorqueLaw,
        feed_rate_mm_min: float,
        t0_s: float = 0.0,
        substep_s: float = 1.0e-3,
        tms_period_s: float = 1.0 / 220.0,
        runout_amplitude_nm: float = 0.0,
        torque_noise_nm: float = 0.0,
        temperature_noise_c: float = 0.0,
        seed: int = 0,
    ) -> None:
        """Start at rest at ``speed_rpm`` (the speed history before ``t0_s`` is constant)."""
        if substep_s <= 0 or tms_period_s <= 0:
            msg = "substep_s and tms_period_s must be > 0"
            raise ModelParameterError(msg)
        self.params = params
        self.speed_rpm = float(speed_rpm)
        self.temperature_c = float(temperature_c)
        self.feed_rate_mm_min = float(feed_rate_mm_min)
        self.t_s = float(t0_s)
        self._torque = torque_nm if callable(torque_nm) else (lambda _t, _n: float(torque_nm))
        self._h = substep_s
        self._tms = tms_period_s
        self._delay = round(params.dead_time_s / substep_s)
        self._history: deque[float] = deque([self.speed_rpm] * (self._delay + 1))
        self._phase = 0.0
        self._runout = runout_amplitude_nm
        self._torque_noise = torque_noise_nm
        self._temp_noise = temperature_noise_c
        self._rng = np.random.default_rng(seed)

    def torque_nm(self) -> float:
        """The torque now (without run-out and noise), N*m."""
        return self._torque(self.temperature_c, self.speed_rpm)

    def advance(self, acceleration_rpm_s: float, duration_s: float) -> PlantSamples:
        """Apply ``dn/dt`` for ``duration_s`` and return the samples of that interval."""
        steps = max(1, round(duration_s / self._h))
        h = self._h
        decay = math.exp(-h / self.params.tau_s)
        t_start = self.t_s
        temp_start = self.temperature_c
        times = t_start + h * np.arange(1, steps + 1)
        temps = np.empty(steps)
        torques = np.empty(steps)
        for i in range(steps):
            n_old = self.speed_rpm
            self.speed_rpm = n_old + acceleration_rpm_s * h
            self._history.append(self.speed_rpm)
            delayed_mid = 0.5 * (self._history[0] + self._history[1])
            self._history.popleft()
            torque = self._torque(self.temperature_c, 0.5 * (n_old + self.speed_rpm))
            t_ss = steady_state_temperature_c(
                self.params,
                speed_rpm=delayed_mid,
                torque_nm=torque,
                feed_rate_mm_min=self.feed_rate_mm_min,
            )
            self.temperature_c = t_ss + (self.temperature_c - t_ss) * decay
            self._phase += 2.0 * math.pi * 0.5 * (n_old + self.speed_rpm) / 60.0 * h
            temps[i] = self.temperature_c
            torques[i] = torque + self._runout * math.sin(self._phase)
        self.t_s = t_start + steps * h
        if self._torque_noise > 0:
            torques = torques + self._rng.normal(0.0, self._torque_noise, steps)
        j0 = math.floor(t_start / self._tms + 1e-9) + 1
        j1 = math.floor(self.t_s / self._tms + 1e-9)
        tms_times = self._tms * np.arange(j0, j1 + 1)
        tms_values = np.interp(
            tms_times, np.concatenate([[t_start], times]), np.concatenate([[temp_start], temps])
        )
        if self._temp_noise > 0:
            tms_values = tms_values + self._rng.normal(0.0, self._temp_noise, tms_values.size)
        t_first = tms_times[0] if tms_times.size else self.t_s
        return PlantSamples(
            temperature=SampleBlock.of(t_first, self._tms, tms_values),
            torque=SampleBlock.of(times[0], h, torques),
            speed_rpm=self.speed_rpm,
            feed_rate_mm_min=self.feed_rate_mm_min,
            t_s=self.t_s,
        )
