"""``force_mpc``: the plunge-depth force MPC, coupled to T_F (docs/force_control.md).

Thin node around :class:`~fpj_control.core.force_controller.ForceController`. Every step of
its sim-time timer (0.02 s) it publishes ``MpcDiagnostics`` and, while
``WeldStatus.force_control_active``, a ``PlungeCommand``, then acks the step for the lock-step
protocol (docs/design.md). Set-point: the force Setpoint topic (latest finite value of this
weld) over the job's ``force_setpoint_n`` over the parameter.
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
from fpj_control.core.force_controller import ForceController, ForceControllerConfig
from fpj_control.core.force_model import default_force_model_path, load_force_model
from fpj_interfaces.msg import (
    AxisState,
    ForceTorque,
    MpcDiagnostics,
    PlungeCommand,
    Setpoint,
    ToolTemperature,
    WeldStatus,
)

NAN = math.nan
PARAMS = (
    ParamSpec("model_path", "", "force model YAML ('' = the package's pehd_6082 file)"),
    ParamSpec("force_setpoint_n", 2000.0, "F_set (no job/topic), N", min=100.0, max=10000.0),
    ParamSpec("step_s", 0.02, "controller step dt, s", min=0.005, max=0.2),
    ParamSpec("prediction_horizon", 30, "n_p >= 1 steps"),
    ParamSpec("control_horizon", 6, "n_c, 1 <= n_c <= n_p"),
    ParamSpec("depth_min_mm", -1.0, "lowest depth command, mm", min=-10.0, max=10.0),
    ParamSpec("depth_max_mm", 1.2, "deepest depth command, mm", min=-10.0, max=10.0),
    ParamSpec("depth_rate_max_mm_s", 1.0, "|dE_t/dt| limit, mm/s", min=0.001, max=10.0),
    ParamSpec("force_weight", 1.0, "weight on (F - F_set)^2 per (100 N)^2", min=1e-6, max=1e6),
    ParamSpec("depth_move_weight", 0.05, "weight per (0.01 mm)^2 of move", min=0.0, max=1e6),
    ParamSpec("overshoot_limit_n", 150.0, "soft F <= F_set + limit, N", min=1.0, max=5000.0),
    ParamSpec("temperature_scheduling", True, "gain K(T) from the measured temperature"),
    ParamSpec("runout_filter", "fit", "run-out removal: 'fit' or 'mean'"),
    ParamSpec("force_stale_after_s", 0.1, "force older -> hold, s", min=0.001, max=10.0),
    ParamSpec("temperature_stale_after_s", 0.5, "T_F older -> hold, s", min=0.001, max=10.0),
    ParamSpec("depth_stale_after_s", 0.1, "axis state older -> hold, s", min=0.001, max=10.0),
)
_FIELDS = {f.name for f in dataclasses.fields(ForceControllerConfig)}
_CONTROLLER_KEYS = tuple(spec.name for spec in PARAMS if spec.name in _FIELDS)


@dataclasses.dataclass(frozen=True)
class NodeSettings:
    """Validated parameters: the controller's config and the default set-point (N)."""

    controller: ForceControllerConfig
    setpoint_n: float


def model_file(path: str) -> Path:
    """``path``, or ('') the installed share config, else the source-tree one."""
    if path:
        return Path(path)
    try:
        installed = Path(get_package_share_directory("fpj_control"))
        installed = installed / "config" / "force_model_pehd_6082.yaml"
        if installed.is_file():
            return installed
    except (LookupError, OSError):
        pass
    return default_force_model_path()


def build(values: dict[str, Any]) -> NodeSettings:
    """Parameter values -> settings; raises a ``ControlError`` (a ``ValueError``) if invalid."""
    model = load_force_model(model_file(values["model_path"]))
    config = ForceControllerConfig(model=model, **{k: values[k] for k in _CONTROLLER_KEYS})
    return NodeSettings(config, float(values["force_setpoint_n"]))


