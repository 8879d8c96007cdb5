"""The graph with every node in its own process, over DDS on localhost (the multi-process tier).

Each node is started the way ``ros2 run`` starts it: the installed executable
``<prefix>/lib/<pkg>/<exe>`` found through the ament index, with ``--ros-args --params-file``.
The test calls StartWeld from its own node, waits for the recorder to close the weld's bag,
checks the bag, then stops every process with SIGINT and expects a clean exit.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

NODES = (
    ("fpj_sim", "machine", "machine"),
    ("fpj_control", "force_mpc", "force_mpc"),
    ("fpj_control", "temperature_mpc", "temperature_mpc"),
    ("fpj_thermal", "tj_estimator", "tj_estimator"),
    ("fpj_recording", "weld_recorder", "weld_recorder"),
)


def _params_file(path: Path, node: str, values: dict[str, Any]) -> Path:
    lines = [f"{node}:", "  ros__parameters:"]
    for key, value in values.items():
        text = f"[{', '.join(value)}]" if isinstance(value, list) else str(value).lower()
        lines.append(f"    {key}: {text if not isinstance(value, str) else repr(value)}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _executable(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / name
    assert os.access(path, os.X_OK), path
    return str(path)


def test_short_weld_with_every_node_in_its_own_process(
    tmp_path: Path, executor: Any, spin: Any
) -> None:
    from rclpy.node import Node

    from fpj_interfaces.msg import WeldJob
    from fpj_interfaces.srv import StartWeld
    from fpj_recording.bag.analysis import load_weld_series, phases_reached
    from fpj_recording.bag.reader import WeldBagReader

    bags = tmp_path / "bags"
    params = {
        "machine": {"clock_mode": "lockstep", "lockstep_timeout_s": 5.0},
        "force_mpc": {"use_sim_time": True},
        "temperature_mpc": {"use_sim_time": True},
        "tj_estimator": {"use_sim_time": True},
        "weld_recorder": {"use_sim_time": True, "output_dir": str(bags), "close_delay_s": 0.5},
    }
    procs = []
    logs = []
    try:
        for package, exe, node in NODES:
            file = _params_file(tmp_path / f"{node}.yaml", node, params[node])
            log = (tmp_path / f"{node}.log").open("w")
            logs.append(log)
            procs.append(
                subprocess.Popen(
                    [_executable(package, exe), "--ros-args", "--params-file", str(file)],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        client_node = Node("multiprocess_test", context=executor.context)
        executor.add_node(client_node)
        client = client_node.create_client(StartWeld, "/fpj/machine/start_weld")
        assert spin(executor, client.service_is_ready, 30.0), "machine service not up"
        # every participant and the recorder must be up before time starts
        assert spin(
            executor,
            lambda: (
                {"force_mpc", "temperature_mpc", "tj_estimator", "weld_recorder"}
                <= set(client_node.get_node_names())
            ),
            30.0,
        )
        time.sleep(2.0)  # the recorder's topic discovery (0.5 s period) and DDS matching
        job = WeldJob(
            material="pehd_6082",
            feed_rate_mm_min=750.0,
            force_setpoint_n=2000.0,
            temperature_setpoint_c=240.0,
            n_start_rpm=500.0,
            seam_length_mm=80.0,
            seed=5,
            temperature_control=True,
            weld_id="multiprocess",
            target_joining_temperature_c=float("nan"),
            target_melt_depth_mm=float("nan"),
        )
        future = client.call_async(StartWeld.Request(job=job))
        assert spin(executor, future.done, 10.0)
        assert future.result().accepted, future.result().reason

        def bag_closed() -> bool:
            return any(
                "fpj.complete: 'true'" in p.read_text() or "fpj.complete: true" in p.read_text()
                for p in bags.glob("*/metadata.yaml")
            )

        assert spin(executor, bag_closed, 120.0), "the weld's bag was not closed"
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        codes = []
        for proc in procs:
            try:
                codes.append(proc.wait(timeout=15))
            except subprocess.TimeoutExpired:
                proc.send_signal(signal.SIGUSR1)  # run_node: its stacks into its log
                time.sleep(1.0)
                proc.kill()
                codes.append("killed")
        for log in logs:
            log.close()
    assert codes == [0] * len(NODES), {
        node: (code, (tmp_path / f"{node}.log").read_text()[-2000:])
        for (_, _, node), code in zip(NODES, codes, strict=True)
        if code != 0
    }
    (bag,) = list(bags.iterdir())
    with WeldBagReader(bag) as reader:
        series = load_weld_series(reader)
        counts = {t.topic: t.count for t in reader.topics.values()}
    assert phases_reached(series)[-4:] == ("PLUNGE", "FEED", "WITHDRAW", "DONE")
    assert series.complete
    for topic in (
        "/fpj/machine/force_torque",
        "/fpj/machine/spindle_command",
        "/fpj/machine/plunge_command",
        "/fpj/control/temperature/diagnostics",
        "/fpj/thermal/estimate",
    ):
        assert counts.get(topic, 0) > 10, (topic, counts)
    for name in ("machine", "weld_recorder"):
        text = (tmp_path / f"{name}.log").read_text()
        assert "Traceback" not in text, text[-2000:]
