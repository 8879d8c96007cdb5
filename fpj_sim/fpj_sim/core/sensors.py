"""Sensors: the in-tool thermocouple, its TMS / WLAN link, the dynamometer noise.

The thermocouple is a first-order lag of T_F. The TMS samples it at 220 Hz; each sample
travels over WLAN with a latency (base + exponential jitter, capped) and arrives in order
(a late sample holds up the following ones). Samples are delivered in the tick in which they
*arrive*; their measurement times stay exact.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from fpj_sim.core.faults import FaultInjector
from fpj_sim.core.signals import FloatArray, first_order_response
from fpj_sim.errors import ConfigError


@dataclass(frozen=True)
class SensorConfig:
    """Sensor properties.

    Attributes:
        force_noise_n: white noise of the dynamometer force, N (1 sigma).
        torque_noise_nm: white noise of the dynamometer torque, N·m (1 sigma).
        thermocouple_tau_s: time constant of the in-tool thermocouple, s.
        thermocouple_noise_c: white noise of a TMS sample, K (1 sigma).
        tms_rate_hz: TMS sample rate, Hz (220 Hz, section 3.2).
        tms_latency_s: fixed part of the WLAN latency, s.
        tms_jitter_mean_s: mean of the exponential latency jitter, s.
        tms_jitter_max_s: cap of the jitter, s.
        noise_scale: factor on every noise amplitude (0: noise-free measurements).
    """

    force_noise_n: float = 15.0
    torque_noise_nm: float = 0.2
    thermocouple_tau_s: float = 0.05
    thermocouple_noise_c: float = 0.3
    tms_rate_hz: float = 220.0
    tms_latency_s: float = 0.010
    tms_jitter_mean_s: float = 0.006
    tms_jitter_max_s: float = 0.05
    noise_scale: float = 1.0

    def __post_init__(self) -> None:
        non_negative = (
            self.force_noise_n,
            self.torque_noise_nm,
            self.thermocouple_noise_c,
            self.tms_latency_s,
            self.tms_jitter_mean_s,
            self.tms_jitter_max_s,
            self.noise_scale,
        )
        if not all(math.isfinite(v) and v >= 0 for v in non_negative):
            msg = f"sensor noise, latency and jitter must be finite and >= 0: {self}"
            raise ConfigError(msg)
        if not (self.thermocouple_tau_s > 0 and 1.0 <= self.tms_rate_hz <= 10_000.0):
            msg = f"thermocouple tau must be > 0 and the TMS rate in [1, 10000] Hz: {self}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class TemperatureBlock:
    """Consecutive TMS samples that arrived in one tick.

    Attributes:
        first_sequence: TMS index of the first sample (gaps between blocks = lost samples).
        stamp_s: measurement time of the first sample, s.
        sample_period_s: time between the samples, s.
        temperature_c: the samples, degC (NaN/inf where invalid).
    """

    first_sequence: int
    stamp_s: float
    sample_period_s: float
    temperature_c: FloatArray


class Thermocouple:
    """First-order lag of the tool temperature, evaluated on the plant's sample grid."""

    def __init__(self, tau_s: float, *, sample_period_s: float, initial_c: float) -> None:
        """Create the sensor at ``initial_c``."""
        self._decay = math.exp(-sample_period_s / tau_s)
        self.reading_c = initial_c

    def reset(self, temperature_c: float) -> None:
        """Set the junction temperature."""
        self.reading_c = temperature_c

    def step_block(self, tool_temperature_c: FloatArray) -> FloatArray:
        """Readings at the ``n + 1`` grid points of a block for the ``n + 1`` plant states.

        The plant states ``T[0..n]`` hold over the samples; the reading is the exact lag of
        the zero-order-held ``T[0..n-1]``.
        """
        readings = first_order_response(self.reading_c, self._decay, tool_temperature_c[:-1])
        self.reading_c = float(readings[-1])
        return readings


