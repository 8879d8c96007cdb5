"""Bad input at the nodes' edges (issue 15): refusals in one line, a recorder that never dies."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
if not hasattr(pytest.importorskip("fpj_interfaces.msg"), "WeldStatus"):
    pytest.skip("fpj_interfaces not built: source scripts/env.sh", allow_module_level=True)

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from fpj_common import qos, topics  # noqa: E402
from fpj_interfaces.msg import WeldJob, WeldStatus  # noqa: E402
from fpj_recording.bag.errors import BagConfigError  # noqa: E402
from fpj_recording.bag.reader import WeldBagReader  # noqa: E402
from fpj_recording.weld_recorder_node import WeldRecorder, bag_state_from_msg  # noqa: E402
from fpj_sim.errors import ConfigError  # noqa: E402
from fpj_sim.machine_node import MachineNode  # noqa: E402


def _executable(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / name
    assert os.access(path, os.X_OK), path
    return str(path)


def _status(weld_id: str, phase: int) -> WeldStatus:
    return WeldStatus(weld_id=weld_id, phase=phase, job=WeldJob(weld_id=weld_id))


def test_recorder_goes_on_after_a_weld_it_cannot_name(
    ros_context: Any, executor: Any, spin: Any, make_recorder: Any, tmp_path: Path
) -> None:
    recorder = make_recorder(tmp_path, close_delay_s=0.0)
    script = rclpy.create_node("bad_id_script", context=ros_context)
    executor.add_node(script)
    reports: list[Any] = []
    script.create_subscription(
        DiagnosticArray,
        topics.RECORDER_DIAGNOSTICS,
        lambda m: reports.append(bag_state_from_msg(m)),
        qos.DIAGNOSTICS,
    )
    pub = script.create_publisher(WeldStatus, topics.WELD_STATUS, qos.STATUS)
    assert spin(executor, lambda: pub.get_subscription_count() >= 1)
    long_id = "x" * 300
    for phase in (WeldStatus.PHASE_PLUNGE, WeldStatus.PHASE_FEED, WeldStatus.PHASE_DONE):
        pub.publish(_status(long_id, phase))
    for phase in (WeldStatus.PHASE_PLUNGE, WeldStatus.PHASE_FEED, WeldStatus.PHASE_DONE):
        pub.publish(_status("good", phase))
    assert spin(executor, lambda: len(recorder.closed_bags) == 1, timeout_s=10.0)
    assert spin(executor, lambda: len(reports) >= 3)
    assert [(r.weld_id, r.state) for r in reports] == [
        (long_id, "not_recorded"),
        ("good", "recording"),
        ("good", "closed"),
    ]
    assert "File name too long" in reports[0].reason
    with WeldBagReader(Path(recorder.closed_bags[0])) as reader:
        assert reader.weld_id == "good"
        assert reader.topics[topics.WELD_STATUS].count == 3


def test_recorder_refuses_an_unusable_output_dir_at_start_and_live(
    ros_context: Any, tmp_path: Path
) -> None:
    with pytest.raises(BagConfigError, match=r"output folder /proc/x cannot be created"):
        WeldRecorder(
            context=ros_context, parameter_overrides=[Parameter("output_dir", value="/proc/x")]
        )
    recorder = WeldRecorder(
        context=ros_context, parameter_overrides=[Parameter("output_dir", value=str(tmp_path))]
    )
    try:
        blocker = tmp_path / "file"
        blocker.write_text("x")
        for bad in ("/proc/x", str(blocker)):
            (result,) = recorder.set_parameters([Parameter("output_dir", value=bad)])
            assert not result.successful
            assert result.reason.startswith(f"output folder {bad} ")
        assert recorder.recording.config.output_dir == tmp_path
        (ok,) = recorder.set_parameters([Parameter("output_dir", value=str(tmp_path / "b"))])
        assert ok.successful
    finally:
        recorder.destroy_node()


def test_machine_refuses_sim_time_at_start_and_live(ros_context: Any) -> None:
    with pytest.raises(ConfigError, match="use_sim_time must stay false: the machine owns"):
        MachineNode(
            context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)]
        )
    machine = MachineNode(context=ros_context)
    try:
        (result,) = machine.set_parameters([Parameter("use_sim_time", value=True)])
        assert not result.successful
        assert "the machine owns /clock" in result.reason
        assert machine.get_parameter("use_sim_time").value is False
        assert not machine.get_clock().ros_time_is_active
    finally:
        machine.destroy_node()


@pytest.mark.parametrize(
    ("package", "exe", "args", "reason"),
    [
        (
            "fpj_recording",
            "weld_recorder",
            ["-p", "include:=[]"],
            "weld_recorder: error: parameter include needs a value like ['/fpj/**']",
        ),
        (
            "fpj_recording",
            "weld_recorder",
            ["-p", "output_dir:=/proc/x"],
            "weld_recorder: error: output folder /proc/x cannot be created",
        ),
        (
            "fpj_sim",
            "machine",
            ["-p", "use_sim_time:=true"],
            "machine: error: use_sim_time must stay false",
        ),
        (
            "fpj_sim",
            "machine",
            ["-p", "clock_mode:=fast"],
            "machine: error: ",
        ),
        (
            "fpj_control",
            "force_mpc",
            ["-p", "control_horizon:=20"],
            "force_mpc: error: control_horizon n_c must be in [1, n_p=12], got 20",
        ),
    ],
)
def test_a_refused_node_prints_its_reason_alone(
    package: str, exe: str, args: list[str], reason: str
) -> None:
    result = subprocess.run(
        [_executable(package, exe), "--ros-args", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(reason), lines[0]
    assert "Traceback" not in result.stderr + result.stdout
