"""Force control benchmark: MPC vs P, PI and a Smith predictor on the same simulated welds.

Every controller runs on the machine core (``fpj_sim.core``) with the temperature MPC in the
loop, the same run-out-free force measurement (:class:`RunoutFilter`), the same depth range and
rate limits, on the nominal preset (the force model was identified on ``pehd_6082``) and on
the mismatched ones. The baselines are tuned from the identified model (SIMC rules, first
order plus dead time ``K, tau = t1 + t2 - tz, theta``). Not a test: prints one table.

    python benchmarks/bench_force_control.py
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

from fpj_common.jobs import WeldJobSpec
from fpj_control.core.force_controller import ForceController, ForceControllerConfig, RunoutFilter
from fpj_control.core.force_model import discretize_force_model, force_matrices, steady_state
from fpj_control.core.temperature_controller import TemperatureController
from fpj_sim.core.machine import MachineSim, TickOutput
from fpj_studies.identify_force import (
    machine_blocks,
    mpc_force_law,
    run_weld,
    steps_per_tick,
    weld_kpis,
)

CFG = ForceControllerConfig()
MODEL = CFG.model
GAIN = MODEL.gain_ref_n_per_mm
TAU = MODEL.pole1_tau_s + MODEL.pole2_tau_s - MODEL.zero_tau_s
THETA = MODEL.dead_time_s + 0.5 * CFG.force_window_min_s  # + the filter's effective lag
PRESETS = ("pehd_6082", "pa6gf30_6082", "ppscf_2024")


@dataclass
class Baseline:
    """P / PI (velocity form, clamped integrator) / Smith-predictor PI on the depth."""

    kind: str
    kc_mm_per_n: float
    ti_s: float = math.inf
    smith: bool = False

    def __post_init__(self) -> None:
        self.filter = RunoutFilter(min_window_s=0.05, max_window_s=0.5)
        self.step = CFG.depth_rate_max_mm_s * CFG.step_s
        self.active = False
        self.ticks_active = 0
        self.model = discretize_force_model(MODEL, step_s=CFG.step_s)
        self.undelayed = discretize_force_model(replace(MODEL, dead_time_s=0.0), step_s=CFG.step_s)

    def __call__(self, out: TickOutput, machine: MachineSim) -> float | None:
        """The depth command after tick ``out`` (``None``: off, or no step at this tick)."""
        force, _, _ = machine_blocks(out)
        self.filter.add(force)
        self.filter.add_speed(out.time_s, out.axis.spindle_speed_rpm)
        if not machine.force_control_active:
            self.active = False
            self.ticks_active = 0
            return None
        self.ticks_active += 1  # steps every CFG.step_s, as the MPC does
        if (self.ticks_active - 1) % steps_per_tick(CFG.step_s, machine.config.tick_s):
            return None
        depth = out.axis.plunge_depth_mm
        measured = self.filter.level(out.axis.spindle_speed_rpm)
        setpoint = machine.status().job.force_setpoint_n
        if not self.active:  # bumpless start at the measured depth
            self.active = True
            self.command = depth
            self.integral = depth
            self.x_d = steady_state(self.model, GAIN, depth)
            self.x_u = steady_state(self.undelayed, GAIN, depth)
        if self.smith:  # the model's delay-free force plus the measured model error
            a_d, b_d = force_matrices(self.model, [GAIN])
            a_u, b_u = force_matrices(self.undelayed, [GAIN])
            self.x_d = a_d[0] @ self.x_d + b_d[0, :, 0] * depth
            self.x_u = a_u[0] @ self.x_u + b_u[0, :, 0] * depth
            measured = measured - (self.x_d[0] + self.x_d[1]) + (self.x_u[0] + self.x_u[1])
        error = setpoint - measured
        if self.kind == "P":  # model-based bias F_set / K plus proportional action
            wanted = setpoint / GAIN + self.kc_mm_per_n * error
        else:
            self.integral += self.kc_mm_per_n * CFG.step_s / self.ti_s * error
            wanted = self.integral + self.kc_mm_per_n * error
        lo = max(CFG.depth_min_mm, self.command - self.step)
        hi = min(CFG.depth_max_mm, self.command + self.step)
        self.command = min(max(wanted, lo), hi)
        if self.kind != "P":  # anti-windup: the integrator follows the applied command
            self.integral = min(max(self.integral, lo - self.kc_mm_per_n * error), hi)
        return self.command


def controllers() -> dict[str, object]:
    """Fresh controllers for one weld."""
    kc = TAU / (GAIN * 2.0 * THETA)  # SIMC, tau_c = theta
    tau_c_smith = 0.5 * THETA
    return {
        "MPC": mpc_force_law(ForceController(CFG)),
        "MPC, K fixed": mpc_force_law(ForceController(replace(CFG, temperature_scheduling=False))),
        "P": Baseline("P", kc),
        "PI": Baseline("PI", kc, ti_s=min(TAU, 8.0 * THETA)),
        "Smith PI": Baseline("PI", TAU / (GAIN * tau_c_smith), ti_s=TAU, smith=True),
    }


def main() -> None:
    """Run every controller on every preset and print the table."""
    header = (
        f"{'preset':14s} {'controller':13s} {'mean err N':>10s} {'sigma_F N':>9s} "
        f"{'sigma_lvl N':>11s} {'IAE N*s':>8s} {'IAE_heat N*s':>12s} {'overshoot N':>11s} "
        f"{'wall s':>6s} {'end':>7s}"
    )
    print(header)
    print("-" * len(header))
    for preset in PRESETS:
        for name, law in controllers().items():
            t0 = time.perf_counter()
            trace = run_weld(
                WeldJobSpec(material=preset, seed=7),
                law,
                temperature_controller=TemperatureController(),
            )
            wall = time.perf_counter() - t0
            try:
                k = weld_kpis(trace)
                row = (
                    f"{k.mean_error_n:10.1f} {k.sigma_n:9.1f} {k.level_sigma_n:11.1f} "
                    f"{k.iae_n_s:8.0f} {k.transient_iae_n_s:12.0f} {k.overshoot_n:11.0f}"
                )
            except ValueError as exc:
                row = f"{'no stationary window: ' + str(exc)[:40]:>66s}"
            print(f"{preset:14s} {name:13s} {row} {wall:6.1f} {trace.final_phase.name:>7s}")


if __name__ == "__main__":
    main()
