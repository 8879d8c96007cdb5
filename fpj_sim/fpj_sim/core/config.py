"""Configuration of the simulated machine: limits, weld cycle, plant, sensors, faults.

The limits are the machine profile's (:mod:`fpj_common.machine_profile`, one YAML per machine;
the simulated Heller MCH 250 by default): the same file the controllers read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from fpj_common.machine_profile import MachineProfile, default_machine_profile
from fpj_sim.core.faults import FaultConfig
from fpj_sim.core.materials import AMBIENT_C
from fpj_sim.core.mechanics import ForceDynamics
from fpj_sim.core.plant import PlantParams
from fpj_sim.core.sensors import SensorConfig
from fpj_sim.errors import ConfigError


def _require_finite(obj: object) -> None:
    for item in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, item.name)
        if isinstance(value, float) and not math.isfinite(value):
            msg = f"{type(obj).__name__}.{item.name} must be finite, got {value}"
            raise ConfigError(msg)


#: the plants the machine can simulate (docs/sim.md)
PLANT_MODELS = ("physical", "ideal")


@dataclass(frozen=True)
class CycleConfig:
    """The machine's own motions and the weld-cycle thresholds (docs/design.md, "Weld cycle").

    Attributes:
        approach_start_depth_mm: where the approach starts, mm (−1 mm: above the sheet).
        approach_rate_mm_s: lowering rate until contact, mm/s.
        contact_force_n: force above which the tool touches the sheet, N.
        force_filter_tau_s: filter of the force for the dwell criterion (run-out), s.
        force_tolerance_n: |filtered F - F_set| that counts as "near F_set", N.
        dwell_s: time the force must stay near F_set before the feed starts, s.
        feed_start_band_k: temperature-gated feed start: after the dwell, the feed waits
            (the tool turning at n_start on the spot) until the TMS reads T_F at or above
            T_set minus this band, K; 0: no temperature condition (the paper's start).
        feed_start_max_wait_s: the longest that wait, s; then the feed starts anyway (an
            event says so).
        plunge_timeout_s: abort if the feed has not started this long after the start, s.
        retract_depth_mm: where the tool goes on withdraw / abort, mm.
        retract_rate_mm_s: retract rate, mm/s.
        schedule_acceleration_rpm_s: spindle ramp of the machine's own speed changes, 1/min/s
            (the spindle keeps it within the profile's acceleration limit).
        status_period_s: WeldStatus period while a weld runs, s.
        force_hold_s: plunge commands silent this long while expected -> hold depth, s.
        force_abort_s: ... this long -> abort, s.
        temperature_hold_s: spindle commands silent this long while expected -> hold speed, s.
        temperature_abort_s: ... this long -> abort, s.
        start_alignment_s: an accepted weld begins at the next tick whose sim time is a
            multiple of this (every controller step divides it, so each weld meets the
            controllers at the same phase: lock-step runs are identical for a seed), s.
    """

    approach_start_depth_mm: float = -1.0
    start_alignment_s: float = 1.0
    approach_rate_mm_s: float = 0.5
    contact_force_n: float = 100.0
    force_filter_tau_s: float = 0.25
    force_tolerance_n: float = 150.0
    dwell_s: float = 1.0
    feed_start_band_k: float = 0.0
    feed_start_max_wait_s: float = 20.0
    plunge_timeout_s: float = 30.0
    retract_depth_mm: float = -2.0
    retract_rate_mm_s: float = 5.0
    schedule_acceleration_rpm_s: float = 1000.0
    status_period_s: float = 0.1
    force_hold_s: float = 0.1
    force_abort_s: float = 1.0
    temperature_hold_s: float = 0.3
    temperature_abort_s: float = 2.0

    def __post_init__(self) -> None:
        _require_finite(self)
        positive = (
            self.approach_rate_mm_s,
            self.contact_force_n,
            self.force_filter_tau_s,
            self.force_tolerance_n,
            self.plunge_timeout_s,
            self.retract_rate_mm_s,
            self.schedule_acceleration_rpm_s,
            self.status_period_s,
        )
        waits = (self.dwell_s, self.feed_start_band_k, self.feed_start_max_wait_s)
        if not all(v > 0 for v in positive) or min(waits) < 0:
            msg = f"cycle rates, thresholds and periods must be positive, waits >= 0: {self}"
            raise ConfigError(msg)
        if self.approach_start_depth_mm >= 0 or self.retract_depth_mm >= 0:
            msg = "approach start and retract depth must be above the sheet (negative)"
            raise ConfigError(msg)
        if not (0 < self.force_hold_s < self.force_abort_s) or not (
            0 < self.temperature_hold_s < self.temperature_abort_s
        ):
            msg = f"watchdog: need 0 < hold < abort for both controllers: {self}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class MachineConfig:
    """Everything the simulated machine needs.

    Attributes:
        tick_s: machine tick (sensor blocks, clock), s: 0.05 s, so a block holds 50
            dynamometer and 11 TMS samples and the graph exchanges 20 blocks per second
            (docs/design.md, "Rates").
        sample_rate_hz: internal integration and dynamometer rate, Hz.
        ambient_c: room temperature T_inf, degC.
        free_cooling_tau_s: tool cooling time constant out of contact, s.
        idle_seed: seed of the noise before the first weld.
        limits: the machine profile (its limits: what the machine clamps to and checks
            jobs against).
        cycle: weld cycle settings.
        force: depth -> force dynamics and run-out.
        sensors: sensor properties.
        faults: injected faults.
        plant_model: ``physical`` (the thermal network with disturbances, docs/sim.md) or
            ``ideal`` (eq. (7) with Table 2 exactly, no disturbances: unit tests).
        disturbance_scale: factor on every process disturbance of the physical plant
            (0 = none).
        plant_params: the physical plant's parameters (None: the material's row of
            ``core/plant_table.py``); an uncertainty model passes perturbed copies here.
    """

    tick_s: float = 0.05
    sample_rate_hz: float = 1000.0
    ambient_c: float = AMBIENT_C
    free_cooling_tau_s: float = 30.0
    idle_seed: int = 0
    limits: MachineProfile = field(default_factory=default_machine_profile)
    cycle: CycleConfig = field(default_factory=CycleConfig)
    force: ForceDynamics = field(default_factory=ForceDynamics)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    plant_model: str = "physical"
    disturbance_scale: float = 1.0
    plant_params: PlantParams | None = None

    def __post_init__(self) -> None:
        _require_finite(self)
        if self.plant_model not in PLANT_MODELS:
            msg = f"plant_model must be one of {', '.join(PLANT_MODELS)}, got {self.plant_model!r}"
            raise ConfigError(msg)
        if not self.disturbance_scale >= 0:
            msg = f"disturbance_scale must be >= 0, got {self.disturbance_scale}"
            raise ConfigError(msg)
        if not (self.tick_s > 0 and self.sample_rate_hz > 0 and self.free_cooling_tau_s > 0):
            msg = f"tick, sample rate and free cooling tau must be positive: {self}"
            raise ConfigError(msg)
        per_tick = self.tick_s * self.sample_rate_hz
        if abs(per_tick - round(per_tick)) > 1e-9 or round(per_tick) < 1:
            msg = (
                f"tick {self.tick_s} s must hold a whole number of samples "
                f"at {self.sample_rate_hz} Hz"
            )
            raise ConfigError(msg)
        if self.idle_seed < 0:
            msg = "idle_seed must be >= 0"
            raise ConfigError(msg)
        limits, cycle = self.limits, self.cycle
        for name in ("approach_start_depth_mm", "retract_depth_mm"):
            if getattr(cycle, name) < limits.depth_min_mm:
                msg = (
                    f"cycle {name} {getattr(cycle, name):g} mm lies above the axis range of "
                    f"machine profile {limits.name} (depth_min_mm {limits.depth_min_mm:g})"
                )
                raise ConfigError(msg)

    @property
    def samples_per_tick(self) -> int:
        """Dynamometer samples per tick (50 at 1 kHz and 0.05 s)."""
        return round(self.tick_s * self.sample_rate_hz)

    @property
    def sample_period_s(self) -> float:
        """Time between dynamometer samples, s."""
        return 1.0 / self.sample_rate_hz
