"""Force-model identification and closed-loop welds on the simulated machine core (no ROS).

Step tests: a weld is started with a fixed spindle speed (``temperature_control=False``); the
plunge is brought to F_set by the machine core's scripted integral controller, then, during the
feed, the depth is stepped between ``E_0 - dE``, ``E_0`` and ``E_0 + dE`` with random hold
times while the tool heats up (so the gain K(T) is excited too). The fit
(:func:`fit_force_model`) simulates the model of ``core/force_model.py`` on the commanded depth
and the measured temperature and minimises the error of the revolution-averaged force (the
average over one spindle revolution removes the run-out), weighted per set.

Also here, because they need the machine core: :func:`run_weld` (a full weld with a force
controller callback and optionally the temperature MPC in the loop) and :func:`weld_kpis`
(mean error, sigma_F, IAE, worst overshoot), used by the tests and the benchmark.

Command line: ``fpj-identify-force --material pehd_6082 --out FILE`` (a tool beside the
campaign: it needs the simulator; the controllers only load the model file it writes).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from fpj_common.jobs import WeldJobSpec
from fpj_common.signals import revolution_average as one_revolution_average
from fpj_control.core.filters import SampleBlock
from fpj_control.core.force_controller import ForceController
from fpj_control.core.force_model import (
    ForceModelParams,
    default_force_model_path,
    save_force_model,
    simulate_force_n,
)
from fpj_control.core.temperature_controller import TemperatureController
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.machine import MachineSim, Phase, SpindleMode, TickOutput
from fpj_sim.core.scripted import ScriptedController, advance_until
from fpj_studies.errors import ForceIdentificationError
from fpj_tools.argtypes import seed_int

FloatArray = NDArray[np.float64]

#: the step tests' machine tick, s: finer than the graph's 0.05 s, so the dead time is
#: resolved to 20 ms and 375 and 600 1/min both span whole ticks per revolution
IDENTIFICATION_TICK_S = 0.02


@dataclass(frozen=True, eq=False)
class StepTestData:
    """One step test, per machine tick.

    Attributes:
        name: label.
        step_s: tick, s.
        time_s: tick start times, s.
        depth_command_mm: depth commanded for each tick, mm.
        force_n: mean measured force over each tick, N.
        temperature_c: mean of the TMS samples that arrived in the tick (last value held), degC.
        speed_rpm: spindle speed, 1/min (constant in a step test).
    """

    name: str
    step_s: float
    time_s: FloatArray
    depth_command_mm: FloatArray
    force_n: FloatArray
    temperature_c: FloatArray
    speed_rpm: float

    @property
    def ticks_per_revolution(self) -> int:
        """Ticks of one spindle revolution (rounded)."""
        return max(1, round(60.0 / self.speed_rpm / self.step_s))


def machine_blocks(out: TickOutput) -> tuple[SampleBlock, SampleBlock, list[SampleBlock]]:
    """Force, torque and temperature sample blocks of one machine tick."""
    ft = out.force_torque
    force = SampleBlock.of(ft.stamp_s, ft.sample_period_s, ft.axial_force_n)
    torque = SampleBlock.of(ft.stamp_s, ft.sample_period_s, ft.torque_nm)
    temps = [
        SampleBlock.of(b.stamp_s, b.sample_period_s, b.temperature_c)
        for b in out.temperature_blocks
    ]
    return force, torque, temps


def run_step_test(
    *,
    material: str = "pehd_6082",
    speed_rpm: float = 500.0,
    seed: int = 0,
    step_mm: float = 0.05,
    hold_range_s: tuple[float, float] = (0.3, 1.0),
    seam_length_mm: float = 200.0,
    feed_rate_mm_min: float = 450.0,
    force_setpoint_n: float = 2000.0,
    settle_s: float = 1.0,
    config: MachineConfig | None = None,
) -> StepTestData:
    """Run depth steps during the feed of one weld on the machine core (see module doc).

    The depth is held at the feed-start depth for ``settle_s`` before the first step.
    """
    machine = MachineSim(config or MachineConfig(tick_s=IDENTIFICATION_TICK_S))
    job = WeldJobSpec(
        material=material,
        feed_rate_mm_min=feed_rate_mm_min,
        force_setpoint_n=force_setpoint_n,
        n_start_rpm=speed_rpm,
        seam_length_mm=seam_length_mm,
        seed=seed,
        temperature_control=False,
    )
    started = machine.start(job)
    if not started.accepted:
        msg = f"step test job rejected: {started.reason}"
        raise ForceIdentificationError(msg)
    plunge = ScriptedController(force_setpoint_n=force_setpoint_n, gain_mm_per_n=2e-5)
    advance_until(machine, plunge, Phase.FEED, max_time_s=30.0)
    rng = np.random.default_rng(seed)
    base = machine.axis_depth_mm
    times, depths, forces, temps = [], [], [], []
    level, switch_at = base, machine.time_s + settle_s
    last_temp = math.nan
    while machine.phase == Phase.FEED:
        if machine.time_s >= switch_at - 1e-9:
            level = base + step_mm * float(rng.choice([-1.0, 0.0, 1.0]))
            switch_at = machine.time_s + float(rng.uniform(*hold_range_s))
        times.append(machine.time_s)
        machine.command_plunge(level)
        out = machine.advance()
        arrived = [v for b in out.temperature_blocks for v in b.temperature_c]
        good = [v for v in arrived if math.isfinite(v)]
        last_temp = float(np.mean(good)) if good else last_temp
        depths.append(level)
        forces.append(float(np.mean(out.force_torque.axial_force_n)))
        temps.append(last_temp)
    return StepTestData(
        name=f"{material}@{speed_rpm:g}rpm/seed{seed}",
        step_s=machine.config.tick_s,
        time_s=np.array(times),
        depth_command_mm=np.array(depths),
        force_n=np.array(forces),
        temperature_c=np.array(temps),
        speed_rpm=speed_rpm,
    )


def revolution_average(values: FloatArray, ticks: int) -> FloatArray:
    """Trailing mean over ``ticks`` samples (valid part only: ``len - ticks + 1`` values).

    The revolution average (:func:`fpj_common.signals.revolution_average`) of a per-tick
    signal whose revolution spans ``ticks`` ticks.
    """
    t = np.arange(len(values), dtype=float)  # in ticks: one revolution = ``ticks``
    mean = one_revolution_average(t, values, 60.0 / ticks, trailing=True)
    return mean[ticks - 1 :]


def predicted_tick_force_n(params: ForceModelParams, data: StepTestData) -> FloatArray:
    """The model's mean force over each tick (mean of its start and end value), N."""
    force = simulate_force_n(params, data.depth_command_mm, data.temperature_c, step_s=data.step_s)
    return 0.5 * (force[:-1] + force[1:])


