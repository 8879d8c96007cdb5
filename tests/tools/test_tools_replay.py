"""``fpj-replay``: the deployable nodes re-run open-loop on a recorded weld, and its diff.

A short weld is recorded once through the in-process graph (the machine is only the test's
data source; fpj-replay itself never imports fpj_sim). Replaying the unchanged nodes gives
their recorded outputs back bit for bit (tolerance 0); a changed parameter is reported as a
difference; a bag written by plain ``rosbags`` (not by fpj) replays; bad input gives one line.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fpj_common import topics
from fpj_recording.bag.analysis import load_weld_series
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.replay import build_plan, diff_outputs, parse_nodes
from fpj_recording.bag.typestore import WELD_TOPIC_TYPES, fpj_typestore

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SENSORS = (topics.FORCE_TORQUE, topics.TOOL_TEMPERATURE, topics.AXIS_STATE, topics.WELD_STATUS)


@pytest.fixture(scope="module")
def recorded_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short lock-step weld (80 mm at 750 mm/min) recorded by weld_recorder."""
    from fpj_common.jobs import WeldJobSpec
    from fpj_studies.graph import GraphOptions, InProcessGraph

    out = tmp_path_factory.mktemp("recorded")
    job = WeldJobSpec(
        material="pehd_6082",
        feed_rate_mm_min=750.0,
        force_setpoint_n=2000.0,
        temperature_setpoint_c=240.0,
        n_start_rpm=500.0,
        seam_length_mm=80.0,
        seed=3,
    )
    with InProcessGraph(GraphOptions(output_dir=out)) as graph:
        run = graph.run_weld(job)
    assert run.phase == "DONE" and run.bag_path is not None
    return run.bag_path


