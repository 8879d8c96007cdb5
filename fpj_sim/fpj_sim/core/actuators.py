"""Spindle and plunge axis: follow their commands within the machine's limits."""

from __future__ import annotations

import math

import numpy as np

from fpj_sim.core.signals import FloatArray, ramp_towards
from fpj_sim.core.thermal import RPM_TO_RAD_S


class Spindle:
    """Spindle speed n (1/min): goes to a target speed or accelerates at a commanded rate.

    The speed stays within ``[0, max_speed_rpm]`` and changes at most at
    ``max_acceleration_rpm_s``; the spindle angle (for the run-out) is integrated too.
    """

    def __init__(self, *, max_speed_rpm: float, max_acceleration_rpm_s: float) -> None:
        """A stopped spindle."""
        self.max_speed_rpm = max_speed_rpm
        self.max_acceleration_rpm_s = max_acceleration_rpm_s
        self.reset()

    def reset(self, *, angle_rad: float = 0.0) -> None:
        """Stop at once (between welds) and hold."""
        self.speed_rpm = 0.0
        self.acceleration_rpm_s = 0.0
        self.angle_rad = angle_rad
        self._target_rpm: float | None = 0.0
        self._rate_rpm_s = self.max_acceleration_rpm_s
        self._command_acceleration = 0.0

    def go_to(self, speed_rpm: float, *, acceleration_rpm_s: float | None = None) -> None:
        """Ramp to ``speed_rpm`` at ``acceleration_rpm_s`` (machine limit by default)."""
        self._target_rpm = min(max(speed_rpm, 0.0), self.max_speed_rpm)
        rate = self.max_acceleration_rpm_s if acceleration_rpm_s is None else acceleration_rpm_s
        self._rate_rpm_s = min(abs(rate), self.max_acceleration_rpm_s)

    def accelerate(self, acceleration_rpm_s: float) -> None:
        """Accelerate at ``acceleration_rpm_s`` (clipped to the limit) until told otherwise."""
        self._target_rpm = None
        limit = self.max_acceleration_rpm_s
        self._command_acceleration = min(max(acceleration_rpm_s, -limit), limit)

    def hold(self) -> None:
        """Keep the present speed."""
        self.accelerate(0.0)

    @property
    def target_rpm(self) -> float | None:
        """The speed target, ``None`` in acceleration mode."""
        return self._target_rpm

    def step_block(self, times_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Speeds (1/min) and angles (rad) at ``times_s`` (0 .. tick) of one block."""
        n0 = self.speed_rpm
        if self._target_rpm is None:
            speeds = np.clip(n0 + self._command_acceleration * times_s, 0.0, self.max_speed_rpm)
        else:
            speeds = ramp_towards(n0, self._target_rpm, self._rate_rpm_s, times_s)
        mean = 0.5 * (speeds[1:] + speeds[:-1]) * np.diff(times_s)
        angles = np.empty(len(times_s))
        angles[0] = self.angle_rad
        np.cumsum(mean * RPM_TO_RAD_S, out=angles[1:])
        angles[1:] += self.angle_rad
        duration = float(times_s[-1] - times_s[0])
        self.speed_rpm = float(speeds[-1])
        self.acceleration_rpm_s = (self.speed_rpm - n0) / duration if duration > 0 else 0.0
        self.angle_rad = float(math.fmod(angles[-1], 2.0 * math.pi))
        return speeds, angles


class PlungeAxis:
    """The z axis: plunge depth E_t (mm below the surface) moving to a target at a rate."""

    def __init__(self, *, depth_mm: float, rate_mm_s: float) -> None:
        """An axis standing at ``depth_mm``."""
        self.depth_mm = depth_mm
        self.rate_mm_s = 0.0
        self.target_mm = depth_mm
        self._speed_mm_s = rate_mm_s

    def reset(self, depth_mm: float) -> None:
        """Put the axis at ``depth_mm`` and hold it there."""
        self.depth_mm = depth_mm
        self.target_mm = depth_mm
        self.rate_mm_s = 0.0

    def move_to(self, depth_mm: float, *, rate_mm_s: float) -> None:
        """Move to ``depth_mm`` at ``rate_mm_s``."""
        self.target_mm = depth_mm
        self._speed_mm_s = rate_mm_s

    def hold(self) -> None:
        """Stop where the axis is."""
        self.target_mm = self.depth_mm

    def step_block(self, times_s: FloatArray) -> FloatArray:
        """Depths (mm) at ``times_s`` (0 .. tick) of one block."""
        start = self.depth_mm
        depths = ramp_towards(start, self.target_mm, self._speed_mm_s, times_s)
        duration = float(times_s[-1] - times_s[0])
        self.depth_mm = float(depths[-1])
        self.rate_mm_s = (self.depth_mm - start) / duration if duration > 0 else 0.0
        return depths
