"""The whole graph in one process: a full weld meets its goals; lock-step is deterministic."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("inprocess_weld", HERE / "inprocess_weld.py")
assert _spec and _spec.loader
inprocess_weld = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(inprocess_weld)


@pytest.fixture(scope="module")
def fig7_weld(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    """The Fig. 7 weld through the in-process graph, once for this module."""
    out = tmp_path_factory.mktemp("fig7")
    return inprocess_weld.run_and_check(out), out


def test_full_weld_in_one_process_meets_every_goal(fig7_weld: tuple[dict, Path]) -> None:
    checks, _ = fig7_weld
    failed = {name: c.detail for name, c in checks.items() if not c.ok}
    assert not failed, failed
    assert {"temperature", "force", "sigma_force", "clamps", "phases", "recorded"} <= set(checks)


def test_recorded_weld_decodes_with_the_independent_mcap_readers(
    fig7_weld: tuple[dict, Path],
) -> None:
    """Every message of the real recorder's MCAP decodes with mcap + mcap_ros2, same content."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from fpj_recording.bag.reader import WeldBagReader

    _, out = fig7_weld
    (bag,) = (p for p in out.rglob("metadata.yaml"))
    (mcap_file,) = bag.parent.glob("*.mcap")
    counts: dict[str, int] = {}
    forces = []
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/fpj/machine/force_torque":
                forces.extend(msg.axial_force_n)
    with WeldBagReader(bag.parent) as ours:
        assert counts == {t.topic: t.count for t in ours.topics.values()}
        ours_forces = [
            x
            for m in ours.messages(["/fpj/machine/force_torque"])
            for x in ours.decode(m).axial_force_n
        ]
    assert len(forces) > 10_000
    assert np.array_equal(np.asarray(forces), np.asarray(ours_forces))


def _short_weld_series(tmp_path: Path, executor: str) -> object:
    from fpj_common.jobs import WeldJobSpec
    from fpj_recording.bag.analysis import load_weld_series
    from fpj_recording.bag.reader import WeldBagReader
    from fpj_studies.graph import GraphOptions, InProcessGraph

    job = WeldJobSpec(feed_rate_mm_min=750.0, seam_length_mm=80.0, seed=3, weld_id="short")
    options = GraphOptions(
        output_dir=tmp_path / executor, executor=executor, machine={"plant_model": "ideal"}
    )
    with InProcessGraph(options) as graph:
        run = graph.run_weld(job)
    assert run.phase == "DONE", run.message
    with WeldBagReader(run.bag_path) as reader:
        return load_weld_series(reader)


def test_lockstep_weld_is_identical_on_both_executors(tmp_path: Path) -> None:
    """Same seed -> the same samples, commands and estimates, whichever executor spins."""
    a = _short_weld_series(tmp_path, "events")
    b = _short_weld_series(tmp_path, "single")
    for name in (
        "tool_temperature_c",
        "axial_force_n",
        "torque_nm",
        "spindle_speed_rpm",
        "plunge_depth_mm",
        "seam_position_mm",
        "joining_temperature_c",
    ):
        x, y = getattr(a, name), getattr(b, name)
        assert x.size > 50, name
        np.testing.assert_array_equal(x, y, err_msg=name)