def _compared(
    params: ForceModelParams, data: StepTestData, skip_s: float
) -> tuple[FloatArray, FloatArray]:
    """Revolution-averaged measured and model force after the first ``skip_s``."""
    ticks = data.ticks_per_revolution
    skip = round(skip_s / data.step_s)
    measured = revolution_average(data.force_n, ticks)[skip:]
    model = revolution_average(predicted_tick_force_n(params, data), ticks)[skip:]
    return measured, model


def prediction_fit_percent(
    params: ForceModelParams, data: StepTestData, *, skip_s: float = 0.5
) -> float:
    """``100 (1 - NRMSE)`` of the revolution-averaged force predicted by ``params``, %.

    The first ``skip_s`` are left out (the plant is not quite at rest when the feed starts).
    """
    measured, model = _compared(params, data, skip_s)
    spread = float(np.linalg.norm(measured - measured.mean()))
    if spread == 0.0:
        msg = f"{data.name}: constant force, no excitation"
        raise ForceIdentificationError(msg)
    return 100.0 * (1.0 - float(np.linalg.norm(measured - model)) / spread)


@dataclass(frozen=True)
class ForceFitResult:
    """Identified parameters and the fit per set (``100 (1 - NRMSE)``, %)."""

    params: ForceModelParams
    set_names: tuple[str, ...]
    fit_percent: tuple[float, ...]


