"""The in-process graph at its edges (issue 15): unusable output, two welds in one graph."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rclpy")

from fpj_common.jobs import WeldJobSpec  # noqa: E402
from fpj_recording.bag.reader import WeldBagReader  # noqa: E402
from fpj_studies.errors import GraphError  # noqa: E402
from fpj_studies.graph import GraphOptions, InProcessGraph  # noqa: E402

SHORT = {"feed_rate_mm_min": 750.0, "seam_length_mm": 80.0}


def test_second_weld_bag_holds_exactly_what_the_machine_published(tmp_path: Path) -> None:
    with InProcessGraph(GraphOptions(output_dir=tmp_path)) as graph:
        runs = [graph.run_weld(WeldJobSpec(seed=k, **SHORT)) for k in (1, 2)]
    assert runs[1].sim_time_s > 0 and runs[0].weld_id != runs[1].weld_id
    for run in runs:
        assert run.phase == "DONE", run.message
        assert run.bag_path is not None
        with WeldBagReader(run.bag_path) as reader:
            recorded = {t.topic: t.count for t in reader.topics.values()}
            axes = [reader.decode(m) for m in reader.messages(["/fpj/machine/axis_state"])]
        # the weld's own ticks only: no AxisState of the machine at rest before the weld
        assert axes[0].phase == 1 and axes[0].weld_id == run.weld_id, run.weld_id
        for topic, count in run.published.items():
            assert recorded[topic] == count, (run.weld_id, topic)


def test_graph_never_waits_for_a_bag_the_recorder_cannot_write(tmp_path: Path) -> None:
    bags = tmp_path / "bags"
    with InProcessGraph(GraphOptions(output_dir=bags, weld_timeout_s=120.0)) as graph:
        bags.write_text("x")  # the folder became unusable after the check
        t0 = time.monotonic()
        with pytest.raises(GraphError, match=r"ran but its bag is not_recorded: cannot create"):
            graph.run_weld(WeldJobSpec(seed=1, **SHORT))
        assert time.monotonic() - t0 < 60.0


def test_graph_refuses_an_unusable_output_folder_before_any_node(tmp_path: Path) -> None:
    with pytest.raises(GraphError, match=r"^output folder /proc/x cannot be created"):
        InProcessGraph(GraphOptions(output_dir=Path("/proc/x")))


@pytest.mark.parametrize(
    "args",
    [
        ["--output", "/proc/x"],
        ["--output", "FILE"],
        ["--seed", "-1"],
        ["--seed", "99999999999"],
        ["--realtime", "--rtf", "0"],
        ["--rtf", "-1"],
        ["--rtf", "inf"],
        ["--rtf", "1000"],
        ["--rtf", "0.001"],
        ["--feed-rate", "nan"],
        ["--force", "inf"],
        ["--feed-start-band", "-1"],
        ["--feed-start-band", "500"],
        ["--feed-start-band", "nan"],
    ],
)
def test_fpj_weld_bad_options_one_line_no_weld(tmp_path: Path, args: list[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    args = [str(blocker) if a == "FILE" else a for a in args]
    t0 = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "fpj_studies.weld_main", "--seam-length", "100", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=tmp_path,
    )
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1, result.stderr
    assert errors[0].startswith("fpj-weld: error: "), errors[0]
    assert "Traceback" not in result.stderr
    assert "t=" not in result.stdout  # no weld ran
    assert time.monotonic() - t0 < 60.0


@pytest.mark.parametrize("tool", ["sysid", "campaign", "faults"])
@pytest.mark.parametrize("where", ["/proc/x", "FILE"])
def test_runners_check_the_output_folder_before_the_first_weld(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], tool: str, where: str
) -> None:
    from fpj_studies import campaign
    from fpj_studies.faults import cli as faults_cli
    from fpj_tools import sysid_main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = str(blocker) if where == "FILE" else where
    main, argv = {
        "sysid": (sysid_main.main, ["run", out, "--sets", "PS1"]),
        "campaign": (campaign.main, ["--tables", "4", "--output", out]),
        "faults": (faults_cli.main, ["--case", "dropout-1s", "--output", out]),
    }[tool]
    t0 = time.monotonic()
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert f"error: output folder {out}" in lines[0], lines[0]
    assert time.monotonic() - t0 < 10.0