class ForceMpcNode(Node):
    """Subscribes force/torque, T_F, axis state, weld status, set-point; commands the depth."""

    def __init__(self, **node_kwargs: Any) -> None:
        """Create the node (``node_kwargs`` go to ``Node``: context, parameter_overrides)."""
        super().__init__("force_mpc", **node_kwargs)
        try:
            self.settings = declare_parameters(self, PARAMS, build, self._apply)
        except ValueError as exc:
            self.get_logger().error(f"refusing to start, invalid parameters: {exc}")
            self.destroy_node()
            raise
        self.controller = ForceController(self.settings.controller)
        self.lockstep = LockstepParticipant(self, step_s=self.settings.controller.step_s)
        self.status: WeldStatus | None = None
        self.axis: AxisState | None = None
        self.topic_setpoint_n = NAN
        self.active = False
        self._force: list = []
        self._temperature: list = []
        self.pub_cmd = self.create_publisher(PlungeCommand, topics.PLUNGE_COMMAND, qos.COMMAND)
        self.pub_diag = self.create_publisher(
            MpcDiagnostics, topics.FORCE_MPC_DIAGNOSTICS, qos.DIAGNOSTICS
        )
        sub = self.create_subscription
        sub(ForceTorque, topics.FORCE_TORQUE, self._on_force_torque, qos.SENSOR)
        sub(ToolTemperature, topics.TOOL_TEMPERATURE, self._on_temperature, qos.SENSOR)
        sub(AxisState, topics.AXIS_STATE, self._on_axis, qos.SENSOR)
        sub(WeldStatus, topics.WELD_STATUS, self._on_status, qos.STATUS)
        sub(Setpoint, topics.FORCE_SETPOINT, self._on_setpoint, qos.COMMAND)
        self.timer = self.create_timer(self.settings.controller.step_s, self._step)

    def _apply(self, settings: NodeSettings) -> None:
        step_changed = settings.controller.step_s != self.settings.controller.step_s
        self.settings = settings
        self.controller = ForceController(settings.controller)
        self.active = False  # the next active step starts bumplessly
        if step_changed:
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(settings.controller.step_s, self._step)

    def _on_force_torque(self, msg: ForceTorque) -> None:
        block = sample_block(msg.header.stamp, msg.sample_period_s, msg.axial_force_n)
        if block is not None:
            self._force.append(block)

    def _on_temperature(self, msg: ToolTemperature) -> None:
        block = sample_block(msg.header.stamp, msg.sample_period_s, msg.temperature_c)
        if block is not None:
            self._temperature.append(block)

    def _on_axis(self, msg: AxisState) -> None:
        self.axis = msg

    def _on_status(self, msg: WeldStatus) -> None:
        if self.status is None or msg.weld_id != self.status.weld_id:
            self.topic_setpoint_n = NAN  # a topic set-point belongs to its weld
        self.status = msg

    def _on_setpoint(self, msg: Setpoint) -> None:
        self.topic_setpoint_n = msg.value  # NaN hands back to the job / parameter

    def setpoint_n(self) -> float:
        """The set-point in force: topic, else the job's, else the parameter, N."""
        job_sp = NAN if self.status is None else self.status.job.force_setpoint_n
        for value in (self.topic_setpoint_n, job_sp):
            if math.isfinite(value):
                return float(value)
        return self.settings.setpoint_n

    def _step(self) -> None:
        step = self.settings.controller.step_s
        t = round(self.get_clock().now().nanoseconds * 1e-9 / step) * step
        blocks = {"force": self._force, "temperature": self._temperature}
        self._force, self._temperature = [], []
        axis, sp = self.axis, self.setpoint_n()
        speed = NAN if axis is None else axis.spindle_speed_rpm
        diag = {"controller": "force", "step_time_s": t, "step_s": step}
        if self.status is None or not self.status.force_control_active:
            self.controller.observe(**blocks, t_s=t, speed_rpm=speed)
            self.active = False
            why = "no weld status yet" if self.status is None else f"phase {self.status.phase}"
            reason = f"inactive: force control off ({why})"
            self.pub_diag.publish(
                diagnostics_msg(**diag, active=False, reason=reason, setpoint=sp)
            )
        else:
            if not self.active:
                self.controller.reset()  # bumpless: start from the measured depth and force
                self.active = True
            res = self.controller.make_step(
                t,
                **blocks,
                speed_rpm=speed,
                depth_mm=NAN if axis is None else axis.plunge_depth_mm,
                setpoint_n=sp,
                depth_time_s=-math.inf if axis is None else to_seconds(axis.header.stamp),
            )
            if math.isfinite(res.depth_mm):  # NaN: nothing safe to send yet
                cmd = PlungeCommand(
                    source=self.lockstep.name, sequence=self.lockstep.next_sequence()
                )
                cmd.header.stamp = from_seconds(t)
                cmd.depth_mm = res.depth_mm
                self.pub_cmd.publish(cmd)
            self.pub_diag.publish(
                diagnostics_msg(
                    **diag,
                    active=True,
                    fallback=res.fallback,
                    reason=res.reason,
                    setpoint=res.setpoint_n,
                    measurement=res.measured_force_n,
                    disturbance_estimate=res.disturbance_n,
                    applied_input=res.depth_mm,
                    mpc=res.mpc,
                )
            )
        self.lockstep.ack(t, t + step)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run fpj_control force_mpc``."""
    run_node(ForceMpcNode, args)


if __name__ == "__main__":
    main()
