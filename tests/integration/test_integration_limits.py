"""One T_F limit on every path, through the real graph (issue 14).

Job: a T_set above the material's range and an unreachable melt target are refused (the main
job's command line). Feed-forward: an unreachable target clamps and is flagged in the estimate,
the set-point, WeldStatus and ``fpj-bag report``. Topic: a 1000 °C set-point is clamped with the
reason. And welds at the top of each material's set-point range: no T_F sample (1 kHz
thermocouple, TMS) above the material's T_F limit.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

pytest.importorskip("rclpy")

from fpj_common import topics  # noqa: E402
from fpj_common.jobs import WeldJobSpec  # noqa: E402
from fpj_common.materials import COMBINATIONS  # noqa: E402
from fpj_control.core.temperature_model import default_model_path  # noqa: E402
from fpj_recording.bag.analysis import load_weld_series, weld_report  # noqa: E402
from fpj_recording.bag.reader import WeldBagReader  # noqa: E402
from fpj_studies.faults import get_case, run_case  # noqa: E402
from fpj_studies.graph import GraphOptions, InProcessGraph  # noqa: E402

#: the goals and limits here were sized on the ideal plant (eq. (7)): on the physical plant
#: our profile misses them (docs/sim.md, README), so these plumbing tests select it explicitly
IDEAL_PLANT = {"plant_model": "ideal"}
#: the ideal plant's own model (Table 2) for our profile's temperature MPC: the shipped
#: slow-mode file belongs to the physical plant, and on the ideal plant it overshoots the top
#: of the range past the T_F limit (docs/control.md, "The slow mode")
IDEAL_PLANT_MODEL = {"model_path": str(default_model_path(slow_mode=False))}


def _weld_cli(*args: str, output: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "fpj_studies.weld_main", "--quiet", "--output", str(output)]
    return subprocess.run(
        [*cmd, *args], capture_output=True, text=True, timeout=600, env=dict(os.environ)
    )


def test_main_job_rejects_the_unreachable_melt_target_and_runs_a_reachable_one(
    tmp_path: Path,
) -> None:
    """``weld.sh --material pehd_6082 --feed-rate 525 --target-melt-depth 0.6``: refused."""
    common = ("--material", "pehd_6082", "--feed-rate", "525", "--seam-length", "100")
    refused = _weld_cli(*common, "--target-melt-depth", "0.6", output=tmp_path / "a")
    assert refused.returncode == 2, refused.stdout + refused.stderr
    error = [line for line in refused.stderr.splitlines() if line.startswith("fpj-weld: error")]
    assert len(error) == 1 and "Traceback" not in refused.stderr
    assert "melt-depth target 0.6 mm unreachable at 525 mm/min: it needs T_F 31" in error[0]
    assert "highest set-point 275 degC (T_F limit 290 degC" in error[0]
    assert not (tmp_path / "a" / "bags").exists() or not any((tmp_path / "a" / "bags").iterdir())

    lower = _weld_cli(*common, "--target-melt-depth", "0.45", output=tmp_path / "b")
    assert lower.returncode == 0, lower.stdout + lower.stderr
    (bag,) = (tmp_path / "b" / "bags").iterdir()
    with WeldBagReader(bag) as reader:
        report = weld_report(load_weld_series(reader))
    assert report.final_phase == "DONE" and not report.target_unreachable
    assert report.tool_temperature_max_c <= 290.0
    assert report.temperature_setpoint_c < 275.0  # the feed-forward's own set-point


def test_unreachable_target_in_a_weld_is_clamped_flagged_and_reported(tmp_path: Path) -> None:
    """A tj_estimator target StartWeld never saw: clamped to 275 °C, flagged everywhere."""
    options = GraphOptions(
        output_dir=tmp_path,
        tj_estimator={"target_melt_depth_mm": 0.6},
        machine=IDEAL_PLANT,
        temperature_mpc=IDEAL_PLANT_MODEL,
    )
    with InProcessGraph(options) as graph:
        run = graph.run_weld(WeldJobSpec(feed_rate_mm_min=525.0, seam_length_mm=100.0, seed=2))
        thermocouple_max = graph.machine.machine.weld_max_thermocouple_c
    assert run.phase == "DONE" and run.bag_path is not None
    with WeldBagReader(run.bag_path) as reader:
        estimates = [m for _, m in reader.decoded(topics.THERMAL_ESTIMATE)]
        setpoints = [m for _, m in reader.decoded(topics.TEMPERATURE_SETPOINT)]
        statuses = [m for _, m in reader.decoded(topics.WELD_STATUS)]
        report = weld_report(load_weld_series(reader))
    flagged = [e for e in estimates if e.target_unreachable]
    assert flagged and all("target unreachable" in e.flag for e in flagged)
    assert setpoints and all(s.value == 275.0 and s.clamp_reason for s in setpoints)
    assert statuses[-1].setpoints_clamped >= len(setpoints) - 2
    assert any("target unreachable" in s.message for s in statuses)
    assert report.target_unreachable and "target unreachable" in report.notes
    assert report.tool_temperature_max_c <= 290.0 and thermocouple_max <= 290.0
    cli = subprocess.run(
        [sys.executable, "-m", "fpj_tools.cli", "report", str(run.bag_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert cli.returncode == 0, cli.stderr
    assert "target unreachable" in cli.stdout
    assert "melt_layer_thickness target 0.6 mm is above the reachable range" in cli.stdout


def test_topic_setpoint_1000c_is_clamped_with_the_reason(tmp_path: Path) -> None:
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    case = get_case("tset-topic-1000c")
    case = dataclasses.replace(case, machine=(*case.machine, ("plant_model", "ideal")))
    result = run_case(case, tmp_path, domain_id=domain, seam_length_mm=100.0)
    assert result.ok, (result.failures, result.details)
    with WeldBagReader(Path(result.bags[0])) as reader:
        diags = [m for _, m in reader.decoded(topics.TEMPERATURE_MPC_DIAGNOSTICS)]
        statuses = [m for _, m in reader.decoded(topics.WELD_STATUS)]
        series = load_weld_series(reader)
    clamped = [d for d in diags if d.setpoint_clamp_reason]
    assert clamped and all(d.setpoint == 275.0 and d.output_limit == 290.0 for d in clamped)
    assert "1000" in clamped[0].setpoint_clamp_reason
    assert statuses[-1].setpoints_clamped >= 1
    assert any("clamped to 275" in s.message for s in statuses)
    assert np.nanmax(series.tool_temperature_c) <= 290.0


#: per material the feed rate of tests/integration/top_of_range.py with the highest T_F
#: peak on the physical plant (docs/control.md, "T_F limit"), and the seeds run: of that
#: study's five, 1 has the hottest sample on PPS-CF / 2024 (the paper profile at 450 mm/min:
#: 410.2 degC TMS, over the limit, without the model-free T_F guard; 408.4 with it), and both
#: reach the top of the range on every material and profile
WORST_FEED_RATE_MM_MIN = {"pehd_6082": 450.0, "pa6gf30_6082": 225.0, "ppscf_2024": 450.0}
TOP_SEEDS = (1, 5)


@pytest.mark.parametrize("profile", ["fpj", "paper"])
def test_welds_at_the_top_of_each_materials_range_stay_below_the_limit(
    tmp_path: Path, profile: str
) -> None:
    """T_set = the highest set-point, the default (physical) plant: every T_F sample <= limit.

    The plant's seeded friction variation drives T_F several K above T_set; the set-point
    range leaves room for it below the limit (``SETPOINT_MARGIN_K``), for both profiles.
    """
    sys.path.insert(0, str(Path(__file__).parent))
    from top_of_range import top_of_range_weld

    assert sorted(WORST_FEED_RATE_MM_MIN) == sorted(COMBINATIONS)
    options = GraphOptions(output_dir=tmp_path, controller_profile=profile)
    with InProcessGraph(options) as graph:
        for name, v in sorted(WORST_FEED_RATE_MM_MIN.items()):
            for seed in TOP_SEEDS:
                w = top_of_range_weld(graph, name, v, seed=seed)
                assert w.phase == "DONE"
                assert w.tms_max_c <= w.limit_c, w
                assert w.thermocouple_max_c <= w.limit_c, w
                assert w.tms_max_c > w.setpoint_c - 1.0  # the weld did reach the top of the range
                if (profile, name, seed) == ("paper", "ppscf_2024", 1):
                    # the case over the limit without the model-free guard: it acted, and the
                    # bag says so (MpcDiagnostics.output_guard_reason)
                    assert w.guarded_steps > 0, w
