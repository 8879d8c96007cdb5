"""``tj_estimator``: T_J estimate at 10 Hz in the feed phase and the feed-forward T_F set-point.

Thin node around :class:`fpj_thermal.core.estimator.ToolPassEstimator` and
:class:`fpj_thermal.core.feedforward.FeedForward` (docs/thermal.md). It acks every step of
its sim-time timer for the lock-step protocol (docs/design.md).
"""

from __future__ import annotations

import math
from typing import Any

from rclpy.node import Node

from fpj_common import participants, qos, topics
from fpj_common.lockstep import LockstepParticipant
from fpj_common.node_main import run_node
from fpj_common.params import declare_parameters
from fpj_common.phases import WeldPhase
from fpj_common.stamps import from_seconds, to_seconds
from fpj_common.status_stream import WeldStatusSubscription
from fpj_interfaces.msg import AxisState, Setpoint, ThermalEstimate, ToolTemperature, WeldStatus
from fpj_thermal.core.estimator import EstimatorConfig, ToolPassEstimator
from fpj_thermal.core.fdm import SolverConfig
from fpj_thermal.core.feedforward import FeedForward
from fpj_thermal.core.materials import preset_stack
from fpj_thermal.core.tool_pass import ToolPassModel
from fpj_thermal.errors import TargetUnreachableError, ThermalError
from fpj_thermal.estimator_params import PARAMS, build

NAN = math.nan


