"""Force model: discretisation with dead time, K(T), YAML, identification on the machine core."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from fpj_control.core.force_model import (
    ForceModelParams,
    default_force_model_path,
    discretize_force_model,
    force_gain_n_per_mm,
    force_matrices,
    force_state_patterns,
    load_force_model,
    save_force_model,
    simulate_force_n,
    steady_state,
)
from fpj_control.errors import ModelFileError, ModelParameterError
from fpj_sim.core.materials import get_preset
from fpj_sim.core.mechanics import softening_factor
from fpj_studies.identify_force import (
    fit_force_model,
    prediction_fit_percent,
    run_step_test,
)

PARAMS = ForceModelParams(
    gain_ref_n_per_mm=5000.0,
    gain_slope_n_per_mm_k=-8.0,
    reference_temperature_c=240.0,
    gain_min_n_per_mm=1000.0,
    dead_time_s=0.09,
    pole1_tau_s=0.15,
    pole2_tau_s=0.03,
    zero_tau_s=0.05,
)


@pytest.mark.parametrize("dead_time_s", [0.0, 0.01, 0.02, 0.05, 0.09, 0.118])
def test_discrete_model_equals_continuous_transfer_function(dead_time_s: float) -> None:
    params = dataclasses.replace(PARAMS, dead_time_s=dead_time_s, gain_slope_n_per_mm_k=0.0)
    rng = np.random.default_rng(1)
    steps = 40
    depth = 0.3 + 0.05 * rng.standard_normal(steps)
    force = simulate_force_n(params, depth, np.full(steps, 240.0), step_s=0.02)
    # reference: the continuous transfer function on a 0.5 ms grid with a true delay (ZOH input)
    h = 0.0005
    t = np.arange(0.0, steps * 0.02, h)
    held = depth[np.minimum((t / 0.02 + 1e-9).astype(int), steps - 1)]
    delayed = np.where(
        t >= dead_time_s - 1e-12,
        held[np.maximum(0, np.arange(t.size) - round(dead_time_s / h))],
        depth[0],
    )
    k = params.gain_ref_n_per_mm
    system = signal.lti(
        [k * params.zero_tau_s, k],
        [params.pole1_tau_s * params.pole2_tau_s, params.pole1_tau_s + params.pole2_tau_s, 1.0],
    )
    x0 = np.linalg.solve(-system.to_ss().A, system.to_ss().B[:, 0] * depth[0])
    _, y, _ = signal.lsim(system.to_ss(), delayed, t, X0=x0, interp=False)
    np.testing.assert_allclose(force[:steps], y[:: round(0.02 / h)][:steps], atol=1e-6 * k)


def test_ltv_matrices_reproduce_the_simulation_and_fit_the_patterns() -> None:
    model = discretize_force_model(PARAMS, step_s=0.02)
    assert model.delay_steps == 5
    rng = np.random.default_rng(2)
    depth = 0.4 + 0.03 * rng.standard_normal(60)
    temps = 150.0 + 2.0 * np.arange(60)
    gains = force_gain_n_per_mm(PARAMS, temps)
    a, b = force_matrices(model, gains)
    a_pat, b_pat = force_state_patterns(model.delay_steps)
    assert not np.any(a[:, ~a_pat]) and not np.any(b[:, ~b_pat])
    x = steady_state(model, float(gains[0]), float(depth[0]))
    out = [x[0] + x[1]]
    for k in range(60):
        x = a[k] @ x + b[k, :, 0] * depth[k]
        out.append(x[0] + x[1])
    np.testing.assert_allclose(
        out, simulate_force_n(PARAMS, depth, temps, step_s=0.02), rtol=1e-12
    )
    assert out[0] == pytest.approx(float(gains[0]) * depth[0])  # at rest: F = K E


def test_gain_softens_with_temperature_down_to_its_floor() -> None:
    gains = force_gain_n_per_mm(PARAMS, [140.0, 240.0, 340.0, 1000.0])
    np.testing.assert_allclose(gains, [5800.0, 5000.0, 4200.0, 1000.0])


def test_curved_gain_is_the_parabola_held_at_its_vertex_and_floor() -> None:
    curved = dataclasses.replace(PARAMS, gain_curvature_n_per_mm_k2=-0.02)
    # K = 5000 - 8 D - 0.02 D^2, D = T - 240: vertex at D = -200 (T = 40 degC, K = 5800)
    gains = force_gain_n_per_mm(curved, [0.0, 40.0, 140.0, 240.0, 340.0, 700.0])
    np.testing.assert_allclose(gains, [5800.0, 5800.0, 5600.0, 5000.0, 4000.0, 1000.0])
    sweep = force_gain_n_per_mm(curved, np.linspace(-50.0, 800.0, 500))
    assert np.all(np.diff(sweep) <= 0.0)  # never stiffer when hotter
    with pytest.raises(ModelParameterError, match="gain_curvature_n_per_mm_k2 must be <= 0"):
        dataclasses.replace(PARAMS, gain_curvature_n_per_mm_k2=0.001)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"pole2_tau_s": 0.2}, "pole2_tau_s < pole1_tau_s"),
        ({"gain_slope_n_per_mm_k": 1.0}, "softening"),
        ({"gain_min_n_per_mm": 6000.0}, "gain_min_n_per_mm <= gain_ref"),
        ({"dead_time_s": -0.1}, "must be >= 0"),
        ({"pole1_tau_s": float("nan")}, "finite"),
        ({"zero_tau_s": "0.1"}, "must be a number"),
    ],
)
def test_invalid_parameters_are_rejected(change: dict, match: str) -> None:
    with pytest.raises(ModelParameterError, match=match):
        dataclasses.replace(PARAMS, **change)


def test_yaml_round_trip_and_bad_files(tmp_path) -> None:
    path = tmp_path / "model.yaml"
    params = dataclasses.replace(PARAMS, material="pehd_6082", source="test", fit={"a": 1.0})
    save_force_model(path, params)
    assert load_force_model(path) == params
    curved = dataclasses.replace(params, gain_curvature_n_per_mm_k2=-0.0175)
    save_force_model(path, curved)
    assert load_force_model(path) == curved
    # a version 1 file (before the curvature) reads as the linear gain
    lines = path.read_text().splitlines(keepends=True)
    old = "".join(
        "version: 1\n" if line.startswith("version:") else line
        for line in lines
        if "gain_curvature_n_per_mm_k2" not in line
    )
    (tmp_path / "v1.yaml").write_text(old)
    assert load_force_model(tmp_path / "v1.yaml") == params
    # ... and a version 1 file that holds the curvature was not written by version 1
    (tmp_path / "v1c.yaml").write_text(path.read_text().replace("version: 2", "version: 1"))
    with pytest.raises(ModelFileError, match="later version than 1: gain_curvature_n_per_mm_k2"):
        load_force_model(tmp_path / "v1c.yaml")
    (tmp_path / "other.yaml").write_text("format: fpj_temperature_model\nversion: 1\n")
    with pytest.raises(ModelFileError, match="is not a fpj_force_model file"):
        load_force_model(tmp_path / "other.yaml")
    text = path.read_text().replace("  zero_tau_s:", "  zero_tau:")
    (tmp_path / "missing.yaml").write_text(text)
    with pytest.raises(ModelFileError, match="missing: zero_tau_s; unknown parameters: zero_tau"):
        load_force_model(tmp_path / "missing.yaml")
    (tmp_path / "partial.yaml").write_text(path.read_text().replace("  dead_time_s:", "  #"))
    with pytest.raises(ModelFileError, match=r"parameters missing: dead_time_s$"):
        load_force_model(tmp_path / "partial.yaml")  # every force parameter is required
    with pytest.raises(ModelFileError, match="cannot read"):
        load_force_model(tmp_path / "nope.yaml")


def test_shipped_model_matches_the_plant_stiffness() -> None:
    params = load_force_model(default_force_model_path("pehd_6082"))
    preset = get_preset("pehd_6082")
    true_gain = preset.mechanics.stiffness_cold_n_per_mm * float(
        softening_factor(240.0, preset.aluminium, preset.mechanics)
    )
    assert params.gain_ref_n_per_mm == pytest.approx(true_gain, rel=0.05)
    assert params.gain_slope_n_per_mm_k < 0.0  # hotter aluminium yields
    # over the weld's range the identified gain follows the plant's stiffness (0.4 % off as
    # shipped; the linear gain it replaced was 9 % off at 80 degC)
    temps = np.linspace(80.0, 330.0, 26)
    plant = preset.mechanics.stiffness_cold_n_per_mm * softening_factor(
        temps, preset.aluminium, preset.mechanics
    )
    np.testing.assert_allclose(force_gain_n_per_mm(params, temps), plant, rtol=0.02)
    assert params.fit["held_out_fit_percent_500rpm"] > 85.0


@pytest.mark.slow  # whole protocol / plot runs, seconds
def test_identified_model_predicts_a_held_out_step_test() -> None:
    sets = [run_step_test(speed_rpm=375.0, seed=11), run_step_test(speed_rpm=600.0, seed=12)]
    result = fit_force_model(sets, material="pehd_6082")
    held_out = run_step_test(speed_rpm=500.0, seed=13, step_mm=0.04, hold_range_s=(0.2, 0.8))
    assert min(result.fit_percent) > 85.0
    assert prediction_fit_percent(result.params, held_out) > 85.0
    # the seam's friction variation moves T over 75-310 degC in these sets; the linear gain
    # cannot follow the stiffness's curvature over that span (83-90 % at 375 1/min over four
    # seed triples, against 94-98 % with the curvature)
    linear = fit_force_model(sets, material="pehd_6082", curved_gain=False)
    assert linear.params.gain_curvature_n_per_mm_k2 == 0.0
    assert min(result.fit_percent) > min(linear.fit_percent) + 5.0
    # a model without the temperature-dependent gain predicts the same test much worse
    frozen = dataclasses.replace(
        result.params, gain_slope_n_per_mm_k=0.0, gain_curvature_n_per_mm_k2=0.0
    )
    assert (
        prediction_fit_percent(frozen, held_out)
        < prediction_fit_percent(result.params, held_out) - 20.0
    )
