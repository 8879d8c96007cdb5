"""``temperature_mpc``: the torque-adaptive tool-temperature MPC (docs/control.md).

Thin node around :class:`~fpj_control.core.temperature_controller.TemperatureController`.
Every step of its sim-time timer it publishes ``MpcDiagnostics`` and, while
``WeldStatus.temperature_control_active``, a ``SpindleCommand`` (acceleration mode), then acks
the step for the lock-step protocol (docs/design.md). Set-point: the Setpoint topic (latest
finite value of this weld) over the job's ``temperature_setpoint_c`` over the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from ament_index_python.packages import get_package_share_directory
from rclpy.node import Node

from fpj_common import qos, topics
from fpj_common.lockstep import LockstepParticipant
from fpj_common.node_main import run_node
from fpj_common.params import ParamSpec, declare_parameters
from fpj_common.stamps import from_seconds, to_seconds
from fpj_control.conversions import diagnostics_msg, sample_block
from fpj_control.core.temperature_controller import (
    TemperatureController,
    TemperatureControllerConfig,
)
from fpj_control.core.temperature_model import default_model_path, load_temperature_model
from fpj_interfaces.msg import (
    AxisState,
    ForceTorque,
    MpcDiagnostics,
    Setpoint,
    SpindleCommand,
    ToolTemperature,
    WeldStatus,
)

NAN = math.nan
PARAMS = (
    ParamSpec("model_path", "", "temperature model YAML ('' = the package's pehd_6082 file)"),
    ParamSpec(
        "temperature_setpoint_c", 250.0, "T_F set-point (no job/topic), degC", min=0, max=600
    ),
    ParamSpec("step_s", 0.1, "controller step dt, s", min=0.01, max=1.0),
    ParamSpec("prediction_horizon", 80, "n_p >= 1 steps"),
    ParamSpec("control_horizon", 20, "n_c, 1 <= n_c <= n_p"),
    ParamSpec("tau_s", NAN, "time constant tau override, s (NaN = model file)"),
    ParamSpec("c1_c_per_w", NAN, "c1 override, degC/W (NaN = model file)"),
    ParamSpec("acceleration_limit_rpm_s", 500.0, "|u| limit, 1/min/s"),
    ParamSpec("speed_min_rpm", 150.0, "n_min, 1/min"),
    ParamSpec("speed_max_rpm", 1200.0, "n_max, 1/min"),
    ParamSpec("temperature_weight", 1.0e-2, "weight on (T_F - T_set)^2, 1/K^2", min=0, max=1e3),
    ParamSpec("overshoot_limit_c", 2.0, "soft T_F <= T_set + limit, K", min=0.1, max=100.0),
    ParamSpec("temperature_max_c", 500.0, "soft T_F maximum, degC", min=50.0, max=1000.0),
    ParamSpec("stale_after_s", 0.5, "data older than this -> safe move, s", min=0.01, max=10.0),
)
_FIELDS = {f.name for f in dataclasses.fields(TemperatureControllerConfig)}
_CONTROLLER_KEYS = tuple(spec.name for spec in PARAMS if spec.name in _FIELDS)


@dataclasses.dataclass(frozen=True)
class NodeSettings:
    """Validated parameters: the controller's config and the default set-point (degC)."""

    controller: TemperatureControllerConfig
    setpoint_c: float


def model_file(path: str) -> Path:
    """``path``, or ('') the installed share config, else the source-tree one."""
    if path:
        return Path(path)
    try:
        share = Path(get_package_share_directory("fpj_control"))
        installed = share / "config" / "temperature_model_pehd_6082.yaml"
        if installed.is_file():
            return installed
    except (LookupError, OSError):
        pass
    return default_model_path()


def build(values: dict[str, Any]) -> NodeSettings:
    """Parameter values -> settings; raises a ``ControlError`` (a ``ValueError``) if invalid."""
    model = load_temperature_model(model_file(values["model_path"]))
    overrides = {k: values[k] for k in ("tau_s", "c1_c_per_w") if not math.isnan(values[k])}
    model = dataclasses.replace(model, **overrides)
    config = TemperatureControllerConfig(model=model, **{k: values[k] for k in _CONTROLLER_KEYS})
    return NodeSettings(config, float(values["temperature_setpoint_c"]))


