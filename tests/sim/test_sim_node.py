"""The machine node in one process: service, scripted lock-step weld, topics, rates, counters."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fpj_sim.core.config import MachineConfig

pytestmark = pytest.mark.ros

CONFIG_DIR = Path(__file__).resolve().parents[2] / "fpj_sim" / "config"
TICK_S = MachineConfig().tick_s  # machine tick, s (the node uses the default)
TICKS_PER_S = round(1.0 / TICK_S)
SAMPLES_PER_TICK = round(TICK_S * 1000)  # dynamometer at 1 kHz
SPINDLE_PERIOD_TICKS = round(0.1 * TICKS_PER_S)  # a spindle command every 0.1 s


def _job(**fields: Any) -> Any:
    from fpj_interfaces.msg import WeldJob

    values = dict(
        material="pehd_6082",
        feed_rate_mm_min=600.0,
        force_setpoint_n=2000.0,
        temperature_setpoint_c=240.0,
        n_start_rpm=500.0,
        seam_length_mm=80.0,
        seed=11,
        temperature_control=True,
        target_joining_temperature_c=math.nan,
        target_melt_depth_mm=math.nan,
    )
    values.update(fields)
    return WeldJob(**values)


class _Script:
    """A lock-step participant driving the machine: integral depth loop, fixed speed."""

    def __init__(self, node: Any) -> None:
        from rosgraph_msgs.msg import Clock

        from fpj_common import qos, topics
        from fpj_common.lockstep import LockstepParticipant
        from fpj_interfaces.msg import (
            AxisState,
            ForceTorque,
            PlungeCommand,
            SpindleCommand,
            ToolTemperature,
            WeldStatus,
        )

        self.node = node
        self.participant = LockstepParticipant(node, "script")
        self.plunge = node.create_publisher(PlungeCommand, topics.PLUNGE_COMMAND, qos.COMMAND)
        self.spindle = node.create_publisher(SpindleCommand, topics.SPINDLE_COMMAND, qos.COMMAND)
        self.rec: dict[str, list[Any]] = {k: [] for k in ("clock", "ft", "temp", "axis", "status")}
        for msg_type, topic, key, profile in (
            (ForceTorque, topics.FORCE_TORQUE, "ft", qos.SENSOR),
            (ToolTemperature, topics.TOOL_TEMPERATURE, "temp", qos.SENSOR),
            (AxisState, topics.AXIS_STATE, "axis", qos.SENSOR),
            (WeldStatus, topics.WELD_STATUS, "status", qos.STATUS),
        ):
            node.create_subscription(msg_type, topic, self.rec[key].append, profile)
        node.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.CLOCK)
        self.sent_bad = False
        self.ticks = 0

    def _on_clock(self, msg: Any) -> None:
        from fpj_common.stamps import to_seconds
        from fpj_interfaces.msg import PlungeCommand, SpindleCommand, WeldStatus

        t = to_seconds(msg.clock)
        self.rec["clock"].append(t)
        status = self.rec["status"][-1] if self.rec["status"] else None
        axis = self.rec["axis"][-1] if self.rec["axis"] else None
        force = float(np.mean(self.rec["ft"][-1].axial_force_n)) if self.rec["ft"] else 0.0
        if status is not None and axis is not None and status.force_control_active:
            depth = axis.plunge_depth_mm + float(np.clip(1e-5 * (2000.0 - force), -0.04, 0.04))
            feeding = status.phase == WeldStatus.PHASE_FEED
            if feeding and not self.sent_bad and axis.seam_position_mm > 20.0:
                depth = 9.0  # outside the depth range: clamped and counted
            self._send(PlungeCommand(depth_mm=depth), self.plunge)
        spindle_due = self.ticks % SPINDLE_PERIOD_TICKS == 0
        if status is not None and status.temperature_control_active and spindle_due:
            speed = 300.0
            if not self.sent_bad and axis is not None and axis.seam_position_mm > 20.0:
                speed = math.nan  # ignored and counted
                self.sent_bad = True
            self._send(
                SpindleCommand(mode=SpindleCommand.MODE_SPEED, speed_rpm=speed), self.spindle
            )
        self.ticks += 1
        self.participant.ack(t, t + TICK_S)

    def _send(self, msg: Any, pub: Any) -> None:
        msg.source = self.participant.name
        msg.sequence = self.participant.next_sequence()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        pub.publish(msg)


def test_yaml_files_set_exactly_the_declared_parameters() -> None:
    from fpj_sim.core.settings import build_settings
    from fpj_sim.node_params import SPECS

    names = {spec.name for spec in SPECS}
    for material in ("pehd_6082", "pa6gf30_6082", "ppscf_2024"):
        params = yaml.safe_load((CONFIG_DIR / f"{material}.yaml").read_text())["machine"][
            "ros__parameters"
        ]
        assert set(params) == names
        assert build_settings(params).default_material == material


def test_machine_node_scripted_weld(executor: Any, ros_context: Any, spin: Any) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from fpj_common import qos, topics
    from fpj_interfaces.msg import WeldStatus
    from fpj_interfaces.srv import AbortWeld, StartWeld
    from fpj_sim.machine_node import MachineNode

    machine = MachineNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("clock_mode", value="lockstep"),
            Parameter("lockstep_participants", value=["script"]),
            Parameter("lockstep_timeout_s", value=0.2),
        ],
    )
    node = Node("script", context=ros_context)
    script = _Script(node)
    diagnostics: list[Any] = []
    node.create_subscription(
        DiagnosticArray, topics.MACHINE_DIAGNOSTICS, diagnostics.append, qos.DIAGNOSTICS
    )
    executor.add_node(machine)
    executor.add_node(node)
    start = node.create_client(StartWeld, topics.START_WELD)
    abort = node.create_client(AbortWeld, topics.ABORT_WELD)
    assert start.wait_for_service(timeout_sec=5.0)

    def call(client: Any, request: Any) -> Any:
        future = client.call_async(request)
        assert spin(executor, future.done, timeout_s=5.0)
        return future.result()

    bad = [
        (_job(material="steel"), "unknown material 'steel'"),
        (_job(feed_rate_mm_min=0.0), "feed rate 0.0 mm/min outside"),
        (_job(feed_rate_mm_min=3000.0), "feed rate 3000.0 mm/min outside"),
        (_job(temperature_setpoint_c=10.0), "above ambient, below decomposition"),
        (_job(temperature_setpoint_c=400.0), "above ambient, below decomposition"),
        (_job(force_setpoint_n=50.0), "force set-point 50.0 N outside"),
        (_job(seam_length_mm=70.0), "seam length 70.0 mm must be > 70"),
    ]
    for job, reason in bad:
        response = call(start, StartWeld.Request(job=job))
        assert not response.accepted and reason in response.reason
    assert not call(abort, AbortWeld.Request(reason="nothing runs")).accepted

    response = call(start, StartWeld.Request(job=_job()))
    assert response.accepted and response.weld_id == "weld-0001"
    again = call(start, StartWeld.Request(job=_job()))
    assert not again.accepted and "is running" in again.reason

    def done() -> bool:
        return any(s.phase == WeldStatus.PHASE_DONE for s in script.rec["status"])

    assert spin(executor, done, timeout_s=60.0), machine.machine.phase
    spin(executor, lambda: False, timeout_s=0.2)  # let the last messages arrive

    statuses = [s for s in script.rec["status"] if s.weld_id == "weld-0001"]
    phases = [s.phase for s in statuses]
    changes = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert changes == [1, 2, 3, 4]
    final = statuses[-1]
    assert final.plunge_commands_clamped == 1
    assert final.commands_non_finite == 1
    assert final.spindle_commands_clamped == 0
    assert final.job.seam_length_mm == 80.0 and final.job.seed == 11

    # rates in sim time: one ForceTorque (one tick of 1 kHz samples) and one AxisState per tick
    ft, axis, clock = script.rec["ft"], script.rec["axis"], script.rec["clock"]
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in ft])
    assert np.allclose(np.diff(stamps), TICK_S)
    assert all(len(m.axial_force_n) == SAMPLES_PER_TICK and m.sample_period_s == 0.001 for m in ft)
    first = ft[0].first_sequence
    assert [m.first_sequence for m in ft] == list(
        range(first, SAMPLES_PER_TICK * len(ft) + first, SAMPLES_PER_TICK)
    )
    assert len(axis) == len(ft)
    assert np.allclose(np.diff(clock), TICK_S)
    sim_span = stamps[-1] - stamps[0]
    n_temp = sum(len(m.temperature_c) for m in script.rec["temp"])
    assert n_temp == pytest.approx(220 * sim_span, rel=0.03)
    feed = [s for s in statuses if s.phase == WeldStatus.PHASE_FEED]
    feed_span = (feed[-1].header.stamp.sec + feed[-1].header.stamp.nanosec * 1e-9) - (
        feed[0].header.stamp.sec + feed[0].header.stamp.nanosec * 1e-9
    )
    assert len(feed) == pytest.approx(10 * feed_span + 1, abs=2)
    assert max(a.seam_position_mm for a in axis) == pytest.approx(80.0)
    assert diagnostics
    keys = {kv.key for kv in diagnostics[-1].status[0].values}
    assert {"plunge_commands_clamped", "lockstep_timeouts", "phase"} <= keys
