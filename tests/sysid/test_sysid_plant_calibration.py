"""Issue 16 acceptance on the pure machine core: the physical plant's calibration targets.

(i) The paper's identification (Table 1, realistic sensor noise, the plant's disturbances)
returns Table 2 within 10 % with kappa_fit 80–97 % per set; (ii) every row of Tables 4–6 is
reachable within the temperature MPC's 150–1200 1/min. The ROS-graph version of (i) is
``tests/sysid/test_sysid_protocol.py``; ``scripts/calibrate_plant.py --check`` prints both.
"""

from __future__ import annotations

import runpy
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from fpj_common import process_disturbances
from fpj_common.errors import MaterialError
from fpj_common.materials import get_combination
from fpj_sim.core import plant_table
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.materials import get_preset
from fpj_sim.core.plant import peak_power_speed_rpm
from fpj_sim.core.plant_table import PLANT_TABLE, THERMAL_ROWS
from fpj_studies.plant_calibration import (
    MAX_FRICTION_VARIATION,
    SPEED_RANGE_RPM,
    RecordedSet,
    identify,
    reachability,
    record_protocol,
    required_speed_rpm,
    runout_factor,
    scale_friction_variation,
    set_friction_correlation,
    set_friction_temperature_scale,
    steady_temperature_c,
    surrogate_reference_nrmse,
    surrogate_tip_c,
    write_disturbances,
    write_runout,
    write_table,
)

#: whole identification protocols and steady-state searches on the machine core (seconds)
pytestmark = pytest.mark.slow


def test_identified_eq7_is_table2_within_10_percent_with_kappa_80_to_97() -> None:
    fit = identify(MachineConfig(), seed=1)
    assert all(abs(e) <= 0.10 for e in fit.relative_errors), fit.relative_errors
    kappas = fit.fit.kappa_fit_percent
    assert all(80.0 <= k <= 97.0 for k in kappas), kappas


def test_ideal_plant_is_identified_almost_exactly() -> None:
    """The same protocol on the ideal plant (eq. (7) itself) recovers it: the fit is sound."""
    fit = identify(MachineConfig(plant_model="ideal"), seed=1)
    assert all(abs(e) <= 0.06 for e in fit.relative_errors), fit.relative_errors
    assert min(fit.fit.kappa_fit_percent) > 97.0
    # Table 3's form: Table 2 itself on the same sets (here it is the plant)
    assert min(fit.reference.kappa_fit_percent) > 97.0


def test_table2_on_the_surrogate_is_table3s_form_per_set() -> None:
    """What ``--table3-weight`` adds to the objective: Table 2's NRMSE on the surrogate."""
    recorded = record_protocol(MachineConfig(), seed=1)
    pehd = PLANT_TABLE["pehd_6082"]
    errors = surrogate_reference_nrmse(pehd, recorded)
    assert errors.shape == (len(recorded),) and np.all((errors > 0.0) & (errors < 1.0))
    rejected = surrogate_reference_nrmse(replace(pehd, zone_capacity_j_k=0.05), recorded)
    assert np.all(np.isnan(rejected))


@pytest.mark.parametrize("material", sorted(PLANT_TABLE))
def test_every_operating_point_of_tables_4_to_6_is_reachable(material: str) -> None:
    low, high = SPEED_RANGE_RPM
    rows = [r for r in reachability(PLANT_TABLE) if r[1] == material]
    assert rows
    for table, _, v, setpoint, speed in rows:
        assert low <= speed <= high, (table, v, setpoint, speed)


def test_required_speed_is_searched_below_the_peak_power_speed() -> None:
    """With lambda_v = 0.8 the friction power tops at 1432 1/min, below the search's 3000."""
    params = replace(PLANT_TABLE["pehd_6082"], friction_velocity_coeff_s_m=0.8)
    preset = get_preset("pehd_6082")
    speed = required_speed_rpm(preset, params, 2000.0, 750.0, 260.0)
    assert 150.0 < speed < 1200.0
    assert steady_temperature_c(preset, params, 2000.0, 750.0, speed) == pytest.approx(
        260.0, abs=0.01
    )
    # unreachable: the upper end of the search, the peak power speed, is returned
    assert required_speed_rpm(preset, params, 2000.0, 750.0, 2000.0) == pytest.approx(
        peak_power_speed_rpm(params)
    )