class TemperatureMpcNode(Node):
    """Subscribes T_F, torque, axis state, weld status, set-point; commands the spindle."""

    def __init__(self, **node_kwargs: Any) -> None:
        """Create the node (``node_kwargs`` go to ``Node``: context, parameter_overrides)."""
        super().__init__("temperature_mpc", **node_kwargs)
        try:
            self.settings = declare_parameters(self, PARAMS, build, self._apply)
        except ValueError as exc:
            self.get_logger().error(f"refusing to start, invalid parameters: {exc}")
            self.destroy_node()
            raise
        self.controller = TemperatureController(self.settings.controller)
        self.lockstep = LockstepParticipant(self, step_s=self.settings.controller.step_s)
        self.status: WeldStatus | None = None
        self.axis: AxisState | None = None
        self.topic_setpoint_c = NAN
        self.active = False
        self._temperature: list = []
        self._torque: list = []
        self.pub_cmd = self.create_publisher(SpindleCommand, topics.SPINDLE_COMMAND, qos.COMMAND)
        self.pub_diag = self.create_publisher(
            MpcDiagnostics, topics.TEMPERATURE_MPC_DIAGNOSTICS, qos.DIAGNOSTICS
        )
        sub = self.create_subscription
        sub(ToolTemperature, topics.TOOL_TEMPERATURE, self._on_temperature, qos.SENSOR)
        sub(ForceTorque, topics.FORCE_TORQUE, self._on_force_torque, qos.SENSOR)
        sub(AxisState, topics.AXIS_STATE, self._on_axis, qos.SENSOR)
        sub(WeldStatus, topics.WELD_STATUS, self._on_status, qos.STATUS)
        sub(Setpoint, topics.TEMPERATURE_SETPOINT, self._on_setpoint, qos.COMMAND)
        self.timer = self.create_timer(self.settings.controller.step_s, self._step)

    def _apply(self, settings: NodeSettings) -> None:
        step_changed = settings.controller.step_s != self.settings.controller.step_s
        self.settings = settings
        self.controller = TemperatureController(settings.controller)
        self.active = False  # the next active step starts bumplessly
        if step_changed:
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(settings.controller.step_s, self._step)

    def _on_temperature(self, msg: ToolTemperature) -> None:
        block = sample_block(msg.header.stamp, msg.sample_period_s, msg.temperature_c)
        if block is not None:
            self._temperature.append(block)

    def _on_force_torque(self, msg: ForceTorque) -> None:
        block = sample_block(msg.header.stamp, msg.sample_period_s, msg.torque_nm)
        if block is not None:
            self._torque.append(block)

    def _on_axis(self, msg: AxisState) -> None:
        self.axis = msg

    def _on_status(self, msg: WeldStatus) -> None:
        if self.status is None or msg.weld_id != self.status.weld_id:
            self.topic_setpoint_c = NAN  # a feed-forward value belongs to its weld
        self.status = msg

    def _on_setpoint(self, msg: Setpoint) -> None:
        self.topic_setpoint_c = msg.value  # NaN hands back to the job / parameter

    def setpoint_c(self) -> float:
        """The set-point in force: topic, else the job's, else the parameter, degC."""
        job_sp = NAN if self.status is None else self.status.job.temperature_setpoint_c
        for value in (self.topic_setpoint_c, job_sp):
            if math.isfinite(value):
                return float(value)
        return self.settings.setpoint_c

    def _step(self) -> None:
        step = self.settings.controller.step_s
        t = round(self.get_clock().now().nanoseconds * 1e-9 / step) * step
        blocks = {"temperature": self._temperature, "torque": self._torque}
        self._temperature, self._torque = [], []
        sp = self.setpoint_c()
        diag = {"controller": "temperature", "step_time_s": t, "step_s": step}
        if self.status is None or not self.status.temperature_control_active:
            self.controller.observe(**blocks)
            self.active = False
            why = "no weld status yet" if self.status is None else f"phase {self.status.phase}"
            reason = f"inactive: temperature control off ({why})"
            self.pub_diag.publish(
                diagnostics_msg(**diag, active=False, reason=reason, setpoint=sp)
            )
        else:
            if not self.active:
                self.controller.reset()  # bumpless: start from the measured speed
                self.active = True
            axis = self.axis
            res = self.controller.make_step(
                t,
                **blocks,
                speed_rpm=NAN if axis is None else axis.spindle_speed_rpm,
                feed_rate_mm_min=NAN if axis is None else axis.feed_rate_mm_min,
                setpoint_c=sp,
                speed_time_s=-math.inf if axis is None else to_seconds(axis.header.stamp),
            )
            u = res.acceleration_rpm_s
            cmd = SpindleCommand(source=self.lockstep.name, sequence=self.lockstep.next_sequence())
            cmd.header.stamp = from_seconds(t)
            cmd.mode, cmd.acceleration_rpm_s = SpindleCommand.MODE_ACCELERATION, u
            cmd.speed_rpm = res.speed_rpm + u * step  # the speed expected after this step
            self.pub_cmd.publish(cmd)
            self.pub_diag.publish(
                diagnostics_msg(
                    **diag,
                    active=True,
                    fallback=res.fallback,
                    reason=res.reason,
                    setpoint=res.setpoint_c,
                    measurement=res.measured_temperature_c,
                    disturbance_estimate=res.disturbance_c,
                    applied_input=u,
                    mpc=res.mpc,
                    output_index=1,
                )
            )
        self.lockstep.ack(t, t + step)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run fpj_control temperature_mpc``."""
    run_node(TemperatureMpcNode, args)


if __name__ == "__main__":
    main()
