"""Conversions between fpj_interfaces messages and the control cores (both MPC nodes).

Nothing here knows a particular controller: sample blocks from any uniformly sampled array
field, and an :class:`MpcDiagnostics` from the scalars of a step and an optional
:class:`~fpj_control.core.mpc.MpcResult`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from builtin_interfaces.msg import Time

from fpj_common.stamps import from_seconds, to_seconds
from fpj_control.core.filters import SampleBlock
from fpj_control.core.mpc import MpcResult
from fpj_interfaces.msg import MpcDiagnostics


def sample_block(stamp: Time, period_s: float, values: Sequence[float]) -> SampleBlock | None:
    """The block of a sensor message's array field (``None`` when empty or the period is bad).

    Args:
        stamp: ``header.stamp``, the time of the first sample.
        period_s: ``sample_period_s`` of the message, s.
        values: the samples (e.g. ``ToolTemperature.temperature_c``, ``ForceTorque.torque_nm``).
    """
    if len(values) == 0 or not (math.isfinite(period_s) and period_s > 0.0):
        return None
    return SampleBlock.of(to_seconds(stamp), period_s, values)


def diagnostics_msg(
    *,
    controller: str,
    step_time_s: float,
    step_s: float,
    active: bool,
    fallback: bool = False,
    reason: str = "",
    setpoint: float = math.nan,
    measurement: float = math.nan,
    disturbance_estimate: float = math.nan,
    applied_input: float = math.nan,
    mpc: MpcResult | None = None,
    output_index: int = 0,
    input_index: int = 0,
    setpoint_clamp_reason: str = "",
    output_limit: float = math.nan,
    output_guard_reason: str = "",
    profile: str = "",
    model: str = "",
) -> MpcDiagnostics:
    """``MpcDiagnostics`` of one controller step.

    Args:
        controller: ``"temperature"`` or ``"force"``.
        step_time_s: the step's sim time, s (the header stamp).
        step_s: controller step, s (spacing of the horizon arrays).
        active: the controller commands the machine.
        fallback: a safe move was sent.
        reason: why inactive / fallback.
        setpoint: reference (degC or N).
        measurement: filtered measurement used.
        disturbance_estimate: estimated disturbance.
        applied_input: the move sent (NaN when none was sent).
        mpc: the MPC result of the step, if the MPC ran (solver fields, horizons).
        output_index: which MPC output is the controlled one (``predicted_output`` column).
        input_index: which MPC input is reported (``planned_input`` column).
        setpoint_clamp_reason: why the set-point was limited to the material's range.
        output_limit: the hard limit of the controlled output (NaN: none).
        output_guard_reason: why a model-free guard overrode the move (empty: it did not).
        profile: the controller profile in force (``fpj`` or ``paper``).
        model: the model file the controller predicts with, and its source line.
    """
    msg = MpcDiagnostics(
        controller=controller,
        active=active,
        fallback=fallback,
        reason=reason,
        setpoint=float(setpoint),
        measurement=float(measurement),
        disturbance_estimate=float(disturbance_estimate),
        applied_input=float(applied_input),
        step_s=float(step_s),
        solve_time_ms=math.nan,
        cost=math.nan,
        solver_status="not run",
        setpoint_clamp_reason=setpoint_clamp_reason,
        output_limit=float(output_limit),
        output_guard_reason=output_guard_reason,
        profile=profile,
        model=model,
    )
    msg.header.stamp = from_seconds(step_time_s)
    if mpc is not None:
        msg.solve_time_ms = 1e3 * mpc.solve_time_s
        msg.solver_status = mpc.status
        msg.solver_status_val = int(mpc.status_val)
        msg.iterations = int(mpc.iterations)
        msg.cost = float(mpc.cost)
        msg.predicted_output = mpc.predicted_output[:, output_index].tolist()
        msg.planned_input = mpc.planned_input[:, input_index].tolist()
    return msg
