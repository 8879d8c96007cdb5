"""The simulated FPJ machine as one facade: ``MachineSim(config)``.

One :meth:`MachineSim.advance` integrates one tick (0.05 s) at the sample rate (1 kHz) and
returns what the machine publishes for it: the dynamometer block, the TMS samples that
arrived, the axis state and the weld status when due. Commands given between two ticks act
from the start of the next one. Weld cycle: docs/design.md, "Weld cycle".
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from fpj_common.jobs import (
    RequiredToolTemperature,
    WeldJobSpec,
    resolve_job,
    scheduled_speed_rpm,
    validate_job,
)
from fpj_common.phases import RUNNING, WeldPhase
from fpj_sim.core.actuators import PlungeAxis, Spindle
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.faults import FaultInjector
from fpj_sim.core.materials import MaterialPreset, get_preset
from fpj_sim.core.mechanics import ForcePlant, friction_torque_nm, softening_factor
from fpj_sim.core.plant import SeamDisturbance, ThermalNetwork, friction_velocity_factor
from fpj_sim.core.plant_table import plant_params
from fpj_sim.core.sensors import TemperatureBlock, Thermocouple, TmsLink
from fpj_sim.core.signals import FloatArray
from fpj_sim.core.thermal import ThermalPlant, spindle_power_w
from fpj_sim.errors import SimError

_EPS_S = 1e-9
#: a gated feed start waits no longer than this without a valid TMS sample, s (docs/sim.md)
FEED_START_TMS_SILENT_S = 0.5


#: the weld phases of ``WeldStatus.PHASE_*``, defined once in fpj_common
Phase = WeldPhase


class SpindleMode(IntEnum):
    """Spindle command modes (``SpindleCommand.MODE_*``)."""

    SPEED = 0
    ACCELERATION = 1


class CommandOutcome(IntEnum):
    """What the machine did with a command."""

    APPLIED = 0
    CLAMPED = 1
    NON_FINITE = 2
    INACTIVE = 3
    INVALID = 4


@dataclass(frozen=True)
class Counters:
    """Command and watchdog counters (per weld in the status, totals in diagnostics)."""

    spindle_commands_clamped: int = 0
    plunge_commands_clamped: int = 0
    commands_non_finite: int = 0
    watchdog_holds: int = 0
    watchdog_aborts: int = 0
    commands_ignored_inactive: int = 0
    commands_invalid: int = 0
    setpoints_clamped: int = 0

    def bump(self, name: str) -> Counters:
        """A copy with ``name`` increased by one."""
        return replace(self, **{name: getattr(self, name) + 1})


@dataclass(frozen=True)
class ForceTorqueBlock:
    """Dynamometer samples of one tick (``ForceTorque.msg``)."""

    first_sequence: int
    stamp_s: float
    sample_period_s: float
    axial_force_n: FloatArray
    torque_nm: FloatArray


@dataclass(frozen=True)
class AxisSnapshot:
    """Axis state at the end of a tick (``AxisState.msg``)."""

    stamp_s: float
    weld_id: str
    phase: Phase
    spindle_speed_rpm: float
    spindle_acceleration_rpm_s: float
    plunge_depth_mm: float
    plunge_rate_mm_s: float
    feed_rate_mm_min: float
    seam_position_mm: float
    seam_length_mm: float


@dataclass(frozen=True)
class StatusSnapshot:
    """Weld status (``WeldStatus.msg``)."""

    stamp_s: float
    weld_id: str
    phase: Phase
    contact: bool
    force_control_active: bool
    temperature_control_active: bool
    phase_elapsed_s: float
    message: str
    job: WeldJobSpec | None
    counters: Counters


@dataclass(frozen=True)
class TickOutput:
    """Everything one tick produced.

    Attributes:
        time_s: sim time at the end of the tick (the new clock).
        force_torque: the dynamometer block (samples at the tick's start .. end - 1 ms).
        temperature_blocks: TMS samples that arrived in the tick (0, 1 or more blocks).
        axis: axis state at ``time_s``.
        statuses: weld status snapshots due in this tick (phase changes, 10 Hz).
        events: what happened (human readable).
        tool_temperature_c: true T_F at ``time_s`` (for tests and plots, not a sensor).
        warnings: the events an operator should see (an abort, a watchdog hold, a clamped
            set-point, a gated feed start that did not reach its threshold), also in
            ``events``.
    """

    time_s: float
    force_torque: ForceTorqueBlock
    temperature_blocks: tuple[TemperatureBlock, ...]
    axis: AxisSnapshot
    statuses: tuple[StatusSnapshot, ...]
    events: tuple[str, ...]
    tool_temperature_c: float
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class StartResult:
    """Answer to a start request (``StartWeld.srv``)."""

    accepted: bool
    reason: str = ""
    weld_id: str = ""


@dataclass
class _Weld:
    """Mutable state of the weld in progress (or the last one)."""

    job: WeldJobSpec
    weld_id: str
    preset: MaterialPreset
    start_s: float
    stage: str = "spinup"
    phase_start_s: float = 0.0
    seam_position_mm: float = 0.0
    force_control_active: bool = False
    temperature_control_active: bool = False
    last_plunge_command_s: float = 0.0
    last_spindle_command_s: float = 0.0
    force_holding: bool = False
    speed_holding: bool = False
    near_setpoint_since_s: float | None = None
    heat_since_s: float = math.nan
    scheduled_rpm: float = math.nan
    counters: Counters = field(default_factory=Counters)
    last_setpoint_reason: str = ""
    max_thermocouple_c: float = -math.inf


class MachineSim:
    """The simulated machine: plant, sensors, weld cycle, command handling."""

    def __init__(
        self,
        config: MachineConfig | None = None,
        *,
        required_tool_temperature: RequiredToolTemperature | None = None,
    ) -> None:
        """Build an idle machine (tool at the approach height, spindle stopped).

        Args:
            config: the machine configuration.
            required_tool_temperature: the process model that tells StartWeld whether a job's
                T_J / melt-depth target is reachable below the material's T_F limit
                (:func:`fpj_common.jobs.validate_job`); ``None``: not checked.
        """
        self.config = config or MachineConfig()
        self.required_tool_temperature = required_tool_temperature
        cfg = self.config
        self._dt = cfg.sample_period_s
        self._n = cfg.samples_per_tick
        self._rel: FloatArray = np.arange(self._n + 1, dtype=np.float64) * self._dt
        self._tick_index = 0
        self._pending_job: WeldJobSpec | None = None
        self._sample_index = 0
        self._welds_started = 0
        self.phase = Phase.IDLE
        self.message = "idle"
        self.totals = Counters()
        self._weld: _Weld | None = None
        self._events: list[str] = []
        self._warnings: list[str] = []
        self._pending_statuses: list[StatusSnapshot] = []
        self._last_status_s = -math.inf
        self._contact = False
        self._force_filtered_n = 0.0
        self._origin_tick = 0
        self._presets: dict[str, MaterialPreset] = {}
        self._build_components()
        self._set_plant(get_preset("pehd_6082"))
        self._seed_noise(cfg.idle_seed, origin_s=0.0)

    def set_config(self, config: MachineConfig) -> None:
        """Use ``config`` from now on (only between welds; time and counters stay).

        Raises:
            SimError: a weld is running.
        """
        if self.running:
            msg = "the machine configuration can only change between welds"
            raise SimError(msg)
        self.config = config
        if config.samples_per_tick != self._n or config.sample_period_s != self._dt:
            msg = "tick and sample rate cannot change while the machine runs"
            raise SimError(msg)
        self._build_components()
        self._set_plant(self._preset)
        self._seed_noise(config.idle_seed, origin_s=self.time_s)

    def set_material_presets(self, presets: Mapping[str, MaterialPreset]) -> None:
        """Weld these presets instead of the built-in ones of their names (plant studies).

        Only between welds; the job validation and defaults keep the built-in presets.

        Raises:
            SimError: a weld is running.
        """
        if self.running:
            msg = "the material presets can only change between welds"
            raise SimError(msg)
        self._presets = dict(presets)

    def _build_components(self) -> None:
        cfg = self.config
        self._spindle = Spindle(
            max_speed_rpm=cfg.limits.spindle_speed_max_rpm,
            max_acceleration_rpm_s=cfg.limits.spindle_acceleration_max_rpm_s,
        )
        self._axis = PlungeAxis(
            depth_mm=cfg.cycle.approach_start_depth_mm, rate_mm_s=cfg.limits.plunge_rate_max_mm_s
        )
        self._force = ForcePlant(cfg.force, sample_period_s=self._dt)
        self._force.reset(depth_mm=cfg.cycle.approach_start_depth_mm)
        self._faults = FaultInjector(cfg.faults)
        self._tms = TmsLink(cfg.sensors)
        #: newest valid TMS sample the machine received, degC, and when (the feed-start gate)
        self._tms_latest_c = -math.inf
        self._tms_latest_s = -math.inf
        self._thermocouple = Thermocouple(
            cfg.sensors.thermocouple_tau_s, sample_period_s=self._dt, initial_c=cfg.ambient_c
        )

    # ----------------------------------------------------------------- properties
    @property
    def samples_lost(self) -> int:
        """TMS samples lost over WLAN in this weld (dropouts)."""
        return self._tms.samples_lost

    @property
    def time_s(self) -> float:
        """Sim time of the present state, s."""
        return self._tick_index * self.config.tick_s

    @property
    def running(self) -> bool:
        """A weld is accepted (waiting for its aligned start) or in plunge, feed or withdraw."""
        return self._pending_job is not None or self.phase in RUNNING

    @property
    def in_motion(self) -> bool:
        """A weld runs, or the machine still has to publish a status, retract or spin down.

        After DONE everything is at rest; after an abort the tool still retracts and the
        spindle stops over the next ticks (lock-step time must run on until then).
        """
        return (
            self.running
            or bool(self._pending_statuses)
            or self._spindle.speed_rpm > 0.0
            or abs(self._axis.depth_mm - self._axis.target_mm) > 1e-9
        )

    @property
    def weld_id(self) -> str:
        """Id of the weld in progress (or the last one), "" before the first."""
        return self._weld.weld_id if self._weld else ""

    @property
    def force_control_active(self) -> bool:
        """The machine follows plunge commands now."""
        return bool(self._weld and self.running and self._weld.force_control_active)

    @property
    def temperature_control_active(self) -> bool:
        """The machine follows spindle commands now."""
        return bool(self._weld and self.running and self._weld.temperature_control_active)

    @property
    def axis_depth_mm(self) -> float:
        """Present plunge depth, mm below the surface."""
        return self._axis.depth_mm

    @property
    def spindle_speed_rpm(self) -> float:
        """Present spindle speed, 1/min."""
        return self._spindle.speed_rpm

    @property
    def tool_temperature_c(self) -> float:
        """True tool temperature T_F (not a sensor reading), degC."""
        return self._thermal.temperature_c

    @property
    def zone_temperature_c(self) -> float:
        """True friction-zone temperature (physical plant; T_F for the ideal plant), degC."""
        thermal = self._thermal
        return thermal.zone_c if isinstance(thermal, ThermalNetwork) else thermal.temperature_c

    @property
    def weld_max_thermocouple_c(self) -> float:
        """Highest 1 kHz thermocouple reading of the weld in progress (or the last), degC.

        The readings the TMS samples (before its noise): the 1 kHz signal of the in-tool
        thermocouple (-inf before the first weld).
        """
        return self._weld.max_thermocouple_c if self._weld else -math.inf

    @property
    def preset(self) -> MaterialPreset:
        """The material preset of the plant."""
        return self._preset

    # ----------------------------------------------------------------- set-up
    def _set_plant(self, preset: MaterialPreset) -> None:
        cfg = self.config
        self._preset = preset
        self._thermal: ThermalPlant | ThermalNetwork
        if cfg.plant_model == "ideal":
            self._plant_params = None
            self._thermal = ThermalPlant(
                preset.thermal,
                sample_period_s=self._dt,
                free_cooling_tau_s=cfg.free_cooling_tau_s,
                ambient_c=cfg.ambient_c,
            )
        else:
            params = cfg.plant_params or plant_params(preset.name)
            self._plant_params = params.scaled_disturbances(cfg.disturbance_scale)
            self._thermal = ThermalNetwork(
                self._plant_params,
                sample_period_s=self._dt,
                free_cooling_tau_s=cfg.free_cooling_tau_s,
                ambient_c=cfg.ambient_c,
            )
        self._disturbance: SeamDisturbance | None = None

    def _seed_noise(self, seed: int, *, origin_s: float) -> None:
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)]
        self._force_rng, self._torque_rng, tc_rng, latency_rng, phase_rng = streams[:5]
        if self._plant_params is not None:
            # the seam's own stream: the same realisation whatever the controllers do
            self._disturbance = SeamDisturbance(self._plant_params, streams[5])
        self._origin_tick = self._tick_index
        self._tms.restart(origin_s, tc_rng, latency_rng)
        self._tms_latest_c, self._tms_latest_s = -math.inf, -math.inf
        self._spindle.angle_rad = float(phase_rng.uniform(0.0, 2.0 * math.pi))

    def _event(self, text: str, *, warning: bool = False) -> None:
        self._events.append(text)
        if warning:
            self._warnings.append(text)
        self.message = text

    def _set_phase(self, phase: Phase, message: str) -> None:
        self.phase = phase
        if self._weld is not None:
            self._weld.phase_start_s = self.time_s
        self._event(message, warning=phase == Phase.ABORTED)
        self._pending_statuses.append(self.status())

    # ----------------------------------------------------------------- requests
    def start(self, job: WeldJobSpec) -> StartResult:
        """Start a weld; rejected (machine unchanged) when ``job`` is invalid or a weld runs."""
        if self.running:
            if self._pending_job is not None:  # accepted, not begun: name it, not the last
                running = f"weld {self._pending_job.weld_id!r} is running (accepted, starting)"
            else:
                running = f"weld {self.weld_id!r} is running ({self.phase.name.lower()})"
            return StartResult(False, running)
        resolved = resolve_job(job)
        reason = validate_job(
            resolved, self.config.limits, required_tool_temperature=self.required_tool_temperature
        )
        if reason:
            return StartResult(False, reason)
        self._welds_started += 1
        weld_id = resolved.weld_id or f"weld-{self._welds_started:04d}"
        self._pending_job = replace(resolved, weld_id=weld_id)
        if self._start_due():
            self._begin_pending()
        return StartResult(True, "", weld_id)

    def _start_due(self) -> bool:
        """Whether this tick's start time is a multiple of the start alignment."""
        align = max(1, round(self.config.cycle.start_alignment_s / self.config.tick_s))
        return self._tick_index % align == 0

    def _begin_pending(self) -> None:
        """Begin the accepted weld now: reset the plant, reseed the noise, PLUNGE."""
        resolved, self._pending_job = self._pending_job, None
        assert resolved is not None
        weld_id = resolved.weld_id
        cfg = self.config
        now = self.time_s
        self._set_plant(self._presets.get(resolved.material) or get_preset(resolved.material))
        self._thermal.reset()
        self._thermocouple.reset(cfg.ambient_c)
        self._force.reset(depth_mm=cfg.cycle.approach_start_depth_mm)
        self._axis.reset(cfg.cycle.approach_start_depth_mm)
        self._spindle.reset()
        self._seed_noise(resolved.seed, origin_s=now)
        self._spindle.go_to(resolved.n_start_rpm)
        self._faults = FaultInjector(cfg.faults)
        self._faults.set_reference(now if cfg.faults.time_base == "weld" else None)
        self._contact = False
        self._force_filtered_n = 0.0
        self._weld = _Weld(
            job=resolved, weld_id=weld_id, preset=self._preset, start_s=now, phase_start_s=now
        )
        self._set_phase(Phase.PLUNGE, f"weld {weld_id} started")

    def abort(self, reason: str) -> StartResult:
        """Abort the running weld: retract the tool, stop the spindle.

        Returns:
            accepted = whether a weld was running; ``reason`` says why not.
        """
        if not self.running:
            return StartResult(False, f"no weld running ({self.phase.name.lower()})", self.weld_id)
        if self._pending_job is not None:
            self._begin_pending()  # accepted but not begun yet: begin, then abort at once
        self._abort(f"aborted: {reason or 'requested'}")
        return StartResult(True, "", self.weld_id)

    def _abort(self, message: str) -> None:
        self._retract()
        self._set_phase(Phase.ABORTED, message)

    def _retract(self) -> None:
        weld = self._weld
        assert weld is not None
        weld.force_control_active = False
        weld.temperature_control_active = False
        cyc = self.config.cycle
        self._axis.move_to(cyc.retract_depth_mm, rate_mm_s=cyc.retract_rate_mm_s)
        self._spindle.go_to(0.0)

    def _count(self, name: str) -> None:
        self.totals = self.totals.bump(name)
        if self._weld is not None:
            self._weld.counters = self._weld.counters.bump(name)

    def command_spindle(
        self, mode: int, *, speed_rpm: float = math.nan, acceleration_rpm_s: float = math.nan
    ) -> CommandOutcome:
        """A ``SpindleCommand``: go to ``speed_rpm`` (SPEED) or accelerate (ACCELERATION).

        Followed only while ``temperature_control_active``; clamped to the spindle's limits.
        """
        if mode not in (SpindleMode.SPEED, SpindleMode.ACCELERATION):
            self._count("commands_invalid")
            return CommandOutcome.INVALID
        value = speed_rpm if mode == SpindleMode.SPEED else acceleration_rpm_s
        if not math.isfinite(value):
            self._count("commands_non_finite")
            return CommandOutcome.NON_FINITE
        weld = self._weld
        if weld is None or not self.temperature_control_active:
            self._count("commands_ignored_inactive")
            return CommandOutcome.INACTIVE
        weld.last_spindle_command_s = self.time_s
        weld.speed_holding = False
        limits = self.config.limits
        if mode == SpindleMode.SPEED:
            applied = min(max(value, 0.0), limits.spindle_speed_max_rpm)
            self._spindle.go_to(applied)
        else:
            top = limits.spindle_acceleration_max_rpm_s
            applied = min(max(value, -top), top)
            self._spindle.accelerate(applied)
        if applied != value:
            self._count("spindle_commands_clamped")
            return CommandOutcome.CLAMPED
        return CommandOutcome.APPLIED

    def command_plunge(self, depth_mm: float) -> CommandOutcome:
        """A ``PlungeCommand``: move to ``depth_mm`` (clamped to the depth range and rate).

        Followed only while ``force_control_active``. A target farther than the rate limit
        allows in one tick counts as clamped (the axis moves at the limit).
        """
        if not math.isfinite(depth_mm):
            self._count("commands_non_finite")
            return CommandOutcome.NON_FINITE
        weld = self._weld
        if weld is None or not self.force_control_active:
            self._count("commands_ignored_inactive")
            return CommandOutcome.INACTIVE
        weld.last_plunge_command_s = self.time_s
        weld.force_holding = False
        limits = self.config.limits
        target = min(max(depth_mm, limits.depth_min_mm), limits.depth_max_mm)
        step_limit = limits.plunge_rate_max_mm_s * self.config.tick_s
        too_fast = abs(target - self._axis.depth_mm) > step_limit + 1e-9
        self._axis.move_to(target, rate_mm_s=limits.plunge_rate_max_mm_s)
        if target != depth_mm or too_fast:
            self._count("plunge_commands_clamped")
            return CommandOutcome.CLAMPED
        return CommandOutcome.APPLIED

    def observe_temperature_setpoint(
        self, value_c: float, *, source: str = "", clamp_reason: str = ""
    ) -> str:
        """A T_F set-point seen on the set-point topic: check it against the weld's material.

        The machine does not act on set-points (the controllers clamp them); it reports every
        one beyond the material's range, and every one its source clamped (``clamp_reason``,
        e.g. an unreachable feed-forward target), in ``setpoints_clamped`` and, when the reason
        changes, as the status message.

        Returns:
            Why the set-point was (or must be) clamped, "" when it is within the range or no
            weld runs.
        """
        weld = self._weld
        if weld is None or not self.running:
            return ""
        _, reason = weld.preset.combination.clamp_temperature_setpoint(value_c)
        reason = reason or clamp_reason
        if not reason:
            return ""
        self._count("setpoints_clamped")
        text = f"set-point from {source or 'unknown'}: {reason}"
        if text != weld.last_setpoint_reason:
            weld.last_setpoint_reason = text
            self._event(text, warning=True)
        return reason

    # ----------------------------------------------------------------- status
    def status(self) -> StatusSnapshot:
        """The weld status now."""
        weld = self._weld
        return StatusSnapshot(
            stamp_s=self.time_s,
            weld_id=self.weld_id,
            phase=self.phase,
            contact=self._contact,
            force_control_active=self.force_control_active,
            temperature_control_active=self.temperature_control_active,
            phase_elapsed_s=self.time_s - weld.phase_start_s if weld else 0.0,
            message=self.message,
            job=weld.job if weld else None,
            counters=weld.counters if weld else Counters(),
        )

    def _axis_snapshot(self, feed_rate_mm_min: float) -> AxisSnapshot:
        weld = self._weld
        return AxisSnapshot(
            stamp_s=self.time_s,
            weld_id=self.weld_id if self.running else "",
            phase=self.phase,
            spindle_speed_rpm=self._spindle.speed_rpm,
            spindle_acceleration_rpm_s=self._spindle.acceleration_rpm_s,
            plunge_depth_mm=self._axis.depth_mm,
            plunge_rate_mm_s=self._axis.rate_mm_s,
            feed_rate_mm_min=feed_rate_mm_min,
            seam_position_mm=weld.seam_position_mm if weld else 0.0,
            seam_length_mm=weld.job.seam_length_mm if weld else 0.0,
        )

    # ----------------------------------------------------------------- tick
    def advance(self) -> TickOutput:
        """Integrate one tick and return what the machine publishes for it."""
        if self._pending_job is not None and self._start_due():
            self._begin_pending()
        t0 = self.time_s
        self._watchdog(t0)
        self._machine_motions()
        feed_rate = self._feed_rate()
        times = t0 + self._rel
        sample_times = times[:-1]

        speeds, angles = self._spindle.step_block(self._rel)
        depths = self._axis.step_block(self._rel)
        preset = self._preset
        softening = float(
            softening_factor(self.zone_temperature_c, preset.aluminium, preset.mechanics)
        )
        mech = preset.mechanics
        friction = np.full(self._n, mech.friction_coefficient_cold * softening)
        contact_factor = 1.0
        advection_factor = 1.0
        surface_mm = 0.0
        if self._plant_params is not None and self._disturbance is not None:
            x = self._weld.seam_position_mm if self._weld is not None else 0.0
            friction = (
                friction
                * friction_velocity_factor(self._plant_params, speeds[:-1])
                * self._disturbance.friction_factor(x, self.zone_temperature_c)
            )
            contact_factor = self._disturbance.contact_factor(x)
            advection_factor = self._disturbance.advection_factor(x)
            surface_mm = self._disturbance.height_mm(x)
        force_true = self._force.step_block(
            depths[:-1] + surface_mm, mech.stiffness_cold_n_per_mm * softening, angles[:-1]
        )
        torque_true = friction_torque_nm(force_true, friction) * self._faults.torque_factor(
            sample_times, self._dt
        )
        power = spindle_power_w(torque_true, speeds[:-1])
        contact = force_true > 0.0
        if isinstance(self._thermal, ThermalNetwork):
            # core/plant.py types the mask as a float array (it takes it as bool)
            temps = self._thermal.step_block(
                power,
                feed_rate,
                contact.astype(np.float64),
                contact_factor=contact_factor,
                advection_factor=advection_factor,
            )
        else:
            temps = self._thermal.step_block(power, feed_rate, contact)
        readings = self._thermocouple.step_block(temps)
        if self._weld is not None and self.phase in RUNNING:
            self._weld.max_thermocouple_c = max(
                self._weld.max_thermocouple_c, float(np.max(readings))
            )
        temperature_blocks = tuple(
            self._tms.step_block(
                (self._tick_index - self._origin_tick) * self.config.tick_s,
                self._rel,
                readings,
                self._faults,
            )
        )
        for tms_block in temperature_blocks:
            valid = tms_block.temperature_c[np.isfinite(tms_block.temperature_c)]
            if len(valid):
                self._tms_latest_c, self._tms_latest_s = float(valid[-1]), t0 + self.config.tick_s
        force_meas, torque_meas = self._dynamometer(sample_times, force_true, torque_true)
        block = ForceTorqueBlock(
            first_sequence=self._sample_index,
            stamp_s=t0,
            sample_period_s=self._dt,
            axial_force_n=force_meas,
            torque_nm=torque_meas,
        )
        self._sample_index += self._n
        if self._weld is not None and self.phase == Phase.FEED:
            self._weld.seam_position_mm = min(
                self._weld.seam_position_mm + feed_rate / 60.0 * self.config.tick_s,
                self._weld.job.seam_length_mm,
            )
        self._tick_index += 1
        self._update_contact(force_meas)
        self._cycle_logic()
        statuses = self._due_statuses()
        events, warnings = tuple(self._events), tuple(self._warnings)
        self._events.clear()
        self._warnings.clear()
        return TickOutput(
            time_s=self.time_s,
            force_torque=block,
            temperature_blocks=temperature_blocks,
            axis=self._axis_snapshot(self._feed_rate()),
            statuses=statuses,
            events=events,
            tool_temperature_c=self._thermal.temperature_c,
            warnings=warnings,
        )

    def _dynamometer(
        self, sample_times: FloatArray, force_true: FloatArray, torque_true: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        sensors = self.config.sensors
        force = force_true + self._force_rng.normal(
            0.0, sensors.force_noise_n * sensors.noise_scale, self._n
        )
        torque = torque_true + self._torque_rng.normal(
            0.0, sensors.torque_noise_nm * sensors.noise_scale, self._n
        )
        force = self._faults.apply("force", sample_times, force, self._dt)
        torque = self._faults.apply("torque", sample_times, torque, self._dt)
        return force, torque

    def _feed_rate(self) -> float:
        weld = self._weld
        if weld is None or self.phase != Phase.FEED:
            return 0.0
        return weld.job.feed_rate_mm_min

    def _machine_motions(self) -> None:
        """The machine's own moves at the start of a tick: approach, open-loop speed."""
        weld = self._weld
        if weld is None or not self.running:
            return
        if self.phase == Phase.PLUNGE and weld.stage == "spinup":
            if self._spindle.speed_rpm >= weld.job.n_start_rpm - 1e-9:
                weld.stage = "approach"
                self._axis.move_to(
                    self.config.limits.depth_max_mm, rate_mm_s=self.config.cycle.approach_rate_mm_s
                )
                self._event("spindle at n_start, approaching")
        elif self.phase == Phase.FEED and not weld.job.temperature_control:
            rpm = scheduled_speed_rpm(weld.job, weld.seam_position_mm)
            if rpm != weld.scheduled_rpm:
                weld.scheduled_rpm = rpm
                self._spindle.go_to(
                    rpm, acceleration_rpm_s=self.config.cycle.schedule_acceleration_rpm_s
                )
                self._event(f"speed schedule: {rpm:g} 1/min at x = {weld.seam_position_mm:.1f} mm")

    def _watchdog(self, now: float) -> None:
        """Hold (then abort) when an expected controller has gone silent (sim time)."""
        weld = self._weld
        if weld is None or not self.running:
            return
        cyc = self.config.cycle
        checks = (
            (
                "force",
                weld.force_control_active,
                weld.last_plunge_command_s,
                cyc.force_hold_s,
                cyc.force_abort_s,
            ),
            (
                "temperature",
                weld.temperature_control_active,
                weld.last_spindle_command_s,
                cyc.temperature_hold_s,
                cyc.temperature_abort_s,
            ),
        )
        for name, active, last_s, hold_s, abort_s in checks:
            if not active or not self.running:
                continue
            silent = now - last_s
            if silent > abort_s + _EPS_S:
                self._count("watchdog_aborts")
                self._abort(f"aborted: {name} controller silent for {silent:.2f} s")
            elif silent > hold_s + _EPS_S:
                holding = weld.force_holding if name == "force" else weld.speed_holding
                if not holding:
                    self._count("watchdog_holds")
                    if name == "force":
                        weld.force_holding = True
                        self._axis.hold()
                    else:
                        weld.speed_holding = True
                        self._spindle.hold()
                    self._event(f"watchdog: {name} controller silent, holding", warning=True)

    def _update_contact(self, force_meas: FloatArray) -> None:
        finite = force_meas[np.isfinite(force_meas)]
        if len(finite) == 0:
            return
        mean = float(finite.mean())
        self._contact = mean > self.config.cycle.contact_force_n
        decay = math.exp(-self.config.tick_s / self.config.cycle.force_filter_tau_s)
        self._force_filtered_n = decay * self._force_filtered_n + (1.0 - decay) * mean

    def _cycle_logic(self) -> None:
        """Phase transitions at the end of a tick."""
        weld = self._weld
        if weld is None:
            return
        now = self.time_s
        cyc = self.config.cycle
        if self.phase == Phase.PLUNGE:
            if weld.stage == "heat":
                self._feed_start_gate(weld, now)
                return
            if now - weld.start_s > cyc.plunge_timeout_s + _EPS_S:
                self._abort(f"aborted: F_set not reached within {cyc.plunge_timeout_s:g} s")
                return
            if weld.stage == "approach" and self._contact:
                weld.stage = "contact"
                self._axis.hold()
                weld.force_control_active = True
                weld.last_plunge_command_s = now
                self._force_filtered_n = max(self._force_filtered_n, cyc.contact_force_n)
                self._event(f"contact at depth {self._axis.depth_mm:.3f} mm")
                self._pending_statuses.append(self.status())
            elif weld.stage == "contact":
                near = abs(self._force_filtered_n - weld.job.force_setpoint_n) <= (
                    cyc.force_tolerance_n
                )
                if not near:
                    weld.near_setpoint_since_s = None
                elif weld.near_setpoint_since_s is None:
                    weld.near_setpoint_since_s = now
                elif now - weld.near_setpoint_since_s >= cyc.dwell_s - _EPS_S:
                    if cyc.feed_start_band_k > 0.0 and weld.job.temperature_control:
                        weld.stage, weld.heat_since_s = "heat", now
                        self._event(
                            "dwell done; the feed waits for T_F >= "
                            f"{weld.job.temperature_setpoint_c - cyc.feed_start_band_k:.1f} degC"
                        )
                        self._feed_start_gate(weld, now)
                    else:
                        self._start_feed(weld, now)
        elif self.phase == Phase.FEED:
            if weld.seam_position_mm >= weld.job.seam_length_mm - 1e-9:
                self._retract()
                self._set_phase(Phase.WITHDRAW, f"seam end at x = {weld.seam_position_mm:g} mm")
        elif self.phase == Phase.WITHDRAW:
            retracted = self._axis.depth_mm <= self.config.cycle.retract_depth_mm + 1e-9
            if retracted and self._spindle.speed_rpm <= 0.0:
                self._set_phase(Phase.DONE, f"weld {weld.weld_id} done")

    def _feed_start_gate(self, weld: _Weld, now: float) -> None:
        """Temperature-gated feed start: the feed starts once the TMS reads T_F near T_set.

        The machine judges what its CNC sees, the newest valid TMS sample. Without one for
        :data:`FEED_START_TMS_SILENT_S` (a drop-out) it does not heat the spot blind: the feed
        starts at once. After ``feed_start_max_wait_s`` the feed starts anyway.
        """
        cyc = self.config.cycle
        threshold_c = weld.job.temperature_setpoint_c - cyc.feed_start_band_k
        if self._tms_latest_c >= threshold_c:
            self._start_feed(weld, now)
        elif now - self._tms_latest_s > FEED_START_TMS_SILENT_S + _EPS_S:
            self._event(
                f"feed started without T_F >= {threshold_c:.1f} degC: no valid TMS sample "
                f"for {FEED_START_TMS_SILENT_S:g} s",
                warning=True,
            )
            self._start_feed(weld, now)
        elif now - weld.heat_since_s >= cyc.feed_start_max_wait_s - _EPS_S:
            self._event(
                f"feed started without T_F >= {threshold_c:.1f} degC "
                f"(T_F {self._tms_latest_c:.1f} degC after {cyc.feed_start_max_wait_s:g} s)",
                warning=True,
            )
            self._start_feed(weld, now)

    def _start_feed(self, weld: _Weld, now: float) -> None:
        weld.temperature_control_active = weld.job.temperature_control
        weld.last_spindle_command_s = now
        self._spindle.hold()
        if self.config.faults.time_base == "feed":
            self._faults.set_reference(now)
        self._set_phase(Phase.FEED, "feed started")

    def _due_statuses(self) -> tuple[StatusSnapshot, ...]:
        now = self.time_s
        periodic = self.running and now - self._last_status_s >= (
            self.config.cycle.status_period_s - _EPS_S
        )
        statuses = tuple(self._pending_statuses)
        self._pending_statuses.clear()
        if periodic and not (statuses and statuses[-1].stamp_s == now):
            statuses = (*statuses, self.status())
        if statuses:
            self._last_status_s = now
        return statuses
