"""The machine node's settings, built from its parameter values (pure, testable without ROS)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from fpj_common.errors import MachineProfileError
from fpj_common.machine_profile import DEFAULT_MACHINE, load_machine_profile
from fpj_common.participants import LOCKSTEP_PARTICIPANTS
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.faults import parse_faults
from fpj_sim.core.materials import get_preset
from fpj_sim.errors import ConfigError

CLOCK_MODES = ("realtime", "lockstep")
#: the lock-step participants of the full graph (node names, fpj_common.participants)
DEFAULT_PARTICIPANTS = LOCKSTEP_PARTICIPANTS


@dataclass(frozen=True)
class NodeSettings:
    """What the machine node runs with.

    Attributes:
        machine: the core configuration.
        clock_mode: ``realtime`` (wall timer) or ``lockstep``.
        real_time_factor: sim seconds per wall second in ``realtime``.
        lockstep_participants: nodes the machine waits for in ``lockstep``.
        lockstep_timeout_s: longest wall-time wait per tick before going on, s.
        default_material: preset of jobs that leave ``material`` empty.
        diagnostics_period_s: /diagnostics period in sim time, s.
    """

    machine: MachineConfig
    clock_mode: str = "realtime"
    real_time_factor: float = 1.0
    lockstep_participants: tuple[str, ...] = DEFAULT_PARTICIPANTS
    lockstep_timeout_s: float = 1.0
    default_material: str = "pehd_6082"
    diagnostics_period_s: float = 1.0

    def __post_init__(self) -> None:
        if self.clock_mode not in CLOCK_MODES:
            msg = f"clock_mode {self.clock_mode!r} unknown (use {' or '.join(CLOCK_MODES)})"
            raise ConfigError(msg)
        if not self.real_time_factor > 0 or not self.lockstep_timeout_s > 0:
            msg = "real_time_factor and lockstep_timeout_s must be positive"
            raise ConfigError(msg)
        if not self.diagnostics_period_s > 0:
            msg = "diagnostics_period_s must be positive"
            raise ConfigError(msg)
        if len(set(self.lockstep_participants)) != len(self.lockstep_participants):
            msg = f"lockstep_participants repeats a name: {list(self.lockstep_participants)}"
            raise ConfigError(msg)
        get_preset(self.default_material)


def build_settings(values: Mapping[str, Any]) -> NodeSettings:
    """Settings from the node's parameter values (names as in docs/sim.md).

    Raises:
        ConfigError: a value or a combination is invalid (the reason says which).
        UnknownMaterialError: ``material`` is not a preset.
    """
    try:
        limits = load_machine_profile(str(values.get("machine_profile", DEFAULT_MACHINE)))
    except MachineProfileError as exc:
        raise ConfigError(str(exc)) from None
    base = MachineConfig(limits=limits)
    cycle = replace(
        base.cycle,
        force_hold_s=float(values["watchdog_force_hold_s"]),
        force_abort_s=float(values["watchdog_force_abort_s"]),
        temperature_hold_s=float(values["watchdog_temperature_hold_s"]),
        temperature_abort_s=float(values["watchdog_temperature_abort_s"]),
        dwell_s=float(values["dwell_s"]),
        feed_start_band_k=float(values["feed_start_band_k"]),
        feed_start_max_wait_s=float(values["feed_start_max_wait_s"]),
        status_period_s=float(values["status_period_s"]),
    )
    machine = replace(
        base,
        cycle=cycle,
        force=replace(base.force, runout_amplitude_mm=float(values["runout_amplitude_mm"])),
        sensors=replace(base.sensors, noise_scale=float(values["noise_scale"])),
        faults=parse_faults(str(values["faults"]), time_base=str(values["fault_time_base"])),
        plant_model=str(values.get("plant_model", "physical")),
        disturbance_scale=float(values.get("disturbance_scale", 1.0)),
    )
    participants = tuple(name for name in values["lockstep_participants"] if name)
    return NodeSettings(
        machine=machine,
        clock_mode=str(values["clock_mode"]),
        real_time_factor=float(values["real_time_factor"]),
        lockstep_participants=participants,
        lockstep_timeout_s=float(values["lockstep_timeout_s"]),
        default_material=str(values["material"]),
        diagnostics_period_s=float(values["diagnostics_period_s"]),
    )