def _replay(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    from fpj_tools.replay_main import main

    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_unchanged_nodes_reproduce_the_recorded_outputs_exactly(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "replayed"
    code, stdout, stderr = _replay(
        capsys, str(recorded_bag), "--nodes", "tj_estimator,temperature_mpc", "-o", str(out)
    )
    assert code == 0, stdout + stderr
    for topic in (topics.THERMAL_ESTIMATE, topics.SPINDLE_COMMAND):
        assert f"{topic}: identical within 0," in stdout
    # the new bag holds the replayed outputs with the recorded inputs: a full weld bag
    with WeldBagReader(recorded_bag) as old, WeldBagReader(out) as new:
        for topic in (topics.THERMAL_ESTIMATE, topics.SPINDLE_COMMAND, topics.AXIS_STATE):
            assert new.topics[topic].count == old.topics[topic].count > 0
        a, b = load_weld_series(old), load_weld_series(new)
    assert a.joining_temperature_c.size > 50
    assert np.array_equal(a.joining_temperature_c, b.joining_temperature_c, equal_nan=True)
    assert np.array_equal(a.melt_layer_thickness_mm, b.melt_layer_thickness_mm, equal_nan=True)


def test_force_mpc_replays_exactly_too(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, stdout, stderr = _replay(
        capsys, str(recorded_bag), "--nodes", "force_mpc", "-o", str(tmp_path / "f")
    )
    assert code == 0, stdout + stderr
    assert f"{topics.PLUNGE_COMMAND}: identical within 0," in stdout
    assert f"{topics.FORCE_MPC_DIAGNOSTICS}: identical within 0," in stdout


def test_a_changed_parameter_is_reported_as_a_difference(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, stdout, _ = _replay(
        capsys,
        str(recorded_bag),
        "--nodes",
        "tj_estimator,temperature_mpc",
        "--param",
        "temperature_mpc:temperature_weight:=0.03",
        "-o",
        str(tmp_path / "changed"),
    )
    assert code == 1
    assert f"{topics.SPINDLE_COMMAND}: DIFFERS" in stdout
    assert "acceleration_rpm_s" in stdout
    assert f"{topics.THERMAL_ESTIMATE}: identical within 0," in stdout  # open loop: T_J same


def _plain_rosbags_copy(source: Path, dest: Path, wanted: tuple[str, ...]) -> Path:
    """``wanted`` topics of ``source`` rewritten by plain rosbags: log time = header stamp."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from fpj_recording.bag.recording import header_stamp_ns

    store = fpj_typestore()
    with (
        WeldBagReader(source) as reader,
        Writer(dest, version=9, storage_plugin=StoragePlugin.MCAP) as writer,
    ):
        conns = {t: writer.add_connection(t, WELD_TOPIC_TYPES[t], typestore=store) for t in wanted}
        rows = [(m.topic, header_stamp_ns(m.data), m.data) for m in reader.messages(wanted)]
        for topic, stamp, data in sorted(rows, key=lambda r: r[1]):
            writer.write(conns[topic], stamp, data)
    return dest


def test_a_bag_written_by_plain_rosbags_replays(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plain = _plain_rosbags_copy(
        recorded_bag, tmp_path / "plain", (*SENSORS, topics.THERMAL_ESTIMATE)
    )
    with WeldBagReader(plain) as reader:
        assert not reader.weld_id and reader.job is None  # no fpj metadata at all
    code, stdout, stderr = _replay(
        capsys, str(plain), "--nodes", "tj_estimator", "-o", str(tmp_path / "out")
    )
    assert code in (0, 1), stderr
    line = next(x for x in stdout.splitlines() if x.startswith(topics.THERMAL_ESTIMATE))
    with WeldBagReader(recorded_bag) as reader:
        recorded = reader.topics[topics.THERMAL_ESTIMATE].count
    assert f"{recorded} paired ({recorded} recorded, {recorded} replayed)" in line
    # without the recorder's log times a TMS block is fed at the tick its last sample was
    # measured in, not the one it arrived in: T_J stays within a few hundredths of a kelvin
    store = fpj_typestore()
    with WeldBagReader(plain) as a, WeldBagReader(tmp_path / "out") as b:
        old = [(s, store.deserialize_cdr(m.data, m.msgtype)) for s, m in _stamped(a)]
        new = [(s, store.deserialize_cdr(m.data, m.msgtype)) for s, m in _stamped(b)]
    (diff,) = diff_outputs({topics.THERMAL_ESTIMATE: old}, {topics.THERMAL_ESTIMATE: new})
    tj = next(f for f in diff.fields if f.field == "joining_temperature_c")
    assert tj.max_abs < 0.5, tj


def _stamped(reader: WeldBagReader) -> list[tuple[int, object]]:
    from fpj_recording.bag.recording import header_stamp_ns

    return [(header_stamp_ns(m.data), m) for m in reader.messages([topics.THERMAL_ESTIMATE])]


def test_the_plan_groups_a_recorder_bag_by_machine_tick(recorded_bag: Path) -> None:
    with WeldBagReader(recorded_bag) as reader:
        plan = build_plan(reader, parse_nodes("tj_estimator"))
    assert math.isclose(plan.tick_s, 0.05)
    # one AxisState per tick, the tick's TMS blocks before it, every input exactly once
    assert all(sum(m.topic == topics.AXIS_STATE for m in t.messages) == 1 for t in plan.ticks)
    with WeldBagReader(recorded_bag) as reader:
        inputs = sum(reader.topics[t].count for t in plan.inputs)
    assert plan.message_count == inputs
    assert set(plan.recorded_outputs) == {topics.THERMAL_ESTIMATE}


# -- bad input --------------------------------------------------------------------------
def _one_line_error(code: int, stderr: str) -> str:
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fpj-replay: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def test_missing_topics_are_one_line_errors(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = _plain_rosbags_copy(
        recorded_bag, tmp_path / "no_tms", (topics.AXIS_STATE, topics.WELD_STATUS)
    )
    code, _, stderr = _replay(
        capsys, str(bag), "--nodes", "tj_estimator", "-o", str(tmp_path / "o")
    )
    assert topics.TOOL_TEMPERATURE in _one_line_error(code, stderr)


def test_a_truncated_bag_is_a_one_line_error(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "cut"
    shutil.copytree(recorded_bag, bag)
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    code, _, stderr = _replay(capsys, str(bag), "-o", str(tmp_path / "o"))
    assert "truncated" in _one_line_error(code, stderr)


def test_unknown_and_wrong_types_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = fpj_typestore()
    bag = tmp_path / "wrong"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(topics.AXIS_STATE, "std_msgs/msg/String", typestore=store)
        msg = store.types["std_msgs/msg/String"](data="x")
        writer.write(conn, 1, store.serialize_cdr(msg, "std_msgs/msg/String"))
    code, _, stderr = _replay(capsys, str(bag), "-o", str(tmp_path / "o"))
    assert "expected fpj_interfaces/msg/AxisState" in _one_line_error(code, stderr)
    unknown = tmp_path / "unknown"
    with Writer(unknown, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection(
            topics.AXIS_STATE, "acme_msgs/msg/Axis", msgdef="", rihs01="RIHS01_" + "0" * 64
        )
    code, _, stderr = _replay(capsys, str(unknown), "-o", str(tmp_path / "o2"))
    assert "unknown message type" in _one_line_error(code, stderr)


def test_bad_options_are_one_line_errors(
    recorded_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = (
        ("--nodes", "machine"),
        ("--param", "temperature_mpc:step_s:=0.1"),  # not replayed (default tj_estimator)
        ("--param", "tj_estimator:update_period_s:=-1"),  # the node refuses it
        ("--param", "tj_estimator:update_period_s:=fast"),  # wrong type
        ("--param", "tj_estimator:no_such_parameter:=1"),
        ("--param", "tj_estimator:=1"),
        ("--nodes", "tj_estimator", "--tolerance", "-1"),
    )
    for extra in cases:
        code, _, stderr = _replay(capsys, str(recorded_bag), *extra, "-o", str(tmp_path / "x"))
        _one_line_error(code, stderr)
    code, _, stderr = _replay(capsys, str(tmp_path / "nope"), "-o", str(tmp_path / "y"))
    assert "no such bag" in _one_line_error(code, stderr)


def test_fpj_replay_resolves_like_ros2_run_and_imports_no_fpj_sim() -> None:
    from ament_index_python.packages import get_package_prefix

    exe = Path(get_package_prefix("fpj_tools")) / "lib" / "fpj_tools" / "fpj-replay"
    assert exe.is_file()
    probe = (
        "import sys, fpj_tools.replay_main as m, fpj_recording.bag.replay;"
        "from fpj_tools.replay_main import _node_type;"
        "[_node_type(n) for n in ('tj_estimator','temperature_mpc','force_mpc')];"
        "sys.exit(1 if any(k.startswith('fpj_sim') for k in sys.modules) else 0)"
    )
    assert (
        subprocess.run([shutil.which("python3") or "python3", "-c", probe], check=False).returncode
        == 0
    )


def test_feedforward_setpoints_replay_exactly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With a T_J target the estimator feeds set-points to the temperature MPC: replayed
    together, or the MPC alone on the recorded set-points, the outputs are the recorded ones."""
    from fpj_common.jobs import WeldJobSpec
    from fpj_studies.graph import GraphOptions, InProcessGraph

    job = WeldJobSpec(
        material="pehd_6082",
        feed_rate_mm_min=750.0,
        force_setpoint_n=2000.0,
        temperature_setpoint_c=240.0,
        n_start_rpm=500.0,
        seam_length_mm=80.0,
        seed=5,
        target_joining_temperature_c=235.0,
    )
    with capsys.disabled(), InProcessGraph(GraphOptions(output_dir=tmp_path / "bags")) as graph:
        run = graph.run_weld(job)  # the events executor needs the real stderr (faulthandler)
    assert run.bag_path is not None
    for i, nodes in enumerate(("tj_estimator,temperature_mpc", "temperature_mpc")):
        code, stdout, stderr = _replay(
            capsys, str(run.bag_path), "--nodes", nodes, "-o", str(tmp_path / f"r{i}")
        )
        assert code == 0, stdout + stderr
        assert f"{topics.SPINDLE_COMMAND}: identical within 0," in stdout
        if i == 0:  # the feed-forward set-points were recorded and are reproduced
            line = next(
                x for x in stdout.splitlines() if x.startswith(topics.TEMPERATURE_SETPOINT)
            )
            assert "identical within 0," in line and " 0 paired" not in line
