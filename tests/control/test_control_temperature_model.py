"""Temperature model: eq. (18) from Table 2, exact ZOH with dead time, YAML round trip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from fpj_control.core.reference_plant import TemperaturePlant
from fpj_control.core.temperature_model import (
    TABLE2_PEHD_6082,
    TemperatureModelParams,
    continuous_matrices,
    default_model_path,
    delay_steps,
    discretize,
    load_temperature_model,
    save_temperature_model,
    steady_state_temperature_c,
)
from fpj_control.errors import ControlError, ModelFileError, ModelParameterError


def test_table2_matrices_equal_eq18() -> None:
    a, b, e = continuous_matrices(TABLE2_PEHD_6082, 1.0)
    # eq. (18) prints 0.0026*M and -0.0991: equal to within one unit of the last printed digit
    # (c1 2pi/60/tau = 0.002593, -1/tau = -0.099049)
    assert a[1, 0] == pytest.approx(0.0026, abs=1e-5)
    assert a[1, 1] == pytest.approx(-0.0991, abs=1e-4)
    assert a[1, 1] == pytest.approx(-1.0 / 10.096)
    a25, _, _ = continuous_matrices(TABLE2_PEHD_6082, 25.0)
    assert a25[1, 0] == pytest.approx(25.0 * a[1, 0])
    assert a25[0].tolist() == [0.0, 0.0]
    assert b[:, 0].tolist() == [1.0, 0.0]
    assert e[:, 0].tolist() == [0.0, 1.0]


def test_config_file_holds_table2() -> None:
    params = load_temperature_model(default_model_path())
    for field in ("c1_c_per_w", "c2_c_min_per_mm", "c3_c_min2_per_mm2", "c4", "tau_s"):
        assert getattr(params, field) == getattr(TABLE2_PEHD_6082, field)
    assert params.dead_time_s == 0.128
    assert params.material == "pehd_6082"


def test_yaml_round_trip(tmp_path) -> None:
    params = dataclasses.replace(TABLE2_PEHD_6082, c1_c_per_w=0.31, fit={"nrmse_ps5": 0.07})
    path = tmp_path / "model.yaml"
    save_temperature_model(path, params)
    back = load_temperature_model(path)
    assert back == params


def test_bad_files_and_parameters_are_rejected(tmp_path) -> None:
    with pytest.raises(ModelFileError, match="cannot read"):
        load_temperature_model(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: other\n")
    with pytest.raises(ModelFileError, match="not a fpj_temperature_model"):
        load_temperature_model(bad)
    bad.write_text(default_model_path().read_text().replace("tau_s: 10.096", "tau_s: -1.0"))
    with pytest.raises(ModelParameterError, match="tau_s must be > 0"):
        load_temperature_model(bad)
    with pytest.raises(ControlError):
        dataclasses.replace(TABLE2_PEHD_6082, dead_time_s=math.nan)
    assert issubclass(ModelParameterError, ValueError)


def test_model_file_layout_is_checked(tmp_path) -> None:
    text = default_model_path().read_text()
    path = tmp_path / "model.yaml"
    optional = ("  ambient_temperature_c:", "  dead_time_s:")
    path.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith(optional)))
    params = load_temperature_model(path)  # ambient and dead time may be left out
    assert (params.ambient_temperature_c, params.dead_time_s) == (22.0, 0.128)
    assert params.tau_s == TABLE2_PEHD_6082.tau_s
    for old, new, match in (
        ("version: 1", "version: 3", "unsupported version 3"),
        ("  c4: 10.813", "  c5: 1.0", "parameters missing: c4; unknown parameters: c5"),
        ("  tau_s: 10.096", "  tau_s: 10.096\n  c5: 1.0", "unknown parameters: c5"),
        ("fit: {}", "fit: 3", "'fit' must be a mapping"),
        ("fit: {}", "fit: [", "is not valid YAML"),
        # a version 1 file cannot hold the slow mode (version 2 introduced it)
        (
            "  tau_s: 10.096",
            "  tau_s: 10.096\n  slow_fraction: 0.5\n  slow_time_constant_s: 20.0",
            "parameters of a later version than 1: slow_fraction, slow_time_constant_s",
        ),
    ):
        assert old in text
        path.write_text(text.replace(old, new))
        with pytest.raises(ModelFileError, match=match):
            load_temperature_model(path)
    path.write_text(text.replace("fit: {}", "fit: ["))
    with pytest.raises(ModelFileError) as exc:
        load_temperature_model(path)
    assert "\n" not in str(exc.value) and "(line " in str(exc.value)  # one line for the user


def test_delay_split() -> None:
    assert delay_steps(0.128, 0.1) == (2, pytest.approx(0.028))
    assert delay_steps(0.1, 0.1) == (1, pytest.approx(0.1))
    assert delay_steps(0.0, 0.1) == (0, 0.0)


def test_zoh_without_delay_matches_expm() -> None:
    params = dataclasses.replace(TABLE2_PEHD_6082, dead_time_s=0.0)
    model = discretize(params, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=0.1)
    a_c, b_c, _ = continuous_matrices(params, 25.0)
    big = np.zeros((3, 3))
    big[:2, :2] = a_c
    big[:2, 2:] = b_c
    ex = scipy.linalg.expm(big * 0.1)
    np.testing.assert_allclose(model.a, ex[:2, :2], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(model.b, ex[:2, 2:], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("dead_time_s", [0.0, 0.05, 0.1, 0.128, 0.25])
def test_discrete_model_with_dead_time_matches_fine_simulation(dead_time_s: float) -> None:
    params = dataclasses.replace(TABLE2_PEHD_6082, dead_time_s=dead_time_s)
    dt = 0.1
    model = discretize(params, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=dt)
    plant = TemperaturePlant(
        params, speed_rpm=400.0, temperature_c=80.0, torque_nm=25.0, feed_rate_mm_min=450.0
    )
    x = np.zeros(model.a.shape[0])
    x[:2] = [400.0, 80.0]
    rng = np.random.default_rng(3)
    for u in rng.uniform(-500.0, 500.0, 40):
        plant.advance(u, dt)
        x = model.a @ x + model.b[:, 0] * u + model.affine
        assert x[0] == pytest.approx(plant.speed_rpm, abs=1e-6)
        assert x[1] == pytest.approx(plant.temperature_c, abs=2e-3)


def test_steady_state_of_eq7() -> None:
    t_ss = steady_state_temperature_c(
        TABLE2_PEHD_6082, speed_rpm=300.0, torque_nm=25.0, feed_rate_mm_min=450.0
    )
    p = 25.0 * 300.0 * 2 * math.pi / 60
    expected = 0.25 * p - 0.534 * 450 + 3.502e-4 * 450**2 + 10.813 * 22.0
    assert t_ss == pytest.approx(expected)


def test_params_validation() -> None:
    with pytest.raises(ModelParameterError, match="c1_c_per_w must be > 0"):
        TemperatureModelParams(0.0, -0.5, 3e-4, 10.0, 10.0)


def test_power_is_eq15_for_scalars_and_arrays() -> None:
    from fpj_control.core.temperature_model import power_w

    assert power_w(25.0, 500.0) == pytest.approx(25.0 * 500.0 * 2.0 * math.pi / 60.0, rel=1e-15)
    assert isinstance(power_w(25.0, 500.0), float)
    got = power_w(np.array([25.0, 30.0]), 500.0)
    np.testing.assert_allclose(got, [power_w(25.0, 500.0), power_w(30.0, 500.0)], rtol=1e-15)


# --- the slow mode (fpj's extension of eq. (7); docs/control.md) ---

SLOW = dataclasses.replace(
    TABLE2_PEHD_6082,
    c1_c_per_w=0.35,
    c4=5.1,
    tau_s=0.8,
    slow_fraction=0.89,
    slow_time_constant_s=17.0,
)


def _fine_two_mode_run(
    params: TemperatureModelParams, inputs: np.ndarray, *, step_s: float, x0: tuple
) -> list[tuple[float, float, float]]:
    """The slow-mode ODEs by explicit Euler at 0.1 ms with a true input delay (reference)."""
    torque, v = 25.0, 450.0
    beta, tau, tau_s = params.slow_fraction, params.tau_s, params.slow_time_constant_s
    feed = params.c2_c_min_per_mm * v + params.c3_c_min2_per_mm2 * v * v + params.c4 * 22.0
    n0, temp, slow = x0
    h = 1e-4
    sub = round(step_s / h)

    def speed_at(t: float) -> float:  # n(t) of the piecewise-constant acceleration
        if t <= 0.0:
            return n0
        k = min(int(t / step_s), len(inputs))
        done = float(np.sum(inputs[:k])) * step_s
        return n0 + done + (inputs[k] * (t - k * step_s) if k < len(inputs) else 0.0)

    out = []
    for k in range(len(inputs)):
        for i in range(sub):
            t = (k * sub + i) * h
            p = torque * speed_at(t - params.dead_time_s) * 2.0 * math.pi / 60.0
            t_eq = params.c1_c_per_w * p + feed
            temp, slow = (
                temp + h * ((1.0 - beta) * t_eq + beta * slow - temp) / tau,
                slow + h * (t_eq - slow) / tau_s,
            )
        out.append((speed_at((k + 1) * step_s), temp, slow))
    return out


@pytest.mark.parametrize("dead_time_s", [0.0, 0.128])
def test_slow_mode_discretisation_matches_a_fine_simulation(dead_time_s: float) -> None:
    params = dataclasses.replace(SLOW, dead_time_s=dead_time_s)
    dt = 0.1
    model = discretize(params, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=dt)
    n_delay, _ = delay_steps(dead_time_s, dt)
    assert model.a.shape == (3 + n_delay, 3 + n_delay)
    inputs = np.random.default_rng(4).uniform(-500.0, 500.0, 30)
    reference = _fine_two_mode_run(params, inputs, step_s=dt, x0=(400.0, 80.0, 60.0))
    x = np.zeros(model.a.shape[0])
    x[0], x[1], x[-1] = 400.0, 80.0, 60.0
    for u, (n_ref, t_ref, s_ref) in zip(inputs, reference, strict=True):
        x = model.a @ x + model.b[:, 0] * u + model.affine
        assert x[0] == pytest.approx(n_ref, abs=1e-6)
        assert x[1] == pytest.approx(t_ref, abs=0.05)
        assert x[-1] == pytest.approx(s_ref, abs=0.02)


def test_slow_mode_rests_at_eq7s_steady_state_and_is_eq18_without_it() -> None:
    model = discretize(SLOW, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=0.1)
    t_ss = steady_state_temperature_c(
        SLOW, speed_rpm=300.0, torque_nm=25.0, feed_rate_mm_min=450.0
    )
    x = np.zeros(model.a.shape[0])
    x[0], x[1], x[-1] = 300.0, t_ss, t_ss
    np.testing.assert_allclose(model.a @ x + model.affine, x, rtol=1e-12)
    # the disturbance d = 1 K moves both stores' rest by 1 K
    x_d = x + np.r_[0.0, 1.0, np.zeros(x.size - 3), 1.0]
    step = model.a @ x_d + model.affine + model.disturbance_gain
    np.testing.assert_allclose(step, x_d, rtol=1e-12)
    # an almost vanishing slow fraction is eq. (18) with the slow store appended
    tiny = dataclasses.replace(TABLE2_PEHD_6082, slow_fraction=1e-12, slow_time_constant_s=17.0)
    plain = discretize(TABLE2_PEHD_6082, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=0.1)
    ext = discretize(tiny, torque_nm=25.0, feed_rate_mm_min=450.0, step_s=0.1)
    n = plain.a.shape[0]
    np.testing.assert_allclose(ext.a[:n, :n], plain.a, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ext.affine[:n], plain.affine, rtol=1e-9)
    np.testing.assert_allclose(ext.disturbance_gain[:n], plain.disturbance_gain, rtol=1e-9)


def test_slow_mode_file_round_trip_and_version_1_files(tmp_path) -> None:
    path = tmp_path / "slow.yaml"
    save_temperature_model(path, SLOW)
    assert "version: 2" in path.read_text()
    back = load_temperature_model(path)
    assert back.has_slow_mode and back == dataclasses.replace(SLOW, fit={})
    # the shipped Table 2 file is version 1: eq. (7), no slow mode
    table2 = load_temperature_model(default_model_path())
    assert not table2.has_slow_mode and table2.slow_fraction == 0.0
    shipped = load_temperature_model(default_model_path(slow_mode=True))
    assert shipped.has_slow_mode and 0.5 < shipped.slow_fraction < 1.0


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"slow_fraction": 1.0}, "slow_fraction must be < 1"),
        ({"slow_fraction": -0.1}, "slow_fraction must be >= 0"),
        ({"slow_fraction": 0.5, "slow_time_constant_s": 0.0}, "slow_time_constant_s must be > 0"),
        ({"slow_time_constant_s": math.nan}, "slow_time_constant_s"),
    ],
)
def test_slow_mode_parameters_are_validated(change: dict, match: str) -> None:
    with pytest.raises(ModelParameterError, match=match):
        dataclasses.replace(TABLE2_PEHD_6082, **change)
