"""Fixtures of the control tests: the TemperatureController in closed loop on the plant, and
a scripted machine node that drives an MPC node over DDS."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from fpj_control.core.reference_plant import TemperaturePlant
from fpj_control.core.temperature_controller import (
    TemperatureController,
    TemperatureControllerConfig,
    TemperatureStepResult,
)
from fpj_control.core.temperature_model import TABLE2_PEHD_6082


def _run_closed_loop(
    *,
    setpoint_c: float = 250.0,
    steps: int = 150,
    c1_factor: float = 1.0,
    feed_rate_mm_min: float = 450.0,
    speed_rpm: float = 500.0,
    torque_nm: float = 25.0,
    config: TemperatureControllerConfig | None = None,
    **plant_kwargs: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[TemperatureStepResult]]:
    """Run ``steps`` controller steps; returns plant T_F, n, applied u per step, results."""
    ctl = TemperatureController(config)
    plant_params = dataclasses.replace(
        TABLE2_PEHD_6082, c1_c_per_w=TABLE2_PEHD_6082.c1_c_per_w * c1_factor
    )
    plant = TemperaturePlant(
        plant_params,
        speed_rpm=speed_rpm,
        temperature_c=22.0,
        torque_nm=torque_nm,
        feed_rate_mm_min=feed_rate_mm_min,
        **plant_kwargs,
    )
    dt = ctl.config.step_s
    samples = plant.advance(0.0, dt)
    temps, speeds, inputs, results = [], [], [], []
    for _ in range(steps):
        res = ctl.make_step(
            plant.t_s,
            temperature=samples.temperature,
            torque=samples.torque,
            speed_rpm=plant.speed_rpm,
            feed_rate_mm_min=feed_rate_mm_min,
            setpoint_c=setpoint_c,
        )
        samples = plant.advance(res.acceleration_rpm_s, dt)
        temps.append(plant.temperature_c)
        speeds.append(plant.speed_rpm)
        inputs.append(res.acceleration_rpm_s)
        results.append(res)
    return np.array(temps), np.array(speeds), np.array(inputs), results


@pytest.fixture
def run_closed_loop():
    """The closed-loop runner (a function: keyword settings -> T_F, n, u, results)."""
    return _run_closed_loop


@dataclasses.dataclass
class ScriptedMachine:
    """A driver node in the machine's place: its publishers and what the MPC node sent."""

    node: Any
    pub: dict[str, Any]
    cmds: list[Any]
    diags: list[Any]
    acks: list[Any]


@pytest.fixture
def scripted_machine(executor: Any, spin: Callable[..., bool]) -> Callable[..., ScriptedMachine]:
    """Attach a driver to an MPC node on ``executor``: the machine's topics (keys ``clock``,
    ``tf``, ``ft``, ``axis``, ``status``, ``sp``), the node's commands, diagnostics and acks."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    from fpj_common import qos, topics
    from fpj_interfaces import msg as msgs

    def attach(
        mpc_node: Any,
        *,
        setpoint_topic: str,
        command_type: type,
        command_topic: str,
        diagnostics_topic: str,
    ) -> ScriptedMachine:
        driver = rclpy.create_node("machine_script", context=executor.context)
        executor.add_node(mpc_node)
        executor.add_node(driver)
        create = driver.create_publisher
        pub = {
            "clock": create(Clock, topics.CLOCK, qos.CLOCK),
            "tf": create(msgs.ToolTemperature, topics.TOOL_TEMPERATURE, qos.SENSOR),
            "ft": create(msgs.ForceTorque, topics.FORCE_TORQUE, qos.SENSOR),
            "axis": create(msgs.AxisState, topics.AXIS_STATE, qos.SENSOR),
            "status": create(msgs.WeldStatus, topics.WELD_STATUS, qos.STATUS),
            "sp": create(msgs.Setpoint, setpoint_topic, qos.COMMAND),
        }
        got = ScriptedMachine(driver, pub, [], [], [])
        driver.create_subscription(command_type, command_topic, got.cmds.append, qos.COMMAND)
        driver.create_subscription(
            msgs.MpcDiagnostics, diagnostics_topic, got.diags.append, qos.DIAGNOSTICS
        )
        driver.create_subscription(
            msgs.LockstepAck, topics.LOCKSTEP_ACK, got.acks.append, qos.LOCKSTEP
        )
        assert spin(
            executor,
            lambda: all(p.get_subscription_count() > 0 for k, p in pub.items() if k != "clock"),
            timeout_s=10.0,
        )
        return got

    return attach