class TmsLink:
    """The TMS: samples the thermocouple at its rate, sends over WLAN, delivers on arrival."""

    def __init__(self, config: SensorConfig, *, origin_s: float = 0.0) -> None:
        """Create the link with its sample grid starting at ``origin_s``."""
        self.config = config
        self.period_s = 1.0 / config.tms_rate_hz
        self._sequence = 0
        self.restart(origin_s, np.random.default_rng(0), np.random.default_rng(1))

    def restart(
        self, origin_s: float, noise_rng: np.random.Generator, latency_rng: np.random.Generator
    ) -> None:
        """Start a new sample grid at ``origin_s``; samples still in flight are discarded."""
        self._origin_s = origin_s
        self._next_j = 0
        self._last_arrival_s = -math.inf
        self._in_flight: deque[tuple[float, int, float, float]] = deque()
        self._noise_rng = noise_rng
        self._latency_rng = latency_rng
        self.samples_lost = 0

    def _sample_times(self, start_s: float, end_s: float) -> np.ndarray:
        """Times (after the origin) of the grid samples in ``[start_s, end_s)``."""
        j_end = max(math.ceil(end_s / self.period_s - 1e-9), self._next_j)
        j = np.arange(self._next_j, j_end)
        self._next_j = j_end
        return j * self.period_s

    def step_block(
        self,
        tick_start_s: float,
        grid_s: FloatArray,
        readings_c: FloatArray,
        faults: FaultInjector,
    ) -> list[TemperatureBlock]:
        """Sample the readings of one tick, send them, return the blocks that arrived in it.

        Times count from the origin of :meth:`restart`, so that a weld's samples do not
        depend on when (in absolute sim time) it started.

        Args:
            tick_start_s: start of the tick after the origin, s.
            grid_s: the ``n + 1`` grid times of the tick relative to its start (0 .. tick).
            readings_c: the thermocouple readings at those times.
            faults: the fault injector (dropouts, invalid values, frozen, spikes).
        """
        cfg = self.config
        end_s = tick_start_s + float(grid_s[-1])
        times = self._sample_times(tick_start_s, end_s)
        if len(times):
            values = np.interp(times - tick_start_s, grid_s, readings_c)
            sigma = cfg.thermocouple_noise_c * cfg.noise_scale
            if sigma > 0:
                values = values + self._noise_rng.normal(0.0, sigma, len(times))
            absolute = times + self._origin_s
            values = faults.apply("temperature", absolute, values, self.period_s)
            jitter = np.minimum(
                self._latency_rng.exponential(cfg.tms_jitter_mean_s, len(times))
                if cfg.tms_jitter_mean_s > 0
                else np.zeros(len(times)),
                cfg.tms_jitter_max_s,
            )
            lost = faults.dropped(absolute, self.period_s)
            for k in range(len(times)):
                sequence = self._sequence
                self._sequence += 1
                if lost[k]:
                    self.samples_lost += 1
                    continue
                arrival = max(times[k] + cfg.tms_latency_s + jitter[k], self._last_arrival_s)
                self._last_arrival_s = arrival
                self._in_flight.append((arrival, sequence, float(absolute[k]), float(values[k])))
        return self._deliver(end_s)

    def _deliver(self, end_s: float) -> list[TemperatureBlock]:
        """Blocks of consecutive samples that have arrived by ``end_s``."""
        blocks: list[TemperatureBlock] = []
        run: list[tuple[int, float, float]] = []
        while self._in_flight and self._in_flight[0][0] <= end_s + 1e-12:
            _, sequence, stamp, value = self._in_flight.popleft()
            if run and sequence != run[-1][0] + 1:
                blocks.append(self._block(run))
                run = []
            run.append((sequence, stamp, value))
        if run:
            blocks.append(self._block(run))
        return blocks

    def _block(self, run: list[tuple[int, float, float]]) -> TemperatureBlock:
        return TemperatureBlock(
            first_sequence=run[0][0],
            stamp_s=run[0][1],
            sample_period_s=self.period_s,
            temperature_c=np.array([value for _, _, value in run]),
        )