def _params_from(z: FloatArray, reference_c: float, material: str) -> ForceModelParams:
    gain, slope, theta, tau1, ratio, tau_z = (float(v) for v in z[:6])
    return ForceModelParams(
        gain_ref_n_per_mm=gain,
        gain_slope_n_per_mm_k=slope,
        gain_curvature_n_per_mm_k2=float(z[6]) if len(z) > 6 else 0.0,
        reference_temperature_c=reference_c,
        gain_min_n_per_mm=0.2 * gain,
        dead_time_s=theta,
        pole1_tau_s=tau1,
        pole2_tau_s=ratio * tau1,
        zero_tau_s=tau_z,
        material=material,
    )


def fit_force_model(
    sets: Sequence[StepTestData],
    *,
    reference_temperature_c: float = 240.0,
    material: str = "",
    skip_s: float = 0.5,
    curved_gain: bool = True,
) -> ForceFitResult:
    """Fit ``K_ref, dK/dT, c, theta, t_1, t_2, t_z`` to step tests (bounded least squares).

    The residual of each set is the revolution-averaged measured minus model force, divided by
    the spread of the measured one (the squared NRMSEs are summed).

    Args:
        sets: the step tests.
        reference_temperature_c: ``T_ref`` of the gain, degC.
        material: written into the parameters.
        skip_s: the first seconds of each set left out.
        curved_gain: fit the gain's curvature ``c`` (``False``: the linear gain, ``c = 0``).
    """
    if not sets:
        msg = "no step tests given"
        raise ForceIdentificationError(msg)
    prepared = []
    for data in sets:
        ok = np.isfinite(data.temperature_c) & np.isfinite(data.force_n)
        if not np.all(ok):
            msg = f"{data.name}: non-finite samples in the step test"
            raise ForceIdentificationError(msg)
        measured = revolution_average(data.force_n, data.ticks_per_revolution)
        spread = float(np.linalg.norm(measured - measured.mean()))
        if spread == 0.0:
            msg = f"{data.name}: constant force, no excitation"
            raise ForceIdentificationError(msg)
        prepared.append((data, spread))

    def residuals(z: FloatArray) -> FloatArray:
        params = _params_from(z, reference_temperature_c, material)
        parts = []
        for data, spread in prepared:
            measured, model = _compared(params, data, skip_s)
            parts.append((model - measured) / spread)
        return np.concatenate(parts)

    z0 = np.array([5000.0, -5.0, 0.08, 0.2, 0.2, 0.05] + ([-0.01] if curved_gain else []))
    lower = [100.0, -100.0, 0.0, 0.005, 0.01, 0.0] + ([-1.0] if curved_gain else [])
    upper = [1e5, 0.0, 0.5, 2.0, 0.99, 1.0] + ([0.0] if curved_gain else [])
    sol = optimize.least_squares(residuals, z0, bounds=(lower, upper), x_scale="jac")
    params = _params_from(sol.x, reference_temperature_c, material)
    fits = tuple(prediction_fit_percent(params, data, skip_s=skip_s) for data in sets)
    return ForceFitResult(params=params, set_names=tuple(d.name for d in sets), fit_percent=fits)


