"""Calibration of the physical plant (docs/sim.md, "Calibration"); ``scripts/calibrate_plant.py``.

Three targets, all measured on the plant the way the paper measured the machine:

1. **System identification.** Table 1 (PS1–PS10) runs on the pure machine core with the
   scripted force controller (F_set = 1750 N) and realistic sensor noise; eq. (7) is fitted
   with the same fit ``fpj-sysid`` uses. The PE-HD / 6082 thermal parameters are chosen so
   that the fit returns Table 2 (:func:`calibrate_thermal`). ``fpj-sysid run`` through the
   ROS graph is the acceptance check.
2. **Reachability.** The steady state of the network with the plant's torque law at F_set:
   the spindle speed that holds T_set on every row of Tables 4–6 must lie in [150, 1200]
   1/min (:func:`required_speed_rpm`).
3. **Disturbances.** The σ of T_F and F_a of Table 4 under closed-loop control; the
   campaign (``fpj-campaign``) measures them.

The other material combinations are derived from the calibrated PE-HD / 6082 row by their
layer properties (:func:`derive_row`), the same scaling as eq. (8)–(9) in ``materials.py``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fpj_common.materials import ProcessDisturbances
from fpj_control.core.sysid import (
    TABLE3_KAPPA_FIT_PERCENT,
    FitResult,
    IdentificationError,
    IdentificationSet,
    evaluate_model,
    fit_temperature_model,
)
from fpj_control.core.temperature_model import TABLE2_PEHD_6082, steady_state_temperature_c
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.machine import MachineSim, Phase, TickOutput
from fpj_sim.core.materials import (
    AMBIENT_C,
    TABLE2,
    TOOL_DIAMETER_MM,
    Layer,
    MaterialPreset,
    get_preset,
    heat_capacity_per_area,
    plastic_conductance_per_area,
)
from fpj_sim.core.mechanics import softening_factor
from fpj_sim.core.plant import (
    DISTURBANCE_FIELDS,
    PlantParams,
    friction_velocity_factor,
    peak_power_speed_rpm,
    steady_state_c,
)
from fpj_sim.core.scripted import ScriptedController, run_until_end

#: Table 2 as (c1, c2, c3, c4, tau)
TABLE2_VALUES = (
    TABLE2.c1_c_per_w,
    TABLE2.c2_c_min_per_mm,
    TABLE2.c3_c_min2_per_mm2,
    TABLE2.c4,
    TABLE2.tau_s,
)
#: the thermal fields :func:`calibrate_thermal` adjusts (the others come from physics)
CALIBRATED_FIELDS = (
    "zone_capacity_j_k",
    "zone_loss_w_k",
    "zone_loss_quadratic_w_k2",
    "zone_surround_w_k",
    "zone_advection_w_k_per_mm_min",
    "surround_capacity_j_k",
    "surround_advection_w_k_per_mm_min",
    "surround_loss_quadratic_w_k2",
)
#: the spindle range of the temperature MPC (section 5), 1/min
SPEED_RANGE_RPM = (150.0, 1200.0)
#: largest 1-sigma relative friction variation the disturbance calibration may set
MAX_FRICTION_VARIATION = 0.25
#: steady speed the calibration asks for at 150 mm/min and 220 degC (headroom above 150), 1/min
REACH_MARGIN_RPM = 165.0
#: relative error band of the Table 2 target when Table 3 is in the objective (the 10 %
#: target with a margin for the machine-vs-surrogate difference)
TABLE2_BAND = 0.08
#: most explicit-Euler substeps per 0.05 s tick the surrogate takes (time constants >= 12 ms)
MAX_SURROGATE_SUBSTEPS = 8


@dataclass(frozen=True)
class ProtocolFit:
    """Eq. (7) identified on the plant, Table 2 on the same sets, the protocol's hottest T_F.

    Attributes:
        fit: eq. (7) fitted to the plant's PS1–PS10 (compare with Table 2).
        max_temperature_c: the hottest T_F of each set, degC.
        reference: Table 2 itself on the same sets, nothing fitted (compare its κ_fit
            with Table 3, which is Table 2 on the paper's measured PS1–PS10).
    """

    fit: FitResult
    max_temperature_c: tuple[float, ...]
    reference: FitResult

    @property
    def values(self) -> tuple[float, float, float, float, float]:
        """(c1, c2, c3, c4, tau) of the fit."""
        p = self.fit.params
        return (p.c1_c_per_w, p.c2_c_min_per_mm, p.c3_c_min2_per_mm2, p.c4, p.tau_s)

    @property
    def relative_errors(self) -> tuple[float, ...]:
        """(fit - Table 2) / |Table 2| per parameter."""
        return tuple((a - b) / abs(b) for a, b in zip(self.values, TABLE2_VALUES, strict=True))


def protocol_set(
    config: MachineConfig, ps: object, *, seed: int
) -> tuple[IdentificationSet, float]:
    """One Table 1 weld on the pure core: the identification window and its max T_F.

    The power is the tick-mean torque times the speed (a tick of 0.05 s holds 0.3–1.2
    revolutions; the fit averages the run-out out like ``fpj-sysid``'s revolution mean).
    """
    from fpj_tools.sysid_main import FORCE_SETPOINT_N, protocol_job

    machine = MachineSim(config)
    job = protocol_job(ps, seed=seed)  # type: ignore[arg-type]
    result = machine.start(job)
    if not result.accepted:
        msg = f"protocol job rejected: {result.reason}"
        raise RuntimeError(msg)
    controller = ScriptedController(force_setpoint_n=FORCE_SETPOINT_N, gain_mm_per_n=2e-5)
    times: list[float] = []
    temps: list[float] = []
    power: list[float] = []
    where: list[float] = []

    def on_tick(out: TickOutput) -> None:
        if machine.phase != Phase.FEED:
            return
        torque = out.force_torque.torque_nm
        p = float(np.mean(torque)) * out.axis.spindle_speed_rpm * 2.0 * math.pi / 60.0
        for block in out.temperature_blocks:
            for j, value in enumerate(block.temperature_c):
                times.append(block.stamp_s + j * block.sample_period_s)
                temps.append(float(value))
                power.append(p)
                where.append(out.axis.seam_position_mm)

    outputs = run_until_end(machine, controller, on_tick=on_tick)
    if outputs[-1].axis.phase != Phase.DONE:
        msg = f"{job.weld_id}: the protocol weld did not end DONE"
        raise RuntimeError(msg)
    x = np.asarray(where)
    keep = (x >= 60.0) & (x <= job.seam_length_mm - 10.0) & np.isfinite(temps)
    t = np.asarray(temps)[keep]
    data = IdentificationSet(
        job.weld_id,
        np.asarray(times)[keep],
        np.asarray(power)[keep],
        t,
        job.feed_rate_mm_min,
    )
    return data, float(t.max())


def identify(config: MachineConfig, *, seed: int = 1) -> ProtocolFit:
    """PS1–PS10 on ``config``'s plant (PS k with ``seed + k - 1``) and the eq. (7) fit."""
    from fpj_tools.sysid_main import TABLE1

    sets, hottest = [], []
    for k, ps in enumerate(TABLE1):
        data, top = protocol_set(config, ps, seed=seed + k)
        sets.append(data)
        hottest.append(top)
    return ProtocolFit(
        fit_temperature_model(sets), tuple(hottest), evaluate_model(sets, TABLE2_PEHD_6082)
    )


def torque_nm(
    preset: MaterialPreset, params: PlantParams, force_n: float, temperature_c: float, speed: float
) -> float:
    """Mean torque of the physical plant at a force, zone temperature and speed, N·m."""
    soft = float(softening_factor(temperature_c, preset.aluminium, preset.mechanics))
    mu = preset.mechanics.friction_coefficient_cold * soft
    mu *= float(friction_velocity_factor(params, speed))
    return (2.0 / 3.0) * mu * force_n * TOOL_DIAMETER_MM / 2.0 * 1e-3


def steady_temperature_c(
    preset: MaterialPreset, params: PlantParams, force_n: float, v: float, speed: float
) -> float:
    """Steady T_F at a constant speed, force and feed rate (torque and T consistent), degC.

    The network's steady state of the power the torque law gives at T, minus T, falls with T
    (softening): bisection on T between ambient and the aluminium's solidus.
    """
    rad_s = speed * 2.0 * math.pi / 60.0

    def excess(temp: float) -> float:
        power = torque_nm(preset, params, force_n, temp, speed) * rad_s
        return steady_state_c(params, power, v, ambient_c=AMBIENT_C)[0] - temp

    low, high = AMBIENT_C, preset.aluminium.solidus_c
    if excess(high) >= 0.0:
        return high
    for _ in range(60):
        mid = 0.5 * (low + high)
        if excess(mid) > 0.0:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def required_speed_rpm(
    preset: MaterialPreset, params: PlantParams, force_n: float, v: float, setpoint_c: float
) -> float:
    """The spindle speed whose steady state is ``setpoint_c``, 1/min.

    Bisection on 10..3000 1/min, or up to the speed of the most friction power when that is
    lower (:func:`fpj_sim.core.plant.peak_power_speed_rpm`): the steady state rises with the
    speed only up to there. The upper end is returned when even it stays below ``setpoint_c``.
    """
    low, high = 10.0, min(3000.0, peak_power_speed_rpm(params))
    if steady_temperature_c(preset, params, force_n, v, low) > setpoint_c:
        return low
    if steady_temperature_c(preset, params, force_n, v, high) < setpoint_c:
        return high
    for _ in range(60):
        mid = 0.5 * (low + high)
        if steady_temperature_c(preset, params, force_n, v, mid) < setpoint_c:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def paper_rows() -> list[tuple[str, str, float, float, float]]:
    """(table, material, F_set, v, T_set) of Tables 4–6."""
    from fpj_studies.campaign import PAPER_ROWS

    return [(r[0], r[1], r[2], r[3], r[4]) for r in PAPER_ROWS]


def reachability(table: dict[str, PlantParams]) -> list[tuple[str, str, float, float, float]]:
    """(table, material, v, T_set, n needed) for every row of Tables 4–6."""
    out = []
    for tab, material, force, v, setpoint in paper_rows():
        n = required_speed_rpm(get_preset(material), table[material], force, v, setpoint)
        out.append((tab, material, v, setpoint, n))
    return out


def table2_steady_offsets(params: PlantParams) -> list[tuple[float, float, float]]:
    """(v, T_set, Table 2's steady T_F minus T_set) at the plant's steady state, Table 4.

    Per PE-HD / 6082 row: the speed and torque at which the plant holds T_set at F_set
    (:func:`required_speed_rpm`, :func:`torque_nm`), and the temperature at which eq. (7)
    with Table 2 would come to rest with them. Positive: Table 2 expects more heat from that
    power than the plant gives, so the paper's MPC, which predicts with Table 2, expects
    its heat-up to end sooner than it does.
    """
    preset = get_preset("pehd_6082")
    out = []
    for tab, _material, force, v, setpoint in paper_rows():
        if tab != "4":
            continue
        n = required_speed_rpm(preset, params, force, v, setpoint)
        torque = torque_nm(preset, params, force, setpoint, n)
        rest = steady_state_temperature_c(
            TABLE2_PEHD_6082, speed_rpm=n, torque_nm=torque, feed_rate_mm_min=v
        )
        out.append((v, setpoint, rest - setpoint))
    return out


def _stack(material: str) -> tuple[Layer, Layer]:
    preset = get_preset(material)
    return preset.aluminium.layer, preset.plastic.layer


def derive_row(reference: PlantParams, reference_material: str, material: str) -> PlantParams:
    """The thermal network of ``material`` scaled from the calibrated reference row.

    Heat capacities with the stack's heated mass per area (``heat_capacity_per_area``);
    the losses through the plastic (G_b, G_in) with its conductance onto the backing plate
    over the plant's time scale (``plastic_conductance_per_area``); the conduction in
    the sheet (H) with ``lambda_Al t_Al``; the advection (k_z, k_in) with the sheet's
    ``rho c t``. The friction law and the reference's disturbance fields are kept (a
    combination's own disturbances come from the material database, ``with_disturbances``).
    """
    (al0, pl0), (al, pl) = _stack(reference_material), _stack(material)
    capacity = heat_capacity_per_area(al, pl) / heat_capacity_per_area(al0, pl0)
    through = plastic_conductance_per_area(pl) / plastic_conductance_per_area(pl0)
    sheet = (al.conductivity_w_m_k * al.thickness_mm) / (al0.conductivity_w_m_k * al0.thickness_mm)

    def rho_c_t(layer: Layer) -> float:
        return layer.density_kg_m3 * layer.specific_heat_j_kg_k * layer.thickness_mm

    advection = rho_c_t(al) / rho_c_t(al0)
    return replace(
        reference,
        zone_capacity_j_k=reference.zone_capacity_j_k * capacity,
        zone_loss_w_k=reference.zone_loss_w_k * through,
        zone_surround_w_k=reference.zone_surround_w_k * sheet,
        zone_advection_w_k_per_mm_min=reference.zone_advection_w_k_per_mm_min * advection,
        surround_capacity_j_k=reference.surround_capacity_j_k * capacity,
        surround_loss_w_k=reference.surround_loss_w_k * through,
        surround_advection_w_k_per_mm_min=reference.surround_advection_w_k_per_mm_min * advection,
    )


@dataclass(frozen=True)
class RecordedSet:
    """The exogenous inputs of one protocol weld, per machine tick (for the surrogate)."""

    name: str
    feed_rate_mm_min: float
    time_s: np.ndarray
    power_w: np.ndarray
    feed_mm_min: np.ndarray
    position_mm: np.ndarray
    contact: np.ndarray
    feeding: np.ndarray


def record_protocol(config: MachineConfig, *, seed: int = 1) -> list[RecordedSet]:
    """Per-tick power, feed, seam position and contact of PS1–PS10 on ``config``'s plant."""
    from fpj_tools.sysid_main import FORCE_SETPOINT_N, TABLE1, protocol_job

    out = []
    for k, ps in enumerate(TABLE1):
        machine = MachineSim(config)
        job = protocol_job(ps, seed=seed + k)
        machine.start(job)
        rows: list[tuple[float, float, float, float, bool, bool]] = []

        def on_tick(o: TickOutput, m: MachineSim = machine, rows: list = rows) -> None:
            p = float(np.mean(o.force_torque.torque_nm)) * o.axis.spindle_speed_rpm
            rows.append(
                (
                    o.time_s,
                    p * 2.0 * math.pi / 60.0,
                    o.axis.feed_rate_mm_min,
                    o.axis.seam_position_mm,
                    float(np.mean(o.force_torque.axial_force_n)) > 0.0,
                    m.phase == Phase.FEED,
                )
            )

        controller = ScriptedController(force_setpoint_n=FORCE_SETPOINT_N, gain_mm_per_n=2e-5)
        run_until_end(machine, controller, on_tick=on_tick)
        r = np.asarray(rows, dtype=float)
        out.append(
            RecordedSet(
                ps.name,
                ps.feed_rate_mm_min,
                r[:, 0],
                r[:, 1],
                r[:, 2],
                r[:, 3],
                r[:, 4] > 0,
                r[:, 5] > 0,
            )
        )
    return out


def surrogate_tip_c(params: PlantParams, data: RecordedSet, *, substeps: int = 2) -> np.ndarray:
    """T_F of the network driven by a recorded power (explicit Euler, ``substeps`` per tick).

    More substeps when a trial's fastest time constant needs them (the step stays at or below
    half of it, so the surrogate never diverges where the optimiser explores); a trial that
    would need more than :data:`MAX_SURROGATE_SUBSTEPS` gives NaN (rejected by the residuals).
    """
    amb = AMBIENT_C
    p = params
    tz = tin = tip = amb
    out = np.empty(len(data.time_s))
    tick = float(np.median(np.diff(data.time_s)))
    hottest_k, fastest_feed = 600.0, float(np.max(data.feed_mm_min, initial=0.0))
    zone_g = (
        p.zone_loss_w_k
        + p.zone_loss_quadratic_w_k2 * hottest_k
        + p.zone_surround_w_k
        + p.zone_advection_w_k_per_mm_min * fastest_feed
    )
    surround_g = (
        p.zone_surround_w_k
        + p.surround_loss_w_k
        + p.surround_loss_quadratic_w_k2 * hottest_k
        + p.surround_advection_w_k_per_mm_min * fastest_feed
    )
    zone_s, surround_s = p.zone_capacity_j_k / zone_g, p.surround_capacity_j_k / surround_g
    fastest_s = min(zone_s, surround_s, p.tip_lag_s)
    needed = math.ceil(tick / (0.5 * fastest_s))
    if needed > MAX_SURROGATE_SUBSTEPS:
        return np.full(len(data.time_s), np.nan)  # far outside the physical range: rejected
    substeps = max(substeps, needed)
    h = tick / substeps
    for i in range(len(data.time_s)):
        power, v, contact = data.power_w[i], data.feed_mm_min[i], data.contact[i]
        for _ in range(substeps):
            if contact:
                dz, din = tz - amb, tin - amb
                gb = p.zone_loss_w_k + p.zone_loss_quadratic_w_k2 * max(dz, 0.0)
                kz = p.zone_surround_w_k + p.zone_advection_w_k_per_mm_min * v
                dtz = (p.heat_into_sheet * power - gb * dz - kz * (tz - tin)) / p.zone_capacity_j_k
                gl = (
                    p.surround_loss_w_k
                    + p.surround_loss_quadratic_w_k2 * max(din, 0.0)
                    + p.surround_advection_w_k_per_mm_min * v
                )
                dtin = (p.zone_surround_w_k * (tz - tin) - gl * din) / p.surround_capacity_j_k
            else:
                dtz = dtin = 0.0
            tz += h * dtz
            tin += h * dtin
            tip += h * (tz - tip) / p.tip_lag_s
        out[i] = tip
    return out


def surrogate_sets(
    params: PlantParams, recorded: Sequence[RecordedSet]
) -> list[IdentificationSet]:
    """The surrogate's T_F of each protocol weld as identification sets.

    The window is the protocol's (60 mm .. end - 10 mm of feed), the power the recorded one,
    no noise.

    Raises:
        IdentificationError: a trial the surrogate rejects (NaN temperatures).
    """
    sets = []
    for data in recorded:
        temps = surrogate_tip_c(params, data)
        keep = data.feeding & (data.position_mm >= 60.0) & (data.position_mm <= 190.0)
        sets.append(
            IdentificationSet(
                data.name,
                data.time_s[keep],
                data.power_w[keep],
                temps[keep],
                data.feed_rate_mm_min,
                AMBIENT_C,
            )
        )
    return sets


def surrogate_fit(params: PlantParams, recorded: Sequence[RecordedSet]) -> FitResult:
    """The eq. (7) fit on the surrogate's T_F (:func:`surrogate_sets`)."""
    return fit_temperature_model(surrogate_sets(params, recorded))


def surrogate_reference_nrmse(params: PlantParams, recorded: Sequence[RecordedSet]) -> np.ndarray:
    """NRMSE of Table 2 itself on the surrogate's T_F per set (Table 3's form, eq. (13)).

    On :func:`surrogate_sets`, as :func:`fpj_control.core.sysid.evaluate_model` (Table 2
    starts from each set's first T_F). NaN for a trial the surrogate rejects.
    """
    try:
        sets = surrogate_sets(params, recorded)
    except IdentificationError:  # a trial the surrogate rejects (see surrogate_tip_c)
        return np.full(len(recorded), math.nan)
    return np.asarray(evaluate_model(sets, TABLE2_PEHD_6082).nrmse)


def _values(fit: FitResult) -> np.ndarray:
    p = fit.params
    return np.array([p.c1_c_per_w, p.c2_c_min_per_mm, p.c3_c_min2_per_mm2, p.c4, p.tau_s])


def calibrate_thermal(
    start: PlantParams,
    *,
    seed: int = 1,
    rounds: int = 2,
    report: Callable[[str], None] | None = print,
    max_evaluations: int = 120,
    table3_weight: float = 0.0,
) -> tuple[PlantParams, ProtocolFit]:
    """Adjust :data:`CALIBRATED_FIELDS` until the protocol fit on the machine returns Table 2.

    Each round records the power, feed and contact of PS1–PS10 on the machine with the
    present parameters, then fits the parameters on a fast surrogate (the network driven by
    the recorded power) by least squares on the relative errors against Table 2, with the
    target shifted by the machine-vs-surrogate difference of the round (space mapping), and
    a penalty that keeps 150 mm/min at 220 degC reachable with headroom. The result of the
    last round is checked on the machine (:func:`identify`).

    ``table3_weight > 0`` adds Table 3 to the objective: per set, the weight times Table 2's
    NRMSE on the surrogate minus the paper's (1 − κ_fit / 100 of Table 3), so that Table 2
    also describes the plant's protocol as well as it described the paper's welds. The
    Table 2 target then becomes a band: the relative errors weigh 1 inside
    :data:`TABLE2_BAND` and 30 more per unit beyond it (the target's 10 % with a margin for
    the machine-vs-surrogate difference).
    """
    from scipy import optimize

    table2 = np.asarray(TABLE2_VALUES)
    table3_nrmse = 1.0 - np.asarray(TABLE3_KAPPA_FIT_PERCENT) / 100.0
    params = start
    preset = get_preset("pehd_6082")
    machine_fit = identify(MachineConfig(plant_params=params), seed=seed)
    for round_index in range(rounds):
        recorded = record_protocol(MachineConfig(plant_params=params), seed=seed)
        shift = _values(machine_fit.fit) - _values(surrogate_fit(params, recorded))
        target = table2 - shift

        def params_of(x: np.ndarray, base: PlantParams = params) -> PlantParams:
            return replace(base, **dict(zip(CALIBRATED_FIELDS, np.exp(x).tolist(), strict=True)))

        def residuals(
            x: np.ndarray, target: np.ndarray = target, recorded: list = recorded
        ) -> np.ndarray:
            trial = params_of(x)
            try:
                errors = (_values(surrogate_fit(trial, recorded)) - target) / np.abs(table2)
            except IdentificationError:  # a trial the surrogate rejects (see surrogate_tip_c)
                errors = np.full(len(table2), 10.0)
            n_low = required_speed_rpm(preset, trial, 2000.0, 150.0, 220.0)
            reach = max(0.0, (REACH_MARGIN_RPM - n_low) / REACH_MARGIN_RPM)
            table3: list[float] = []
            if table3_weight > 0.0:
                excess = surrogate_reference_nrmse(trial, recorded) - table3_nrmse
                table3 = (table3_weight * np.where(np.isfinite(excess), excess, 10.0)).tolist()
            if table3_weight > 0.0:
                beyond = 30.0 * np.maximum(0.0, np.abs(errors) - TABLE2_BAND)
                return np.asarray([*errors, *beyond, *table3, 10.0 * reach])
            return np.asarray([*(3.0 * errors), *table3, 10.0 * reach])

        x0 = np.log([max(getattr(params, name), 1e-6) for name in CALIBRATED_FIELDS])
        result = optimize.least_squares(residuals, x0, diff_step=0.05, max_nfev=max_evaluations)
        params = params_of(result.x)
        machine_fit = identify(MachineConfig(plant_params=params), seed=seed)
        if report is not None:
            errs = " ".join(f"{100 * e:+6.1f}" for e in machine_fit.relative_errors)
            report(f"  round {round_index + 1}: machine fit errors % {errs}")
            kappas = " ".join(f"{k:.1f}" for k in machine_fit.reference.kappa_fit_percent)
            report(f"  round {round_index + 1}: Table 2 on the protocol, kappa_fit % {kappas}")
            report(f"  {params}")
    return params, machine_fit


def format_row(name: str, params: PlantParams) -> str:
    """The ``THERMAL_ROWS`` entry of one material as Python source (no disturbance fields)."""
    lines = [f'    "{name}": PlantParams(']
    for field in params.__dataclass_fields__:
        if field not in DISTURBANCE_FIELDS:
            lines.append(f"        {field}={float(getattr(params, field))!r},")
    lines.append("    ),")
    return "\n".join(lines)


def write_table(path: Path, rows: dict[str, PlantParams], header: str) -> None:
    """Rewrite the ``THERMAL_ROWS`` block of ``core/plant_table.py`` with ``rows``."""
    text = path.read_text(encoding="utf-8")
    start = text.index("THERMAL_ROWS: dict[str, PlantParams] = {")
    end = text.index("\n}\n", start) + 3
    body = "\n".join(format_row(name, p) for name, p in rows.items())
    block = f"THERMAL_ROWS: dict[str, PlantParams] = {{\n{header}{body}\n}}\n"
    path.write_text(text[:start] + block + text[end:], encoding="utf-8")


def write_disturbances(path: Path, table: dict[str, ProcessDisturbances]) -> None:
    """Rewrite the ``PROCESS_DISTURBANCES`` block of ``fpj_common/process_disturbances.py``."""
    text = path.read_text(encoding="utf-8")
    head = "PROCESS_DISTURBANCES: dict[str, dict[str, float]] = {"
    start = text.index(head)
    end = text.index("\n}\n", start) + 3
    lines = [head]
    for name, disturbances in table.items():
        lines.append(f'    "{name}": {{')
        lines += [f'        "{k}": {v!r},' for k, v in disturbances.amplitudes().items()]
        lines.append("    },")
    path.write_text(text[:start] + "\n".join(lines) + "\n}\n" + text[end:], encoding="utf-8")


def summary(fit: ProtocolFit) -> list[str]:
    """Human-readable lines of a protocol fit against Table 2."""
    names = ("c1", "c2", "c3", "c4", "tau")
    lines = [
        "eq. (7) fit on the plant vs Table 2:",
        *(
            f"  {n:4s} {v: .5g}  (Table 2 {t: .5g}, {100 * e:+.1f} %)"
            for n, v, t, e in zip(
                names, fit.values, TABLE2_VALUES, fit.relative_errors, strict=True
            )
        ),
        "  kappa_fit % " + " ".join(f"{k:.1f}" for k in fit.fit.kappa_fit_percent),
        "  max T_F degC " + " ".join(f"{t:.0f}" for t in fit.max_temperature_c),
        "Table 2 itself on the same sets (Table 3's form; the paper's on PS1-PS10 in brackets):",
        "  kappa_fit % "
        + " ".join(
            f"{k:.1f} ({t:.1f})"
            for k, t in zip(fit.reference.kappa_fit_percent, TABLE3_KAPPA_FIT_PERCENT, strict=True)
        ),
    ]
    return lines


def reachability_lines(rows: Sequence[tuple[str, str, float, float, float]]) -> list[str]:
    """Lines of :func:`reachability` with a verdict per row."""
    low, high = SPEED_RANGE_RPM
    out = ["steady-state spindle speed for T_set at F_set (MPC range 150..1200 1/min):"]
    for tab, material, v, setpoint, n in rows:
        ok = "ok" if low <= n <= high else "UNREACHABLE"
        out.append(f"  T{tab} {material:13s} v {v:4.0f}  T_set {setpoint:3.0f}  n {n:6.0f}  {ok}")
    return out


def campaign_sigma_ratios(
    output_dir: Path, *, workers: int = 2, seed: int = 0
) -> tuple[dict[str, float], list[object]]:
    """Run Tables 4–6 with the paper profile; per material the geometric mean of σ_TF ratios.

    The ratio is paper σ_TF / simulated σ_TF per row; its geometric mean over a material's
    rows is the factor its disturbance amplitude needs (σ_TF scales with the amplitude).
    """
    from fpj_studies.campaign import campaign_rows, run_campaign

    results = run_campaign(
        campaign_rows(), output_dir, workers=workers, seed=seed, profiles=("paper",)
    )
    logs: dict[str, list[float]] = {}
    for r in results:
        sim = r.tool_temperature_std_c
        if math.isfinite(sim) and sim > 0:
            logs.setdefault(r.row.material, []).append(
                math.log(r.row.paper_tool_temperature_std_c / sim)
            )
    return {m: math.exp(float(np.mean(v))) for m, v in logs.items()}, list(results)


def runout_factor(results: Sequence[object]) -> float:
    """Geometric mean of paper σ_Fa / simulated σ_Fa over every row of a campaign.

    σ_Fa is the tool's run-out (``k(T)·δ·sin φ``) with little else (docs/sim.md, "Axial
    force"), so it scales with the run-out amplitude δ: this is the factor δ needs. One number
    for the tool, from every row of every table: no row gets its own.
    """
    logs = [
        math.log(r.row.paper_axial_force_std_n / r.axial_force_std_n)  # type: ignore[attr-defined]
        for r in results
        if math.isfinite(r.axial_force_std_n) and r.axial_force_std_n > 0  # type: ignore[attr-defined]
    ]
    if not logs:
        msg = "no row with a finite σ_Fa: the run-out cannot be calibrated"
        raise RuntimeError(msg)
    return math.exp(float(np.mean(logs)))


def _rewrite_one_line(path: Path, pattern: str, replacement: str, what: str) -> None:
    """Replace the one line of ``path`` that matches ``pattern`` (multiline regex)."""
    text, count = re.subn(pattern, replacement, path.read_text(encoding="utf-8"), flags=re.M)
    if count != 1:
        msg = f"{path}: no single {what} line to rewrite"
        raise RuntimeError(msg)
    path.write_text(text, encoding="utf-8")


def write_runout(table_path: Path, yaml_paths: Sequence[Path], runout_mm: float) -> None:
    """Rewrite ``TOOL_RUNOUT_MM`` in ``core/plant_table.py`` and the node YAMLs' run-out."""
    _rewrite_one_line(
        table_path, r"^TOOL_RUNOUT_MM = .*$", f"TOOL_RUNOUT_MM = {runout_mm!r}", "TOOL_RUNOUT_MM"
    )
    for path in yaml_paths:
        _rewrite_one_line(
            path,
            r"^(\s*runout_amplitude_mm: )[0-9.eE+-]+",
            rf"\g<1>{runout_mm:.4f}",
            "runout_amplitude_mm",
        )


def set_friction_correlation(
    table: dict[str, ProcessDisturbances], correlation_mm: float
) -> dict[str, ProcessDisturbances]:
    """The database sets with one friction correlation length for every combination, mm.

    The length the footprint-averaged friction varies over is the tool's and the process's,
    not a material's: one number (docs/sim.md, "How L was chosen").
    """
    return {m: replace(d, friction_correlation_mm=correlation_mm) for m, d in table.items()}


def set_friction_temperature_scale(
    table: dict[str, ProcessDisturbances], scale_k: float
) -> dict[str, ProcessDisturbances]:
    """The database sets with one temperature scale T_e of the friction variation, K.

    One number for every combination, chosen by a scan against Table 4's rise of sigma_TF
    with the set-point (docs/sim.md, "How T_e was chosen"); 0 = no temperature dependence.
    """
    return {m: replace(d, friction_temperature_scale_k=scale_k) for m, d in table.items()}


def scale_friction_variation(
    table: dict[str, ProcessDisturbances], factors: dict[str, float]
) -> dict[str, ProcessDisturbances]:
    """The database sets with each friction variation times its material's factor (<= 25 %).

    A 1-sigma variation of the friction coefficient beyond 25 % along one seam would be a
    different surface, not a tolerance of one material combination: the factor is capped.
    """
    return {
        m: replace(
            d,
            friction_variation=min(
                d.friction_variation * factors.get(m, 1.0), MAX_FRICTION_VARIATION
            ),
        )
        for m, d in table.items()
    }
