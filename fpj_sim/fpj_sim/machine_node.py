"""The ``machine`` node: the simulated FPJ machine on the ROS graph (owns /clock)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

from fpj_common import participants, qos, topics
from fpj_common.node_main import run_node
from fpj_common.params import declare_parameters
from fpj_common.stamps import from_seconds, to_seconds
from fpj_interfaces.msg import (
    AxisState,
    ForceTorque,
    LockstepAck,
    PlungeCommand,
    Setpoint,
    SpindleCommand,
    ToolTemperature,
    WeldStatus,
)
from fpj_interfaces.srv import AbortWeld, StartWeld
from fpj_sim import conversions as conv
from fpj_sim.core.lockstep import LockstepGate
from fpj_sim.core.machine import MachineSim, TickOutput
from fpj_sim.core.settings import NodeSettings, build_settings
from fpj_sim.errors import ConfigError
from fpj_sim.node_params import SPECS
from fpj_thermal.core.feedforward import required_tool_temperature_c

#: why the machine refuses ``use_sim_time``: it publishes /clock, nothing would tick it
SIM_TIME_REFUSED = (
    "use_sim_time must stay false: the machine owns /clock (it would wait for itself)"
)


class MachineNode(Node):
    """Integrates the machine tick by tick and publishes its sensors, state and clock."""

    def __init__(self, **kwargs: Any) -> None:
        """Declare parameters (refuse to start on bad ones), set up topics and the ticker."""
        super().__init__(participants.MACHINE, **kwargs)
        if self.get_parameter("use_sim_time").value is not False:
            raise ConfigError(SIM_TIME_REFUSED)
        self.add_on_set_parameters_callback(self._refuse_sim_time)
        self.settings: NodeSettings = declare_parameters(self, SPECS, build_settings, self._apply)
        # StartWeld checks a T_J / melt-depth target against the material's T_F limit with the
        # T_J model's feed-forward (job admission only: the plant never sees that model)
        self.machine = MachineSim(
            self.settings.machine, required_tool_temperature=required_tool_temperature_c
        )
        self.gate = LockstepGate(self.settings.lockstep_participants)
        self._pending_machine_config = None
        #: messages published per topic in the current / last weld, from the tick of its
        #: PLUNGE status to the tick of its DONE / ABORTED status (what its bag must hold)
        self.published = conv.WeldMessageCounter()
        self.last_tick: TickOutput | None = None
        #: called with (topic, message) for every sensor, axis and status message a tick
        #: publishes, after it is published (an in-process graph keeps a weld's log without a
        #: recorder: ``--no-bags`` studies)
        self.message_listeners: list[Callable[[str, Any], None]] = []
        pub = self.create_publisher
        self._pub_clock = pub(Clock, topics.CLOCK, qos.CLOCK)
        self._pub_ft = pub(ForceTorque, topics.FORCE_TORQUE, qos.SENSOR)
        self._pub_temp = pub(ToolTemperature, topics.TOOL_TEMPERATURE, qos.SENSOR)
        self._pub_axis = pub(AxisState, topics.AXIS_STATE, qos.SENSOR)
        self._pub_status = pub(WeldStatus, topics.WELD_STATUS, qos.STATUS)
        self._pub_diag = pub(DiagnosticArray, topics.MACHINE_DIAGNOSTICS, qos.DIAGNOSTICS)
        sub = self.create_subscription
        sub(SpindleCommand, topics.SPINDLE_COMMAND, self._on_spindle, qos.COMMAND)
        sub(PlungeCommand, topics.PLUNGE_COMMAND, self._on_plunge, qos.COMMAND)
        sub(LockstepAck, topics.LOCKSTEP_ACK, self._on_ack, qos.LOCKSTEP)
        sub(Setpoint, topics.TEMPERATURE_SETPOINT, self._on_temperature_setpoint, qos.COMMAND)
        self.create_service(StartWeld, topics.START_WELD, self._on_start)
        self.create_service(AbortWeld, topics.ABORT_WELD, self._on_abort)
        self._ticker = None
        self._wait_started = time.monotonic()
        self._next_diag_s = 0.0
        self._pub_clock.publish(Clock(clock=from_seconds(0.0)))
        self._pub_status.publish(conv.status_msg(self.machine.status()))
        self._start_ticker()

    def _refuse_sim_time(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "use_sim_time" and param.value is not False:
                self.get_logger().warning(f"rejected parameter change: {SIM_TIME_REFUSED}")
                return SetParametersResult(successful=False, reason=SIM_TIME_REFUSED)
        return SetParametersResult(successful=True)

    def _apply(self, settings: NodeSettings) -> None:
        """A live parameter change: ticker and gate now, the machine config between welds."""
        self.settings = settings
        self.gate = LockstepGate(settings.lockstep_participants)
        self._pending_machine_config = settings.machine
        self._start_ticker()

    def _start_ticker(self) -> None:
        if self._ticker is not None:
            self.destroy_timer(self._ticker)
        tick = self.settings.machine.tick_s
        if self.settings.clock_mode == "realtime":
            self._ticker = self.create_timer(tick / self.settings.real_time_factor, self._tick)
        else:
            self._ticker = self.create_timer(0.001, self._lockstep_poll)

    def _lockstep_poll(self) -> None:
        if not self.machine.in_motion:
            return  # lock-step time stands still between welds (see _maybe_lockstep_tick)
        if self.gate.may_advance_past(self.machine.time_s):
            self._tick()
        elif time.monotonic() - self._wait_started > self.settings.lockstep_timeout_s:
            self.gate.record_timeout()
            wait = self.gate.describe_wait(self.machine.time_s)
            self.get_logger().warning(f"lock-step timeout at {self.machine.time_s:.2f} s: {wait}")
            self._tick()

    def _maybe_lockstep_tick(self) -> None:
        """Tick now if lock-step allows it.

        Between welds, once the machine is at rest (statuses published, tool retracted,
        spindle stopped), lock-step time stands still: a weld then starts at a sim time that
        does not depend on how long the graph waited (discovery, service calls), so a run is
        identical for a seed, bit for bit.
        """
        lockstep = self.settings.clock_mode == "lockstep"
        moving = self.machine.in_motion
        if lockstep and moving and self.gate.may_advance_past(self.machine.time_s):
            self._tick()

    def _tick(self) -> None:
        out = self.last_tick = self.machine.advance()
        messages: list[tuple[Publisher, str, Any]] = [
            (self._pub_ft, topics.FORCE_TORQUE, conv.force_torque_msg(out.force_torque))
        ]
        messages += [
            (self._pub_temp, topics.TOOL_TEMPERATURE, conv.temperature_msg(block))
            for block in out.temperature_blocks
        ]
        messages.append((self._pub_axis, topics.AXIS_STATE, conv.axis_msg(out.axis)))
        messages += [
            (self._pub_status, topics.WELD_STATUS, conv.status_msg(status))
            for status in out.statuses
        ]
        for publisher, _topic, msg in messages:
            publisher.publish(msg)
        for listener in self.message_listeners:
            for _publisher, topic, msg in messages:
                listener(topic, msg)
        self.published.count(out)
        for event in out.events:
            log = self.get_logger().warning if event in out.warnings else self.get_logger().info
            log(f"{out.time_s:.2f} s: {event}")
        if out.time_s >= self._next_diag_s - 1e-9:
            self._next_diag_s = out.time_s + self.settings.diagnostics_period_s
            self._publish_diagnostics(out.time_s)
        self._wait_started = time.monotonic()
        self._pub_clock.publish(Clock(clock=from_seconds(out.time_s)))

    def _publish_diagnostics(self, time_s: float) -> None:
        self._pub_diag.publish(
            conv.diagnostics_msg(
                time_s,
                self.machine,
                lockstep_timeouts=self.gate.timeouts,
                clock_mode=self.settings.clock_mode,
            )
        )

    def _on_spindle(self, msg: SpindleCommand) -> None:
        self.gate.on_command(msg.source, msg.sequence)
        self.machine.command_spindle(
            msg.mode, speed_rpm=msg.speed_rpm, acceleration_rpm_s=msg.acceleration_rpm_s
        )
        self._maybe_lockstep_tick()

    def _on_plunge(self, msg: PlungeCommand) -> None:
        self.gate.on_command(msg.source, msg.sequence)
        self.machine.command_plunge(msg.depth_mm)
        self._maybe_lockstep_tick()

    def _on_temperature_setpoint(self, msg: Setpoint) -> None:
        """Report T_F set-points beyond the weld material's range (WeldStatus, diagnostics)."""
        self.machine.observe_temperature_setpoint(
            float(msg.value), source=msg.source, clamp_reason=msg.clamp_reason
        )

    def _on_ack(self, msg: LockstepAck) -> None:
        self.gate.on_ack(msg.participant, to_seconds(msg.next_step), msg.commands_sent)
        self._maybe_lockstep_tick()

    def _on_start(self, request: StartWeld.Request, response: StartWeld.Response) -> Any:
        if self._pending_machine_config is not None and not self.machine.running:
            self.machine.set_config(self._pending_machine_config)
            self._pending_machine_config = None
        job = conv.job_from_msg(request.job, default_material=self.settings.default_material)
        result = self.machine.start(job)
        response.accepted, response.reason, response.weld_id = (
            result.accepted,
            result.reason,
            result.weld_id,
        )
        if not result.accepted:
            self.get_logger().warning(f"weld rejected: {result.reason}")
        else:
            self._wait_started = time.monotonic()  # lock-step: time resumes now
        return response

    def _on_abort(self, request: AbortWeld.Request, response: AbortWeld.Response) -> Any:
        result = self.machine.abort(request.reason)
        response.accepted, response.message = result.accepted, result.reason
        if result.accepted:
            self._wait_started = time.monotonic()  # lock-step: time runs until at rest
        return response


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run fpj_sim machine``."""
    run_node(MachineNode, args)


if __name__ == "__main__":
    main()