def identify(
    *,
    material: str = "pehd_6082",
    speeds_rpm: Sequence[float] = (375.0, 600.0),
    validation_speed_rpm: float = 500.0,
    seed: int = 1,
    curved_gain: bool = True,
) -> tuple[ForceFitResult, float]:
    """Step tests at ``speeds_rpm`` (fit) and at ``validation_speed_rpm`` (held out).

    ``curved_gain=False`` fits the linear gain (see :func:`fit_force_model`).

    Returns:
        The fit (its parameters carry the metrics in ``fit``) and the held-out fit, %.
    """
    sets = [
        run_step_test(material=material, speed_rpm=n, seed=seed + i)
        for i, n in enumerate(speeds_rpm)
    ]
    held_out = run_step_test(
        material=material, speed_rpm=validation_speed_rpm, seed=seed + len(sets)
    )
    result = fit_force_model(sets, material=material, curved_gain=curved_gain)
    held = prediction_fit_percent(result.params, held_out)
    metrics = {
        f"fit_percent_{n:g}rpm": f for n, f in zip(speeds_rpm, result.fit_percent, strict=True)
    }
    metrics[f"held_out_fit_percent_{validation_speed_rpm:g}rpm"] = held
    params = replace(
        result.params,
        source=(
            f"fpj-identify-force: depth steps +-0.05 mm in the feed on the machine "
            f"core ({material}, n = {', '.join(f'{n:g}' for n in speeds_rpm)} 1/min, seed {seed})"
        ),
        fit=metrics,
    )
    return replace(result, params=params), held


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the step tests, fit, write the YAML model file."""
    parser = argparse.ArgumentParser(
        prog="fpj-identify-force", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--material", default="pehd_6082")
    parser.add_argument("--out", type=Path, default=None, help="YAML file (default: config/)")
    parser.add_argument("--speeds", type=float, nargs="+", default=[375.0, 600.0])
    parser.add_argument("--validation-speed", type=float, default=500.0)
    parser.add_argument("--seed", type=seed_int, default=1, help="0 .. 2^32 - 1")
    parser.add_argument(
        "--linear-gain", action="store_true", help="fit K(T) without its curvature (c = 0)"
    )
    args = parser.parse_args(argv)
    result, held = identify(
        material=args.material,
        speeds_rpm=args.speeds,
        validation_speed_rpm=args.validation_speed,
        seed=args.seed,
        curved_gain=not args.linear_gain,
    )
    out = args.out or default_force_model_path(args.material)
    save_force_model(out, result.params)
    p = result.params
    print(
        f"K_ref = {p.gain_ref_n_per_mm:.1f} N/mm at {p.reference_temperature_c:g} degC, "
        f"dK/dT = {p.gain_slope_n_per_mm_k:.3f} N/(mm K), "
        f"c = {p.gain_curvature_n_per_mm_k2:.5f} N/(mm K^2), theta = {p.dead_time_s:.4f} s, "
        f"t1 = {p.pole1_tau_s:.4f} s, t2 = {p.pole2_tau_s:.4f} s, tz = {p.zero_tau_s:.4f} s"
    )
    for name, fit in zip(result.set_names, result.fit_percent, strict=True):
        print(f"fit {name}: {fit:.1f} %")
    print(f"held-out fit: {held:.1f} %")
    print(f"written: {out}")
    return 0


# ------------------------------------------------------------------ closed-loop welds

#: a force control law: tick output (after the tick), machine -> depth command or None
ForceLaw = Callable[[TickOutput, MachineSim], float | None]


@dataclass(frozen=True, eq=False)
class WeldTrace:
    """Per-tick record of a closed-loop weld.

    Attributes:
        time_s: tick end times, s.
        phase: phase at the tick end.
        force_active: force control active at the tick end.
        seam_position_mm: x at the tick end, mm.
        depth_mm: axis depth at the tick end, mm.
        command_mm: depth command sent after the tick (NaN: none).
        force_samples_n: the 1 kHz force samples of each tick (ticks x samples).
        temperature_c: true tool temperature at the tick end, degC.
        speed_rpm: spindle speed at the tick end, 1/min.
        force_setpoint_n: F_set of the job, N.
        ticks_per_revolution: ticks of one revolution at n_start (for revolution means).
        final_phase: the phase the weld ended in.
    """

    time_s: FloatArray
    phase: NDArray[np.int64]
    force_active: NDArray[np.bool_]
    seam_position_mm: FloatArray
    depth_mm: FloatArray
    command_mm: FloatArray
    force_samples_n: FloatArray
    temperature_c: FloatArray
    speed_rpm: FloatArray
    force_setpoint_n: float
    seam_length_mm: float
    final_phase: Phase


def steps_per_tick(step_s: float, tick_s: float) -> int:
    """Machine ticks per controller step (a controller steps on whole ticks)."""
    return max(1, round(step_s / tick_s))


def mpc_force_law(
    controller: ForceController, *, setpoint_n: float | Callable[[float], float] | None = None
) -> ForceLaw:
    """Wrap a :class:`ForceController` as a :data:`ForceLaw`.

    Called every machine tick, it steps every ``config.step_s`` (whole ticks, the first step
    on the first tick of force control) with all samples since the last step, as the node's
    sim-time timer does; between steps it sends nothing, so the machine keeps the last
    command. While force control is off it observes and resets (so the next activation
    starts bumplessly).

    Args:
        controller: the force MPC.
        setpoint_n: F_set, N: a constant, a function of the sim time, or ``None`` for the
            job's.
    """
    pending: dict[str, list[SampleBlock]] = {"force": [], "temperature": []}
    ticks_active = 0

    def law(out: TickOutput, machine: MachineSim) -> float | None:
        nonlocal ticks_active
        force, _, temps = machine_blocks(out)
        if not machine.force_control_active:
            controller.observe(
                force=force,
                temperature=temps,
                t_s=out.time_s,
                speed_rpm=out.axis.spindle_speed_rpm,
            )
            controller.reset()
            ticks_active = 0
            pending["force"].clear()
            pending["temperature"].clear()
            return None
        pending["force"].append(force)
        pending["temperature"].extend(temps)
        every = steps_per_tick(controller.config.step_s, machine.config.tick_s)
        ticks_active += 1
        if (ticks_active - 1) % every:
            return None
        if setpoint_n is None:
            target = machine.status().job.force_setpoint_n
        elif callable(setpoint_n):
            target = setpoint_n(out.time_s)
        else:
            target = setpoint_n
        res = controller.make_step(
            out.time_s,
            force=list(pending["force"]),
            temperature=list(pending["temperature"]),
            speed_rpm=out.axis.spindle_speed_rpm,
            depth_mm=out.axis.plunge_depth_mm,
            setpoint_n=target,
        )
        pending["force"].clear()
        pending["temperature"].clear()
        return res.depth_mm if math.isfinite(res.depth_mm) else None

    return law


def run_weld(
    job: WeldJobSpec,
    force_law: ForceLaw,
    *,
    temperature_controller: TemperatureController | None = None,
    config: MachineConfig | None = None,
    max_time_s: float = 120.0,
) -> WeldTrace:
    """A full weld on the machine core with ``force_law`` and, if given, the temperature MPC.

    ``force_law`` is called every tick (it decides when it steps, see :func:`mpc_force_law`),
    the temperature MPC every ``step_s`` while the machine expects it. Commands computed
    after a tick act on the next one, as in lock-step mode.
    """
    machine = MachineSim(config)
    started = machine.start(job)
    if not started.accepted:
        msg = f"job rejected: {started.reason}"
        raise ForceIdentificationError(msg)
    tick = machine.config.tick_s
    temp_every = (
        steps_per_tick(temperature_controller.config.step_s, tick) if temperature_controller else 0
    )
    rows: dict[str, list] = {k: [] for k in ("t", "ph", "fa", "x", "e", "c", "f", "tc", "n")}
    count = 0
    while machine.running and machine.time_s < max_time_s:
        out = machine.advance()
        count += 1
        command = force_law(out, machine) if machine.running else None
        if command is not None:
            machine.command_plunge(command)
        if temperature_controller is not None:
            _, torque, temps = machine_blocks(out)
            if machine.temperature_control_active and count % temp_every == 0:
                res = temperature_controller.make_step(
                    out.time_s,
                    temperature=temps,
                    torque=torque,
                    speed_rpm=out.axis.spindle_speed_rpm,
                    feed_rate_mm_min=out.axis.feed_rate_mm_min,
                    setpoint_c=machine.status().job.temperature_setpoint_c,
                )
                machine.command_spindle(
                    SpindleMode.ACCELERATION, acceleration_rpm_s=res.acceleration_rpm_s
                )
            else:
                temperature_controller.observe(temperature=temps, torque=torque)
                if not machine.temperature_control_active:
                    temperature_controller.reset()
        for key, value in (
            ("t", out.time_s),
            ("ph", int(out.axis.phase)),
            ("fa", machine.force_control_active),
            ("x", out.axis.seam_position_mm),
            ("e", out.axis.plunge_depth_mm),
            ("c", math.nan if command is None else command),
            ("f", out.force_torque.axial_force_n),
            ("tc", out.tool_temperature_c),
            ("n", out.axis.spindle_speed_rpm),
        ):
            rows[key].append(value)
    final = machine.status().job
    return WeldTrace(
        time_s=np.array(rows["t"]),
        phase=np.array(rows["ph"], dtype=np.int64),
        force_active=np.array(rows["fa"], dtype=bool),
        seam_position_mm=np.array(rows["x"]),
        depth_mm=np.array(rows["e"]),
        command_mm=np.array(rows["c"]),
        force_samples_n=np.array(rows["f"]),
        temperature_c=np.array(rows["tc"]),
        speed_rpm=np.array(rows["n"]),
        force_setpoint_n=final.force_setpoint_n,
        seam_length_mm=final.seam_length_mm,
        final_phase=machine.phase,
    )


@dataclass(frozen=True)
class WeldKpis:
    """Force KPIs of a weld (stationary window: feed, 60 mm <= x <= L - 10 mm).

    Attributes:
        mean_error_n: mean of ``F - F_set`` over the raw samples of the window, N.
        sigma_n: std of the raw force samples in the window (run-out included), N.
        level_sigma_n: std of the per-revolution mean force in the window (what the
            controller moves; the run-out cancels), N.
        iae_n_s: integral of ``|F_rev - F_set|`` from contact to the window end, N*s.
        overshoot_n: largest ``F_rev - F_set`` from contact to the window end, N.
        transient_iae_n_s: integral of ``|F_rev - F_set|`` from the first time F_rev reaches
            F_set to the start of the window (the tool heats up here), N*s.
        transient_max_error_n: largest ``|F_rev - F_set|`` over the same span, N.
        samples: raw samples in the window.
    """

    mean_error_n: float
    sigma_n: float
    level_sigma_n: float
    iae_n_s: float
    overshoot_n: float
    transient_iae_n_s: float
    transient_max_error_n: float
    samples: int


def revolution_mean_force_n(trace: WeldTrace) -> FloatArray:
    """Mean of the 1 kHz force over the revolution ending at each tick end, N.

    :func:`fpj_common.signals.revolution_average` (trailing) at each tick's last sample;
    NaN samples are left out, a tick at speed <= 0 gives NaN.
    """
    samples = trace.force_samples_n
    per_tick = samples.shape[1]
    dt = float(trace.time_s[1] - trace.time_s[0])
    t = np.arange(samples.size) * (dt / per_tick)
    speed = np.repeat(np.asarray(trace.speed_rpm, dtype=float), per_tick)
    mean = one_revolution_average(t, samples.ravel(), speed, trailing=True)
    return mean[per_tick - 1 :: per_tick]


def weld_kpis(
    trace: WeldTrace, *, skip_start_mm: float = 60.0, skip_end_mm: float = 10.0
) -> WeldKpis:
    """The KPIs of :class:`WeldKpis` (the paper's window: x >= 60 mm, last 10 mm excluded)."""
    feed = trace.phase == int(Phase.FEED)
    window = (
        feed
        & (trace.seam_position_mm >= skip_start_mm)
        & (trace.seam_position_mm <= trace.seam_length_mm - skip_end_mm)
    )
    if not np.any(window):
        msg = "the weld has no stationary window (did it reach the feed?)"
        raise ForceIdentificationError(msg)
    raw = trace.force_samples_n[window].ravel()
    level = revolution_mean_force_n(trace)
    error = level - trace.force_setpoint_n
    dt = float(trace.time_s[1] - trace.time_s[0])
    active = np.flatnonzero(trace.force_active)
    last = int(np.flatnonzero(window)[-1])
    span = slice(int(active[0]) if active.size else 0, last + 1)
    first = int(np.flatnonzero(window)[0])
    reached = np.flatnonzero(np.nan_to_num(error[: first + 1], nan=-np.inf) >= 0.0)
    settle = slice(int(reached[0]) if reached.size else first, first + 1)
    return WeldKpis(
        mean_error_n=float(np.mean(raw) - trace.force_setpoint_n),
        sigma_n=float(np.std(raw)),
        level_sigma_n=float(np.std(level[window])),
        iae_n_s=float(np.nansum(np.abs(error[span])) * dt),
        overshoot_n=float(np.nanmax(error[span])),
        transient_iae_n_s=float(np.nansum(np.abs(error[settle])) * dt),
        transient_max_error_n=float(np.nanmax(np.abs(error[settle]))),
        samples=int(raw.size),
    )


if __name__ == "__main__":
    sys.exit(main())
