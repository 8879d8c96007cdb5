"""scripts/diagnose_offset.py: which welds it runs (the welds themselves are the campaign's)."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "diagnose_offset.py"


def test_a_table_gives_the_papers_rows_as_the_campaign_welds_them() -> None:
    from fpj_studies.campaign import campaign_rows

    jobs = runpy.run_path(str(SCRIPT), run_name="diagnose_offset")["_jobs"]
    table6 = jobs("6")
    assert table6 == [r.job(seam_length_mm=200.0, seed=0) for r in campaign_rows(("6",))]
    assert {j.material for j in table6} == {"ppscf_2024"}
    assert {j.force_setpoint_n for j in table6} == {2500.0}
    assert len(jobs(None)) == 6 and {j.force_setpoint_n for j in jobs(None)} == {2000.0}


def _script() -> dict[str, object]:
    return runpy.run_path(str(SCRIPT), run_name="diagnose_offset")


def test_plant_factors_multiply_only_the_named_fields() -> None:
    from dataclasses import asdict

    from fpj_sim.core.plant_table import plant_params
    from fpj_sim.errors import ConfigError

    plant_with_factors = _script()["plant_with_factors"]
    base = plant_params("ppscf_2024")
    changed = plant_with_factors("ppscf_2024", {"tip_lag_s": 2.0, "zone_capacity_j_k": 0.5})
    assert changed.tip_lag_s == 2.0 * base.tip_lag_s
    assert changed.zone_capacity_j_k == 0.5 * base.zone_capacity_j_k
    named = ("tip_lag_s", "zone_capacity_j_k")
    others = {k: v for k, v in asdict(changed).items() if k not in named}
    assert others == {k: v for k, v in asdict(base).items() if k in others}
    with pytest.raises(ConfigError, match="heat_into_sheet must lie in"):
        plant_with_factors("ppscf_2024", {"heat_into_sheet": 2.0})


def test_a_plant_the_factors_make_invalid_is_refused_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert _script()["main"](["--table", "6", "--plant", '{"heat_into_sheet": 2.0}']) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("diagnose_offset: plant heat_into_sheet must lie in (0, 1]")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ('{"bogus": 2}', "not a factor field of PlantParams: bogus"),
        ('{"tip_lag_s": -1}', "plant factors must be positive numbers"),
        ('{"tip_lag_s": "2"}', "plant factors must be positive numbers"),
        ("[1]", "expected a JSON object"),
    ],
)
def test_bad_plant_factors_are_refused_before_any_weld(
    text: str, reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    main = _script()["main"]
    with pytest.raises(SystemExit) as exc:
        main(["--plant", text])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert reason in err and "Traceback" not in err


def test_plant_factors_reach_the_weld(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """A third of the heat into the sheet: even n_max leaves 450 mm/min / 240 degC far short."""
    main = _script()["main"]
    args = ["--profile", "450", "--setpoint", "240", "--output", str(tmp_path)]
    assert main([*args, "--plant", '{"heat_into_sheet": 0.3333}']) == 0
    line = next(x for x in capfd.readouterr().out.splitlines() if x.startswith("pehd_6082-450"))
    error_k = float(line.split("T_F - T_set ")[1].split(" K")[0])
    peak_k = float(line.split("peak over 0-60 mm ")[1].split(" K")[0])
    assert error_k < -40.0, line
    assert error_k - 15.0 < peak_k < error_k + 15.0, line  # still heating in the first 60 mm


def test_a_paper_setting_what_if_reaches_the_paper_profiles_config(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from fpj_control.core import profiles
    from fpj_control.core.temperature_model import TABLE2_PEHD_6082

    monkeypatch.setattr(profiles, "PAPER_TEMPERATURE", profiles.PAPER_TEMPERATURE)  # restored
    assert profiles.temperature_config("paper", model=TABLE2_PEHD_6082).disturbance_model == (
        "output"
    )
    _script()["replace_paper_settings"]({"disturbance_model": "input", "temperature_weight": 2.0})
    config = profiles.temperature_config("paper", model=TABLE2_PEHD_6082)
    assert (config.disturbance_model, config.temperature_weight) == ("input", 2.0)
    assert config.acceleration_rate_weight == 0.01  # the rest as the paper profile has it


@pytest.mark.parametrize(
    ("args", "reason"),
    [
        (["--paper-setting", 'disturbance_model="input"'], "needs --controller-profile paper"),
        (["--controller-profile", "paper", "--paper-setting", "nope=1"], "FIELD one of step_s"),
        (
            ["--controller-profile", "paper", "--paper-setting", "disturbance_model=input"],
            "the value is not JSON",
        ),
    ],
)
def test_bad_paper_settings_are_refused_before_any_weld(
    args: list[str], reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        _script()["main"](args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert reason in err and "Traceback" not in err