class TjEstimatorNode(Node):
    """Subscribes T_F, axis state and weld status; publishes ThermalEstimate and Setpoint."""

    def __init__(self, **node_kwargs: Any) -> None:
        """Create the node (``node_kwargs`` go to ``Node``: context, parameter_overrides)."""
        super().__init__(participants.TJ_ESTIMATOR, **node_kwargs)
        self.p = declare_parameters(self, PARAMS, build, self._apply)
        self.lockstep = LockstepParticipant(self, step_s=self.p["update_period_s"])
        self.phase, self.weld_id, self.x_mm, self.v_mm_min = WeldPhase.IDLE, "", 0.0, 0.0
        #: the weld and phase of the newest axis state
        self.axis_weld: tuple[str, int] = ("", WeldPhase.IDLE)
        self.job_material, self.job_targets = "", (NAN, NAN)
        self._ff_key: tuple = ()
        self._ff_value = NAN
        self._ff_flag = ""
        self._ff_unreachable = False
        self._build_models()
        self.pub_est = self.create_publisher(
            ThermalEstimate, topics.THERMAL_ESTIMATE, qos.DIAGNOSTICS
        )
        self.pub_sp = self.create_publisher(Setpoint, topics.TEMPERATURE_SETPOINT, qos.COMMAND)
        self.create_subscription(ToolTemperature, topics.TOOL_TEMPERATURE, self._on_tf, qos.SENSOR)
        self.create_subscription(AxisState, topics.AXIS_STATE, self._on_axis, qos.SENSOR)
        #: the status subscription, re-created when a running weld's status stays silent
        self.status_stream = WeldStatusSubscription(self, self._on_status)
        self.timer = self.create_timer(self.p["update_period_s"], self._step)

    def _apply(self, p: dict[str, Any]) -> None:
        self.p = p
        self._build_models()

    def _build_models(self) -> None:
        p = self.p
        stack = preset_stack(
            self.job_material or p["material"],
            cells_per_layer=p["cells_per_layer"],
            backing_thickness_mm=p["backing_thickness_mm"],
            latent_heat=p["latent_heat"],
            contact_resistance_m2k_w=p["contact_resistance_m2k_w"],
        )
        self.pass_model = ToolPassModel(stack, config=SolverConfig(backend=p["fdm_backend"]))
        cfg = EstimatorConfig(stale_after_s=p["stale_after_s"])
        self.estimator = ToolPassEstimator(self.pass_model, config=cfg)
        self.feedforward = FeedForward(self.pass_model)
        self._ff_key = ()

    def _on_tf(self, msg: ToolTemperature) -> None:
        if len(msg.temperature_c) and msg.sample_period_s > 0.0:
            self.estimator.add_samples(
                to_seconds(msg.header.stamp), msg.sample_period_s, msg.temperature_c
            )

    def _on_axis(self, msg: AxisState) -> None:
        self.x_mm, self.v_mm_min = msg.seam_position_mm, msg.feed_rate_mm_min
        self.axis_weld = (msg.weld_id, msg.phase)

    def _on_status(self, msg: WeldStatus) -> None:
        material = msg.job.material if msg.job.material else ""
        if msg.weld_id != self.weld_id or material != self.job_material:
            self.weld_id = msg.weld_id
            try:
                preset_stack(material or self.p["material"])
                self.job_material = material
            except ThermalError as exc:
                self.get_logger().warning(f"job material rejected, keeping preset: {exc}")
                self.job_material = ""
            self._build_models()
        elif msg.phase == WeldPhase.FEED and self.phase != WeldPhase.FEED:
            self.estimator.reset()
        self.job_targets = (msg.job.target_joining_temperature_c, msg.job.target_melt_depth_mm)
        self.phase = msg.phase

    def _target(self) -> tuple[str, float] | None:
        tj = self.p["target_joining_temperature_c"]
        melt = self.p["target_melt_depth_mm"]
        if math.isnan(tj) and math.isnan(melt):
            tj, melt = self.job_targets
        if math.isfinite(tj):
            return "joining_temperature", tj
        if math.isfinite(melt):
            return "melt_layer_thickness", melt
        return None

    def _feedforward(self) -> tuple[float, str, bool]:
        """The feed-forward set-point, its flag and whether the target is unreachable.

        A target that needs T_F above the material's highest set-point is not chased: the
        set-point is clamped to that highest set-point and flagged ``target unreachable``
        (docs/thermal.md, "Feed-forward"). One below the reachable range is rejected (NaN:
        the temperature MPC keeps the job's T_set).
        """
        target = self._target()
        if target is None or not self.v_mm_min > 0.0:
            return NAN, "", False
        key = (target, round(self.v_mm_min))
        if key != self._ff_key:
            self._ff_key = key
            self._ff_flag, self._ff_unreachable = "", False
            try:
                self._ff_value = self.feedforward.setpoint(target[1], float(key[1]), target[0])
            except TargetUnreachableError as exc:
                if exc.side == "above":
                    self._ff_value = exc.bound_c
                    self._ff_unreachable = True
                    self._ff_flag = (
                        f"target unreachable: {exc}; T_F set-point clamped to {exc.bound_c:g} "
                        "degC (the material's highest set-point)"
                    )
                else:
                    self._ff_value = NAN
                    self._ff_flag = f"feed-forward target rejected: {exc}"
                self.get_logger().warning(self._ff_flag)
            except ThermalError as exc:
                self._ff_value = NAN
                self._ff_flag = f"feed-forward target rejected: {exc}"
                self.get_logger().warning(self._ff_flag)
        return self._ff_value, self._ff_flag, self._ff_unreachable

    def _step(self) -> None:
        period = self.p["update_period_s"]
        t = round(self.get_clock().now().nanoseconds * 1e-9 / period) * period
        self.status_stream.check(t, *self.axis_weld, self.weld_id)
        if self.phase == WeldPhase.FEED:
            s = self.estimator.update(t, self.x_mm, self.v_mm_min)
            sp, ff_flag, unreachable = self._feedforward()
            msg = ThermalEstimate(weld_id=self.weld_id, valid=s.valid, flag=s.flag)
            msg.header.stamp = from_seconds(t)
            msg.flag = "; ".join(f for f in (s.flag, ff_flag) if f)
            msg.tool_temperature_c, msg.tool_pass_time_s = s.tool_temperature_c, s.tool_pass_time_s
            msg.joining_temperature_c = s.joining_temperature_c
            msg.peak_joining_temperature_c = s.peak_joining_temperature_c
            msg.melt_layer_thickness_mm, msg.feedforward_setpoint_c = s.melt_layer_thickness_mm, sp
            msg.target_unreachable = unreachable
            if self.p["publish_profile"]:
                msg.depth_mm, msg.peak_temperature_c = (
                    s.depth_mm.tolist(),
                    s.peak_temperature_c.tolist(),
                )
            self.pub_est.publish(msg)
            if math.isfinite(sp):
                out = Setpoint(
                    source=self.lockstep.name,
                    value=sp,
                    clamp_reason=ff_flag if unreachable else "",
                )
                out.header.stamp = from_seconds(t)
                self.pub_sp.publish(out)
        self.lockstep.ack(t, t + period)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run fpj_thermal tj_estimator``."""
    run_node(TjEstimatorNode, args)


if __name__ == "__main__":
    main()
