"""The controller profile on every tool; the campaign's per-profile CSV and side-by-side table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from fpj_studies import campaign, weld_main
from fpj_studies.campaign import CampaignRow, RowResult, campaign_rows
from fpj_studies.faults import cli as faults_cli
from fpj_studies.uncertainty import default_model_path
from fpj_tools import sysid_main

#: the columns issue 16 asks of campaign.csv
REQUIRED_COLUMNS = (
    "table",
    "material",
    "feed_rate_mm_min",
    "temperature_setpoint_c",
    "profile",
    "mean_tf_c",
    "sigma_tf_c",
    "mean_fa_n",
    "sigma_fa_n",
    "paper_mean_tf_c",
    "paper_sigma_tf_c",
    "paper_mean_fa_n",
    "paper_sigma_fa_n",
    "phase",
    "max_tf_c",
    "sigma_tf_1s_c",
)


@pytest.mark.parametrize(
    "parser", [weld_main.build_parser, sysid_main.build_parser, faults_cli.build_parser]
)
def test_weld_and_sysid_take_the_profile(parser, capsys) -> None:
    head = ["run", "out"] if parser is sysid_main.build_parser else []
    assert parser().parse_args(head).controller_profile == "fpj"
    args = parser().parse_args([*head, "--controller-profile", "paper"])
    assert args.controller_profile == "paper"
    with pytest.raises(SystemExit) as exc:
        parser().parse_args([*head, "--controller-profile", "matlab"])
    assert exc.value.code == 2
    assert "invalid choice: 'matlab'" in capsys.readouterr().err


def test_weld_script_passes_the_profile_through() -> None:
    script = (Path(__file__).resolve().parents[2] / "scripts" / "weld.sh").read_text()
    assert 'exec fpj-weld "$@"' in script  # --controller-profile reaches fpj-weld as it is


def test_graph_options_validate_the_profile() -> None:
    from fpj_studies.errors import GraphError
    from fpj_studies.graph import GraphOptions

    assert GraphOptions(output_dir=Path("x")).controller_profile == "fpj"
    assert GraphOptions(output_dir=Path("x"), controller_profile="paper")
    with pytest.raises(GraphError, match="controller_profile must be fpj or paper"):
        GraphOptions(output_dir=Path("x"), controller_profile="matlab")


def test_graph_gives_the_machine_each_profiles_start_sequence() -> None:
    from fpj_studies.graph import GraphOptions, machine_parameters

    def band(**kw: object) -> object:
        return machine_parameters(GraphOptions(output_dir=Path("x"), **kw))["feed_start_band_k"]

    assert band() == band(controller_profile="fpj") == 50.0
    assert band(controller_profile="paper") == 0.0
    assert band(controller_profile="paper", machine={"feed_start_band_k": 30.0}) == 30.0


@pytest.mark.parametrize(
    ("args", "band_k"),
    [
        ([], 50.0),
        (["--controller-profile", "paper"], 0.0),
        (["--feed-start-band", "0"], 0.0),
        (["--controller-profile", "paper", "--feed-start-band", "30"], 30.0),
    ],
)
def test_weld_gives_the_machine_its_feed_start_band(args: list[str], band_k: float) -> None:
    from fpj_studies.graph import machine_parameters

    options = weld_main.graph_options(weld_main.build_parser().parse_args(args), Path("x"))
    assert machine_parameters(options)["feed_start_band_k"] == band_k


def test_campaign_profiles_option(tmp_path: Path, capsys) -> None:
    args = campaign.build_parser().parse_args([])
    assert args.profiles == "paper,fpj"
    code = campaign.main(["--profiles", "paper,matlab", "--output", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "unknown profiles ['matlab']" in err[0]


def _result(row: CampaignRow, profile: str, *, t: float, t_std: float, f_std: float) -> RowResult:
    return RowResult(
        row=row,
        profile=profile,
        phase="DONE",
        message="",
        tool_temperature_c=t,
        tool_temperature_std_c=t_std,
        tool_temperature_1s_std_c=0.8 * t_std,
        max_tool_temperature_c=t + 5.0,
        axial_force_n=row.force_setpoint_n,
        axial_force_std_n=f_std,
        axial_force_revolution_std_n=1.0,
        joining_temperature_c=math.nan,
        melt_layer_thickness_mm=0.4,
        clamps=0,
        wall_time_s=1.0,
        bag=f"bags/{profile}/{row.name}",
        goals={"temperature": True},
    )


def test_campaign_csv_has_one_line_per_row_and_profile(tmp_path: Path) -> None:
    rows = campaign_rows()
    assert len(rows) == 32
    results = []
    for row in rows:
        setpoint = row.temperature_setpoint_c
        results.append(
            _result(
                row,
                "paper",
                t=setpoint + 3.0,
                t_std=row.paper_tool_temperature_std_c,
                f_std=row.paper_axial_force_std_n,
            )
        )
        results.append(_result(row, "fpj", t=setpoint + 0.5, t_std=0.5, f_std=240.0))
    md, csv_path = campaign.write_tables(results, tmp_path)
    with csv_path.open(newline="", encoding="utf-8") as f:
        lines = list(csv.DictReader(f))
    assert set(REQUIRED_COLUMNS) <= set(lines[0])
    assert len(lines) == 64
    key = ("table", "material", "feed_rate_mm_min", "temperature_setpoint_c", "profile")
    keys = {tuple(r[k] for k in key) for r in lines}
    assert len(keys) == 64
    assert {r["profile"] for r in lines} == {"paper", "fpj"}
    first = lines[0]
    assert first["profile"] == "paper" and first["paper_sigma_tf_c"] == "0.86"
    assert float(first["mean_tf_c"]) == pytest.approx(223.0)
    assert float(first["sigma_tf_1s_c"]) == pytest.approx(0.8 * 0.86, abs=1e-3)
    text = md.read_text(encoding="utf-8")
    assert "T̄_F paper profile" in text and "σ_TF,1s fpj" in text
    assert text.count("| 4 | pehd_6082 |") == 18  # one line per row, both profiles side by side
    assert campaign.SEED_NOTE in text  # the counts are of one seed: the reader is told so
    assert default_model_path().with_name("seeds_only.yaml").is_file()  # the file it names
    c = campaign.compare(results)
    assert c.paper_sigma_tf_table4 == (18, 18)
    assert c.paper_sigma_tf_tables56 == (14, 14)
    assert c.paper_sigma_fa == (32, 32)
    assert c.fpj_better == (32, 32)
    assert c.fpj_temperature == (32, 32)
    assert c.fpj_done == (32, 32)


def test_interval_mean_std_averages_whole_seconds() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    noise = np.random.default_rng(0).normal(0.0, 1.0, t.size)
    slow = np.where(np.floor(t) % 2 == 0, 1.0, -1.0)
    values = slow + noise
    assert np.std(values) > 1.3
    assert campaign.interval_mean_std(t, values, 0.0, 10.0) == pytest.approx(1.0, abs=0.05)
    assert math.isnan(campaign.interval_mean_std(t, values, 0.0, 1.5))


@pytest.mark.ros
@pytest.mark.slow
def test_campaign_row_runs_with_the_paper_profile(tmp_path: Path) -> None:
    """One short row per profile through the graph: same seed, each DONE with its own bag."""
    row = next(r for r in campaign_rows(["4"]) if r.feed_rate_mm_min == 750)
    results = {
        p: campaign.run_row(row, tmp_path / p, 90.0, 3, profile=p) for p in ("paper", "fpj")
    }
    for profile, r in results.items():
        assert r.profile == profile and r.phase == "DONE", r.message
        assert Path(r.bag).parent == tmp_path / profile
        assert math.isfinite(r.tool_temperature_c) and math.isfinite(r.max_tool_temperature_c)
        assert r.max_tool_temperature_c >= r.tool_temperature_c
    # the two controllers act differently on the same plant and seed
    assert results["paper"].tool_temperature_c != results["fpj"].tool_temperature_c


def _model_file(tmp_path: Path, name: str, **changes: float) -> Path:
    from dataclasses import replace

    from fpj_control.core.temperature_model import TABLE2_PEHD_6082, save_temperature_model

    path = tmp_path / name
    save_temperature_model(path, replace(TABLE2_PEHD_6082, **changes))
    return path


def test_a_profiles_temperature_model_file_is_checked_before_the_first_weld(
    tmp_path: Path,
) -> None:
    """What the temperature MPC would refuse is refused by the campaign, in one line."""
    eq7 = _model_file(tmp_path, "eq7.yaml", c1_c_per_w=0.3)
    slow = _model_file(tmp_path, "slow.yaml", slow_fraction=0.3, slow_time_constant_s=40.0)
    both = ("paper", "fpj")
    assert campaign.check_temperature_models({"paper": eq7}, both) == {"paper": eq7.resolve()}
    assert campaign.check_temperature_models({"fpj": slow}, both) == {"fpj": slow.resolve()}
    with pytest.raises(campaign.CampaignError, match="slow mode"):
        campaign.check_temperature_models({"paper": slow}, both)
    with pytest.raises(campaign.CampaignError, match="does not run"):
        campaign.check_temperature_models({"fpj": eq7}, ("paper",))
    with pytest.raises(campaign.CampaignError, match=r"missing\.yaml"):
        campaign.check_temperature_models({"paper": tmp_path / "missing.yaml"}, both)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--temperature-model", "paper"], "expected PROFILE=FILE"),
        (["--temperature-model", "other=x.yaml"], "expected PROFILE=FILE"),
        (["--temperature-model", "paper=missing.yaml"], "temperature model 'missing.yaml'"),
        (
            ["--temperature-model", "paper=a.yaml", "--temperature-model", "paper=b.yaml"],
            "one profile twice",
        ),
    ],
)
def test_campaign_refuses_a_bad_temperature_model_option_in_one_line(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    try:
        code = campaign.main([*argv, "--tables", "4", "--output", str(out)])
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1], err
    assert "Traceback" not in "\n".join(err)
    assert not (out / "bags").exists()  # no weld ran


@pytest.mark.ros
@pytest.mark.slow
def test_campaign_row_runs_the_paper_profile_with_another_model_file(tmp_path: Path) -> None:
    """The file reaches the temperature MPC: a hotter model makes the same weld run cooler."""
    row = next(r for r in campaign_rows(["4"]) if r.feed_rate_mm_min == 450)
    hotter = _model_file(tmp_path, "hotter.yaml", c1_c_per_w=0.3)  # 20 % more gain than Table 2
    own = campaign.run_row(row, tmp_path / "own", 90.0, 3, profile="paper")
    other = campaign.run_row(row, tmp_path / "other", 90.0, 3, "paper", hotter)
    assert own.phase == other.phase == "DONE", (own.message, other.message)
    assert other.tool_temperature_c != own.tool_temperature_c
    # each bag says which model its temperature MPC predicted with
    from fpj_recording.bag.analysis import load_weld_series, weld_report
    from fpj_recording.bag.reader import WeldBagReader

    for result, expected in ((own, "temperature_model_pehd_6082.yaml"), (other, str(hotter))):
        with WeldBagReader(result.bag) as reader:
            report = weld_report(load_weld_series(reader))
        assert report.profile == {"force": "paper", "temperature": "paper"}
        assert expected in report.model["temperature"], report.model
        assert "force_model_pehd_6082.yaml" in report.model["force"]
        assert report.row()["model_temperature"] == report.model["temperature"]


def test_weld_gives_the_temperature_mpc_its_model_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``fpj-weld --temperature-model``: the node's model_path, or one line before the weld."""
    eq7 = _model_file(tmp_path, "eq7.yaml", c1_c_per_w=0.3)
    slow = _model_file(tmp_path, "slow.yaml", slow_fraction=0.3, slow_time_constant_s=40.0)
    parse = weld_main.build_parser().parse_args
    options = weld_main.graph_options(parse(["--temperature-model", str(eq7)]), Path("x"))
    assert options.temperature_mpc == {"model_path": str(eq7.resolve())}
    assert weld_main.graph_options(parse([]), Path("x")).temperature_mpc == {}
    for argv, message in (
        (["--controller-profile", "paper", "--temperature-model", str(slow)], "slow mode"),
        (["--temperature-model", str(tmp_path / "none.yaml")], "none.yaml"),
    ):
        out = tmp_path / "run"
        code = weld_main.main([*argv, "--output", str(out), "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and message in err[0], err
        assert not (out / "bags").exists()  # refused before the weld
