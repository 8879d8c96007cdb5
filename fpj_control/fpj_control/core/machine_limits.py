"""A controller's limits against the machine profile (docs/control.md, "Machine profile").

A controller plans within its own limits (the temperature MPC's speed band and acceleration
limit, the force MPC's depth range and rate) and cuts its first move to them; these checks
refuse a config whose limits reach beyond the machine's (:mod:`fpj_common.machine_profile`),
so no command it emits leaves the machine profile, whatever its parameters or its profile.
"""

from __future__ import annotations

from fpj_common.machine_profile import MachineProfile
from fpj_control.core.force_controller import ForceControllerConfig
from fpj_control.core.temperature_controller import TemperatureControllerConfig
from fpj_control.errors import ControllerConfigError


def _beyond(
    field: str, value: float, unit: str, machine: MachineProfile, limit: str, profile: str
) -> ControllerConfigError:
    what = " (fixed by controller_profile paper)" if profile == "paper" else ""
    return ControllerConfigError(
        f"{field} {value:g} {unit}{what} beyond machine profile {machine.name}: "
        f"{limit} {getattr(machine, limit):g} {unit}"
    )


def check_temperature_limits(config: TemperatureControllerConfig, machine: MachineProfile) -> None:
    """The speed band and the acceleration limit lie within the machine's spindle limits.

    Raises:
        ControllerConfigError: one of them does not (one line naming both values).
    """
    profile = config.profile
    if config.speed_min_rpm < 0.0:
        msg = f"speed_min_rpm {config.speed_min_rpm:g} 1/min below 0 (machine {machine.name})"
        raise ControllerConfigError(msg)
    for field in ("speed_min_rpm", "speed_max_rpm"):
        if getattr(config, field) > machine.spindle_speed_max_rpm:
            limit = "spindle_speed_max_rpm"
            raise _beyond(field, getattr(config, field), "1/min", machine, limit, profile)
    if config.acceleration_limit_rpm_s > machine.spindle_acceleration_max_rpm_s:
        raise _beyond(
            "acceleration_limit_rpm_s",
            config.acceleration_limit_rpm_s,
            "1/min/s",
            machine,
            "spindle_acceleration_max_rpm_s",
            profile,
        )


def check_force_limits(config: ForceControllerConfig, machine: MachineProfile) -> None:
    """The depth range and rate lie within the machine's plunge axis.

    Raises:
        ControllerConfigError: they do not (one line naming both values).
    """
    profile = config.profile
    if config.depth_min_mm < machine.depth_min_mm:
        raise _beyond("depth_min_mm", config.depth_min_mm, "mm", machine, "depth_min_mm", profile)
    if config.depth_max_mm > machine.depth_max_mm:
        raise _beyond("depth_max_mm", config.depth_max_mm, "mm", machine, "depth_max_mm", profile)
    if config.depth_rate_max_mm_s > machine.plunge_command_rate_max_mm_s:
        raise _beyond(
            "depth_rate_max_mm_s",
            config.depth_rate_max_mm_s,
            "mm/s",
            machine,
            "plunge_command_rate_max_mm_s",
            profile,
        )