def test_check_with_a_fixed_parameter_is_a_what_if_that_writes_nothing(
    capsys: pytest.CaptureFixture[str],
) -> None:
    script = Path(__file__).resolve().parents[2] / "scripts" / "calibrate_plant.py"
    main = runpy.run_path(str(script), run_name="calibrate_plant")["main"]
    table = Path(plant_table.__file__).read_text(encoding="utf-8")
    assert main(["--check", "--friction-velocity-coeff", "0.8"]) == 1
    out = capsys.readouterr().out
    assert Path(plant_table.__file__).read_text(encoding="utf-8") == table
    # lambda_v 0.8 on the PE-HD row: eq. (7)'s fit leaves Table 2 (c4 -15 %), a miss it reports
    assert "targets: sysid MISSED, reachability met" in out
    assert "UNREACHABLE" not in out


def test_derive_writes_the_derived_rows_of_the_committed_reference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--derive``: nothing refitted; the rows it writes are the committed ones (which
    ``test_studies_plant_table`` holds to ``derive_row``), into the table file it is given."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "calibrate_plant.py"
    main = runpy.run_path(str(script), run_name="calibrate_plant")["main"]
    target = tmp_path / "plant_table.py"
    target.write_text(Path(plant_table.__file__).read_text(encoding="utf-8"))
    main.__globals__["TABLE_PATH"] = target
    assert main(["--derive"]) == 0
    assert f"wrote {target}" in capsys.readouterr().out
    assert runpy.run_path(str(target))["THERMAL_ROWS"] == THERMAL_ROWS


