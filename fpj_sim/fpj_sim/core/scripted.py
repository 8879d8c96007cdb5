"""A scripted stand-in for the controllers: integral action on depth, fixed spindle speed.

For tests, demos and bags without the MPCs: it plays the roles of the force and temperature
controllers exactly when the machine's status flags ask for them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fpj_sim.core.machine import MachineSim, Phase, SpindleMode, TickOutput


@dataclass
class ScriptedController:
    """Depth += gain * (F_set - F) every tick (rate-limited); speed held at ``speed_rpm``.

    Attributes:
        force_setpoint_n: F_set, N.
        speed_rpm: spindle speed sent while the temperature controller is expected, 1/min.
        gain_mm_per_n: depth change per N of force error and tick, mm/N.
        max_rate_mm_s: largest depth change per tick divided by the tick, mm/s.
        spindle_period_s: spindle commands at least this often (whole ticks), s; well below
            the machine's 0.3 s speed-hold watchdog.
    """

    force_setpoint_n: float
    speed_rpm: float = 300.0
    gain_mm_per_n: float = 1e-5
    max_rate_mm_s: float = 2.0
    spindle_period_s: float = 0.1
    _last_force_n: float = 0.0
    _ticks: int = 0

    def observe(self, out: TickOutput) -> None:
        """Take the mean force of a tick's dynamometer block (non-finite samples dropped)."""
        force = out.force_torque.axial_force_n
        finite = force[np.isfinite(force)]
        if len(finite):
            self._last_force_n = float(finite.mean())

    def command(self, machine: MachineSim) -> None:
        """Send the commands the machine expects before its next tick."""
        tick_s = machine.config.tick_s
        if machine.force_control_active:
            error = self.force_setpoint_n - self._last_force_n
            limit = self.max_rate_mm_s * tick_s
            step = float(np.clip(self.gain_mm_per_n * error, -limit, limit))
            machine.command_plunge(machine.axis_depth_mm + step)
        spindle_every = max(1, int(self.spindle_period_s / tick_s + 1e-9))
        if machine.temperature_control_active and self._ticks % spindle_every == 0:
            machine.command_spindle(SpindleMode.SPEED, speed_rpm=self.speed_rpm)
        self._ticks += 1


def run_until_end(
    machine: MachineSim,
    controller: ScriptedController | None,
    *,
    max_time_s: float = 600.0,
    on_tick: Callable[[TickOutput], None] | None = None,
) -> list[TickOutput]:
    """Advance until the weld is done or aborted (or ``max_time_s`` passed); all outputs."""
    outputs = []
    end_s = machine.time_s + max_time_s
    while machine.time_s < end_s - 1e-9:
        if controller is not None:
            controller.command(machine)
        out = machine.advance()
        if controller is not None:
            controller.observe(out)
        if on_tick is not None:
            on_tick(out)
        outputs.append(out)
        if machine.phase in (Phase.DONE, Phase.ABORTED):
            break
    return outputs


def advance_until(
    machine: MachineSim,
    controller: ScriptedController | None,
    phase: Phase,
    *,
    max_time_s: float = 60.0,
) -> None:
    """Run the loop until ``machine`` reaches ``phase``.

    Raises:
        TimeoutError: ``phase`` not reached within ``max_time_s`` of sim time.
    """
    end_s = machine.time_s + max_time_s
    while machine.phase != phase:
        if machine.time_s >= end_s:
            msg = f"{phase.name} not reached within {max_time_s} s (in {machine.phase.name})"
            raise TimeoutError(msg)
        if controller is not None:
            controller.command(machine)
        out = machine.advance()
        if controller is not None:
            controller.observe(out)
