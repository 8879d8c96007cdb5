"""The uncertainty model, seeds, settling distance, the study CSV and bad input (no ROS)."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
from dataclasses import replace as dataclasses_replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fpj_sim.core.config import MachineConfig
from fpj_sim.core.materials import get_preset
from fpj_studies.engine import EngineOptions, parse_domains, worker_domain
from fpj_studies.errors import EngineError, StudyError
from fpj_studies.montecarlo import (
    _columns,
    _read_done,
    draw_seed,
    load_grid,
    plan,
    settling_distance_mm,
    study_settings,
)
from fpj_studies.uncertainty import default_model_path, load_model


def _model_text(extra: str = "") -> str:
    return f"""
parameters:
  - name: c1
    path: material.thermal.c1_c_per_w
    distribution: normal
    mean: 1.0
    std: 0.05
    low: 0.85
    high: 1.15
    source: test
  - name: dead_time
    path: machine.force.dead_time_s
    distribution: uniform
    mode: value
    low: 0.06
    high: 0.10
    source: test
{extra}"""


def test_default_model_loads_with_a_source_for_every_parameter() -> None:
    model = load_model(default_model_path())
    assert len(model.parameters) >= 10
    assert all(p.source for p in model.parameters)
    names = {"heat_partition", "zone_capacity", "friction_variation", "friction_correlation"}
    assert names | {"stiffness", "dead_time", "tc_noise", "tms_dropouts"} <= set(model.names)
    # the thermal spread acts on the physical plant the machine runs, not on eq. (7)'s numbers
    assert all(not p.path.startswith("material.thermal.") for p in model.parameters)


def test_the_seeds_only_model_leaves_the_calibrated_plant_as_it_is() -> None:
    model = load_model(default_model_path().with_name("seeds_only.yaml"))
    assert model.parameters == () and model.sample(5) == {}
    machine, preset = MachineConfig(), get_preset("ppscf_2024")
    assert model.apply({}, machine, preset, seed=5) == (machine, preset)


def test_the_friction_growth_model_makes_the_friction_variation_grow_with_temperature() -> None:
    from fpj_sim.core.plant import SeamDisturbance
    from fpj_sim.core.plant_table import plant_params

    model = load_model(default_model_path().with_name("friction_growth.yaml"))
    assert tuple(model.names) == ("friction_temperature_scale",)
    machine, _ = model.apply(model.sample(2), MachineConfig(), get_preset("ppscf_2024"), seed=2)
    calibrated = plant_params("ppscf_2024")
    assert calibrated.friction_temperature_scale_k == 0.0  # the committed plant: no growth
    params = machine.plant_params
    assert params is not None and params.friction_temperature_scale_k == 150.0
    assert params.friction_variation == calibrated.friction_variation
    seam = SeamDisturbance(params, np.random.default_rng(0))
    assert seam.friction_amplitude(240.0) == calibrated.friction_variation
    assert seam.friction_amplitude(340.0) > 1.9 * calibrated.friction_variation


def test_uncertainty_takes_a_file_or_an_installed_models_name(tmp_path: Path) -> None:
    from fpj_studies.uncertainty import resolve_model_path

    assert resolve_model_path(None) == default_model_path()
    assert resolve_model_path("seeds_only") == default_model_path().with_name("seeds_only.yaml")
    assert resolve_model_path("uncertainty") == default_model_path()
    mine = tmp_path / "seeds_only"  # a file of that name wins
    mine.write_text("parameters: []\n", encoding="utf-8")
    assert resolve_model_path(str(mine)) == mine
    assert resolve_model_path("runs/m.yaml") == Path("runs/m.yaml")  # a path: load_model judges


def test_plant_draws_reach_the_machine_plant(tmp_path: Path) -> None:
    from fpj_sim.core.config import MachineConfig
    from fpj_sim.core.materials import get_preset
    from fpj_sim.core.plant_table import plant_params

    path = tmp_path / "m.yaml"
    path.write_text(
        _model_text(
            "  - {name: zc, path: plant.zone_capacity_j_k, distribution: uniform, mode: factor,"
            " low: 1.1, high: 1.2, source: s}\n"
        ),
        encoding="utf-8",
    )
    model = load_model(path)
    draws = model.sample(3)
    machine, _preset = model.apply(draws, MachineConfig(), get_preset("pehd_6082"), seed=3)
    calibrated = plant_params("pehd_6082")
    assert machine.plant_params is not None
    assert machine.plant_params.zone_capacity_j_k == calibrated.zone_capacity_j_k * draws["zc"]
    assert machine.plant_params.zone_loss_w_k == calibrated.zone_loss_w_k


def test_a_draw_depends_on_its_seed_and_name_only(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(_model_text(), encoding="utf-8")
    model = load_model(path)
    assert model.sample(7) == model.sample(7)
    assert model.sample(7) != model.sample(8)
    more = tmp_path / "more.yaml"
    more.write_text(
        _model_text(
            "  - {name: tau, path: material.thermal.tau_s, distribution: uniform,"
            " low: 0.9, high: 1.1, source: test}\n"
        ),
        encoding="utf-8",
    )
    bigger = load_model(more).sample(7)
    assert {k: bigger[k] for k in model.names} == model.sample(7)  # others unchanged
    c1 = np.array([model.sample(s)["c1"] for s in range(400)])
    assert c1.min() >= 0.85 and c1.max() <= 1.15
    assert abs(c1.mean() - 1.0) < 0.01 and 0.04 < c1.std() < 0.06


def test_triangular_fixed_and_lognormal_parameters_load_and_draw(tmp_path: Path) -> None:
    """Triangular (its peak is not the factor/value ``mode``), fixed and lognormal draws."""
    path = tmp_path / "m.yaml"
    extra = (
        "  - {name: friction, path: plant.friction_variation, distribution: triangular,"
        " mode: factor, low: 0.5, peak: 1.0, high: 2.0, source: s}\n"
        "  - {name: capacity, path: plant.zone_capacity_j_k, distribution: fixed, value: 0.5,"
        " source: s}\n"
        "  - {name: ambient, path: machine.ambient_c, distribution: fixed, mode: value,"
        " value: 35.0, source: s}\n"
        "  - {name: loss, path: plant.zone_loss_w_k, distribution: lognormal, median: 1.0,"
        " sigma: 0.1, source: s}\n"
    )
    path.write_text(_model_text(extra), encoding="utf-8")
    model = load_model(path)
    draws = [model.sample(seed) for seed in range(300)]
    friction = np.array([d["friction"] for d in draws])
    assert friction.min() >= 0.5 and friction.max() <= 2.0
    assert abs(np.median(friction) - 1.1) < 0.1  # the triangle (0.5, 1, 2) has its median 1.13
    assert {d["capacity"] for d in draws} == {0.5} and {d["ambient"] for d in draws} == {35.0}
    loss = np.log([d["loss"] for d in draws])
    assert abs(np.median(loss)) < 0.02 and 0.08 < loss.std() < 0.12
    from fpj_sim.core.plant_table import plant_params

    preset = get_preset("ppscf_2024")
    machine, _ = model.apply(draws[3], MachineConfig(), preset, seed=3)
    base = plant_params("ppscf_2024")
    assert machine.plant_params.zone_capacity_j_k == pytest.approx(0.5 * base.zone_capacity_j_k)
    assert machine.ambient_c == 35.0


def test_apply_sets_the_named_fields_of_the_plant(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(_model_text(), encoding="utf-8")
    model = load_model(path)
    draws = {"c1": 1.1, "dead_time": 0.07}
    preset = get_preset("pa6gf30_6082")
    machine, sampled = model.apply(draws, MachineConfig(), preset, seed=1)
    assert sampled.thermal.c1_c_per_w == pytest.approx(1.1 * preset.thermal.c1_c_per_w)
    assert sampled.thermal.tau_s == preset.thermal.tau_s
    assert machine.force.dead_time_s == 0.07
    assert machine.force.pole1_tau_s == MachineConfig().force.pole1_tau_s


def test_dropouts_become_temperature_faults() -> None:
    model = load_model(default_model_path())
    seed = next(s for s in range(100) if model.sample(s)["tms_dropouts"] > 0)
    draws = model.sample(seed)
    machine, _ = model.apply(draws, MachineConfig(), get_preset("pehd_6082"), seed=seed)
    faults = machine.faults.faults
    assert len(faults) == int(draws["tms_dropouts"])
    assert all(f.channel == "temperature" and f.kind == "dropout" for f in faults)
    assert all(0.05 <= f.duration_s <= 0.5 for f in faults)
    again, _ = model.apply(draws, MachineConfig(), get_preset("pehd_6082"), seed=seed)
    assert again.faults == machine.faults


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (
            "  - {name: x, path: material.thermal.nope, distribution: uniform, low: 0, high: 1,"
            " source: s}\n",
            "names no field",
        ),
        (
            "  - {name: x, path: tool.c1, distribution: uniform, low: 0, high: 1, source: s}\n",
            "must start with",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: beta, source: s}\n",
            "distribution 'beta' unknown",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: uniform, low: 2, high: 1,"
            " source: s}\n",
            "out of order",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: uniform, low: 0, high: 1}\n",
            "source",
        ),
        (
            "  - {name: c1, path: machine.ambient_c, distribution: uniform, low: 0, high: 1,"
            " source: s}\n",
            "repeats",
        ),
        (
            "  - {name: x, path: machine.limits, distribution: uniform, low: 0, high: 1,"
            " source: s}\n",
            "not a number",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: triangular, low: 0, peak: 2,"
            " high: 1, source: s}\n",
            "out of order",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: fixed, source: s}\n",
            "fixed needs value",
        ),
        (
            "  - {name: x, path: machine.ambient_c, distribution: fixed, value: .nan,"
            " source: s}\n",
            "value must be a finite number",
        ),
    ],
)
def test_bad_models_say_what_is_wrong(tmp_path: Path, extra: str, match: str) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(_model_text(extra), encoding="utf-8")
    with pytest.raises(StudyError, match=match):
        load_model(path)


def test_a_draw_the_plant_refuses_is_a_study_error(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(_model_text(), encoding="utf-8")
    with pytest.raises(StudyError, match="not valid for the plant"):
        load_model(path).apply(
            {"c1": -1.0, "dead_time": 0.07}, MachineConfig(), get_preset("pehd_6082"), seed=0
        )


def test_seeds_are_fixed_per_draw_and_shared_by_rows_and_profiles(tmp_path: Path) -> None:
    assert draw_seed(0, 3) == draw_seed(0, 3)
    assert len({draw_seed(0, k) for k in range(1000)}) == 1000
    assert all(0 <= draw_seed(5, k) < 2**32 for k in range(10))
    args = _args(tmp_path, monte_carlo=3)
    settings, model = study_settings(args)
    specs = plan(settings, model, tmp_path)
    assert len(specs) == 18 * 3
    by_draw: dict[int, set[int]] = {}
    for spec in specs:
        by_draw.setdefault(spec.draw, set()).add(spec.seed)
    assert all(len(seeds) == 1 for seeds in by_draw.values())
    assert len({spec.key for spec in specs}) == len(specs)


def _args(tmp_path: Path, **kw: object) -> SimpleNamespace:
    values: dict[str, object] = {
        "monte_carlo": 2,
        "uncertainty": None,
        "grid": None,
        "tables": "4",
        "profiles": "fpj",
        "seed": 0,
        "seam_length": 200.0,
        "no_bags": True,
    }
    values.update(kw)
    return SimpleNamespace(**values)


def test_settling_distance_is_where_tf_stays_in_the_band() -> None:
    t = np.linspace(0.0, 20.0, 2001)
    seam = np.clip((t - 2.0) * 10.0, 0.0, 150.0)  # 10 mm/s from t = 2 s
    temp = np.where(seam < 40.0, 200.0, 240.0)
    temp[(seam > 80.0) & (seam < 81.0)] = 250.0  # one excursion at 80 mm
    series = SimpleNamespace(
        tool_temperature_t_s=t,
        tool_temperature_c=temp,
        axis_t_s=t,
        seam_position_mm=seam,
        seam_length_mm=150.0,
    )
    assert settling_distance_mm(series, 240.0) == pytest.approx(81.0, abs=0.2)
    series.tool_temperature_c = np.full_like(t, 230.0)
    assert math.isnan(settling_distance_mm(series, 240.0))


def test_resume_reads_complete_lines_with_the_right_seed_only(tmp_path: Path) -> None:
    settings, model = study_settings(_args(tmp_path))
    specs = plan(settings, model, tmp_path)
    planned = {s.key: s for s in specs}
    columns = _columns(model)
    path = tmp_path / "welds.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        good = dict.fromkeys(columns, "1")
        writer.writerow({**good, "key": specs[0].key, "seed": specs[0].seed})
        writer.writerow({**good, "key": specs[1].key, "seed": specs[1].seed + 1})  # wrong seed
        writer.writerow({**good, "key": "other/fpj/d000", "seed": 0})  # not planned
    with path.open("a") as f:
        f.write(f"{specs[2].key},T4-v150-T220,4")  # cut by a crash
    done = _read_done(path, columns, planned)
    assert [line["key"] for line in done] == [specs[0].key]


def test_grid_yaml(tmp_path: Path) -> None:
    path = tmp_path / "grid.yaml"
    path.write_text(
        "rows:\n  - {material: pehd_6082, feed_rate_mm_min: 450, temperature_setpoint_c: 240,"
        " force_setpoint_n: 2000}\n",
        encoding="utf-8",
    )
    (row,) = load_grid(path)
    assert (row.material, row.feed_rate_mm_min, row.temperature_setpoint_c) == (
        "pehd_6082",
        450.0,
        240.0,
    )
    path.write_text("- {material: pehd_6082}\n", encoding="utf-8")
    with pytest.raises(StudyError, match="needs material"):
        load_grid(path)


def test_engine_domains(tmp_path: Path) -> None:
    assert parse_domains("59-67") == (59, 67)
    assert parse_domains("70") == (70, 70)
    for bad in ("a-b", "9-3", "1-300", "1-2-3"):
        with pytest.raises(EngineError, match="LOW-HIGH"):
            parse_domains(bad)
    with pytest.raises(EngineError, match="domains"):
        EngineOptions(workers=4, domains=(60, 61))
    # a second process may not take the domain this one holds (a pair of this run's own, so
    # two test runs on one machine do not compete for it)
    low = 201 + 2 * (int(os.environ["FPJ_TEST_DOMAIN_ID"]) % 15)
    pair = (low, low + 1)
    mine = worker_domain(pair)
    code = f"from fpj_studies.engine import worker_domain;print(worker_domain({pair}))"
    other = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert {mine, int(other)} == set(pair)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--monte-carlo", "0"], "N >= 1"),
        (["--monte-carlo", "2", "--profiles", "nope"], "unknown controller profile"),
        (["--monte-carlo", "2", "--domains", "x"], "LOW-HIGH"),
        (["--monte-carlo", "2", "--uncertainty", "/nonexistent.yaml"], "cannot read"),
        (
            ["--monte-carlo", "2", "--uncertainty", "seed_only"],
            "'seed_only' is no file and no installed model "
            "(installed: friction_growth, seeds_only, uncertainty)",
        ),
        (["--monte-carlo", "2", "--tables", "7"], "unknown table"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(argv: list[str], match: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "fpj_studies.campaign", *argv, "--output", "/tmp/fpj-none"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0] and lines[0].startswith("fpj-campaign: error:")


def test_summary_counts_the_paper_profiles_rows_within_the_factor_per_draw(
    tmp_path: Path,
) -> None:
    from fpj_studies.campaign import CampaignRow, campaign_rows
    from fpj_studies.montecarlo import StudyResult, StudySettings, paper_comparison_lines

    rows = tuple(campaign_rows(("6",)))  # paper sigma_TF 11.0, 15.2, 11.3, 16.3 K; factor 2
    sigma = {  # per row, draws 0 and 1
        "T6-v300-T300": (6.0, 5.2),  # in, out (< 5.5); median 5.6 in
        "T6-v300-T340": (7.0, 8.0),  # out (< 7.6), in; median 7.5 out
        "T6-v450-T300": (6.0, 30.0),  # in, out (> 22.6); median 18 in
        "T6-v450-T340": (9.0, math.nan),  # in, no value; median 9 in
    }
    welds = [
        {"row": name, "profile": profile, "draw": draw, "t_std_k": value * scale}
        for name, values in sigma.items()
        for draw, value in enumerate(values)
        for profile, scale in (("paper", 1.0), ("fpj", 0.1))
    ]
    settings = StudySettings(
        rows=rows,
        draws=2,
        profiles=("paper", "fpj"),
        seed=0,
        seam_length_mm=200.0,
        model_path="m.yaml",
        model_digest="0",
        bags=False,
    )
    lines = paper_comparison_lines(StudyResult(tmp_path, welds, len(welds)), settings)
    assert "- `paper`, Tables 5–6 (4 rows): 3, 1 per draw; 3 with the medians" in lines
    assert not any(line.startswith("- `fpj`") for line in lines)  # the paper's controller only
    assert "| T6-v300-T340 | 15.20 | 7.50 (1/2) | 0.75 (0/2) |" in lines
    user = CampaignRow("user", "pehd_6082", 2000.0, 450.0, 240.0, *([math.nan] * 4))
    assert (
        paper_comparison_lines(
            StudyResult(tmp_path, [], 0), dataclasses_replace(settings, rows=(user,))
        )
        == []
    )