def test_an_unknown_material_of_the_disturbance_pass_is_refused_before_any_weld(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    script = Path(__file__).resolve().parents[2] / "scripts" / "calibrate_plant.py"
    main = runpy.run_path(str(script), run_name="calibrate_plant")["main"]
    with pytest.raises(SystemExit) as exc:
        main(["--disturbances", str(tmp_path), "--materials", "ppscf_2024,steel"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("--materials: unknown combination(s) steel")
    assert not any(tmp_path.iterdir())  # no campaign started


def test_disturbance_calibration_rewrites_the_material_database_module(tmp_path: Path) -> None:
    """The script's writer: the generated module holds the scaled sets, nothing else moves."""
    target = tmp_path / "process_disturbances.py"
    target.write_text(Path(process_disturbances.__file__).read_text(encoding="utf-8"))
    current = {m: get_combination(m).process_disturbances for m in PLANT_TABLE}
    # a factor that stays below the cap for PE-HD, whatever the calibrated amplitude is
    below_cap = 0.9 * MAX_FRICTION_VARIATION / current["pehd_6082"].friction_variation
    scaled = scale_friction_variation(current, {"pehd_6082": below_cap, "ppscf_2024": 2.0})
    assert scaled["pehd_6082"].friction_variation == pytest.approx(0.9 * MAX_FRICTION_VARIATION)
    assert scaled["ppscf_2024"].friction_variation == 0.25  # the cap
    assert scaled["pa6gf30_6082"] == current["pa6gf30_6082"]
    write_disturbances(target, scaled)
    written = runpy.run_path(str(target))["PROCESS_DISTURBANCES"]
    assert written == {m: d.amplitudes() for m, d in scaled.items()}


@pytest.mark.parametrize(
    ("setter", "field", "value", "bad"),
    [
        (set_friction_correlation, "friction_correlation_mm", 7.5, 0.0),
        (set_friction_temperature_scale, "friction_temperature_scale_k", 80.0, -5.0),
    ],
)
def test_one_friction_setting_is_written_for_every_combination(
    tmp_path: Path, setter: Callable[..., object], field: str, value: float, bad: float
) -> None:
    """The correlation length and the temperature scale are one number for all combinations."""
    target = tmp_path / "process_disturbances.py"
    target.write_text(Path(process_disturbances.__file__).read_text(encoding="utf-8"))
    current = {m: get_combination(m).process_disturbances for m in PLANT_TABLE}
    write_disturbances(target, setter(current, value))
    written = runpy.run_path(str(target))["PROCESS_DISTURBANCES"]
    for m, d in current.items():
        assert written[m] == {**d.amplitudes(), field: value}
    with pytest.raises(MaterialError, match=field):
        setter(current, bad)


def test_thermal_calibration_rewrites_only_the_thermal_rows(tmp_path: Path) -> None:
    target = tmp_path / "plant_table.py"
    target.write_text(Path(plant_table.__file__).read_text(encoding="utf-8"))
    rows = {
        m: replace(p, zone_capacity_j_k=p.zone_capacity_j_k * 2) for m, p in PLANT_TABLE.items()
    }
    write_table(target, rows, "")
    text = target.read_text(encoding="utf-8")
    assert "friction_variation" not in text.split("THERMAL_ROWS")[1].split("\n}\n")[0]
    written = runpy.run_path(str(target))["THERMAL_ROWS"]
    for m, p in written.items():
        assert p.zone_capacity_j_k == 2 * THERMAL_ROWS[m].zone_capacity_j_k


def test_surrogate_is_stable_or_rejects_a_trial_outside_the_physical_range() -> None:
    """The optimiser's trials: a fast zone gets more substeps, an absurd one NaN (no overflow)."""
    t = np.arange(0.0, 20.0, 0.05)
    ones = np.ones_like(t)
    data = RecordedSet("step", 450.0, t, 1000.0 * ones, 450.0 * ones, 0.1 * t, ones > 0, ones > 0)
    pehd = PLANT_TABLE["pehd_6082"]
    for capacity in (pehd.zone_capacity_j_k, 0.4):  # 0.4 J/K: zone 15 ms, 7 substeps
        temps = surrogate_tip_c(replace(pehd, zone_capacity_j_k=capacity), data)
        assert np.all(np.isfinite(temps)) and 22.0 < temps[-1] < 600.0
    absurd = surrogate_tip_c(replace(pehd, zone_capacity_j_k=0.05), data)
    assert np.all(np.isnan(absurd))


def test_runout_factor_is_the_geometric_mean_over_every_row() -> None:
    from types import SimpleNamespace

    def result(paper: float, sim: float) -> SimpleNamespace:
        return SimpleNamespace(
            row=SimpleNamespace(paper_axial_force_std_n=paper), axial_force_std_n=sim
        )

    # ratios 2 and 0.5 cancel; a row without a finite σ_Fa is left out
    rows = [result(400.0, 200.0), result(100.0, 200.0), result(250.0, float("nan"))]
    assert runout_factor(rows) == pytest.approx(1.0)
    assert runout_factor([result(300.0, 200.0), result(300.0, 200.0)]) == pytest.approx(1.5)
    with pytest.raises(RuntimeError, match="no row with a finite"):
        runout_factor([result(250.0, float("nan"))])


def test_runout_calibration_rewrites_the_table_constant_and_the_node_yamls(tmp_path: Path) -> None:
    table = tmp_path / "plant_table.py"
    table.write_text(Path(plant_table.__file__).read_text(encoding="utf-8"), encoding="utf-8")
    config_dir = Path(__file__).resolve().parents[2] / "fpj_sim" / "config"
    yamls = []
    for source in sorted(config_dir.glob("*.yaml")):
        copy = tmp_path / source.name
        copy.write_text(source.read_text(encoding="utf-8"), encoding="utf-8")
        yamls.append(copy)
    write_runout(table, yamls, 0.0731)
    assert runpy.run_path(str(table))["TOOL_RUNOUT_MM"] == 0.0731
    # the rest of the table is untouched
    assert runpy.run_path(str(table))["THERMAL_ROWS"] == THERMAL_ROWS
    for copy in yamls:
        params = yaml.safe_load(copy.read_text())["machine"]["ros__parameters"]
        assert params["runout_amplitude_mm"] == 0.0731
    # the shipped YAMLs carry the table's run-out (the calibration writes both)
    for source in sorted(config_dir.glob("*.yaml")):
        params = yaml.safe_load(source.read_text())["machine"]["ros__parameters"]
        assert params["runout_amplitude_mm"] == pytest.approx(plant_table.TOOL_RUNOUT_MM, abs=5e-5)
    broken = tmp_path / "broken.yaml"
    broken.write_text("machine: {}\n", encoding="utf-8")
    with pytest.raises(RuntimeError, match="no single runout_amplitude_mm"):
        write_runout(table, [broken], 0.07)
