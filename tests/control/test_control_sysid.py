"""System identification (section 4.2): the fit recovers known parameters of eq. (7)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fpj_control.core.sysid import (
    TABLE3_KAPPA_FIT_PERCENT,
    IdentificationError,
    IdentificationSet,
    evaluate_model,
    fit_temperature_model,
    fit_two_mode_model,
    kappa_fit_percent,
    nrmse,
    simulate_euler,
)
from fpj_control.core.temperature_model import TABLE2_PEHD_6082, TemperatureModelParams

#: Table 1: feed rate, n_start, n_step1, n_step2 (PS1..PS10)
TABLE1 = [
    (250, 400, 1200, 700),
    (300, 400, 1000, 500),
    (350, 400, 1200, 300),
    (400, 400, 800, 300),
    (450, 400, 1100, 500),
    (500, 400, 1300, 400),
    (550, 400, 1100, 600),
    (600, 400, 1000, 700),
    (650, 400, 1200, 400),
    (700, 600, 1400, 700),
]


def _synthetic_set(
    k: int, row: tuple[int, int, int, int], noise_c: float, *, sensor_lag_s: float = 0.0
) -> IdentificationSet:
    """A speed-step experiment of Table 1 with a softening torque, simulated by eq. (12).

    ``sensor_lag_s`` > 0 measures T_F through a first-order thermocouple lag (the simulated
    machine's 0.05 s), which the first-order model of eq. (7) does not contain.
    """
    v, n0, n1, n2 = row
    rng = np.random.default_rng(k)
    t = np.cumsum(np.full(4000, 1.0 / 220.0) + rng.uniform(-2e-4, 2e-4, 4000))
    speed = np.where(t < 6.0, n0, np.where(t < 12.0, n1, n2)).astype(float)
    temperature = np.empty_like(t)
    power = np.empty_like(t)
    temp = 180.0
    p = TABLE2_PEHD_6082
    for i in range(t.size):
        torque = 25.0 * (1.0 - 0.002 * (temp - 240.0))  # softening: the self-regulating effect
        power[i] = torque * speed[i] * 2.0 * math.pi / 60.0
        temperature[i] = temp
        if i + 1 < t.size:
            rate = (
                p.c1_c_per_w * power[i]
                + p.c2_c_min_per_mm * v
                + p.c3_c_min2_per_mm2 * v * v
                + p.c4 * 22.0
                - temp
            ) / p.tau_s
            temp += rate * (t[i + 1] - t[i])
    if sensor_lag_s > 0.0:
        decay = np.exp(-np.diff(t) / sensor_lag_s)
        lagged = temperature.copy()
        for i in range(1, t.size):
            lagged[i] = decay[i - 1] * lagged[i - 1] + (1.0 - decay[i - 1]) * temperature[i - 1]
        temperature = lagged
    measured = temperature + rng.normal(0.0, noise_c, t.size)
    return IdentificationSet(f"PS{k + 1}", t, power, measured, float(v))


def test_euler_model_reproduces_its_own_data() -> None:
    s = _synthetic_set(4, TABLE1[4], noise_c=0.0)
    model = simulate_euler(TABLE2_PEHD_6082, s.time_s, s.power_w, 450.0, s.temperature_c[0])
    np.testing.assert_allclose(model, s.temperature_c, rtol=1e-9, atol=1e-9)
    assert nrmse(s.temperature_c, model) < 1e-9
    assert kappa_fit_percent(s.temperature_c, model) == pytest.approx(100.0)


def test_evaluate_model_is_the_fit_quality_of_a_given_model() -> None:
    """Table 3's form: a model on sets it was not fitted to (eq. (13)-(14)), nothing fitted."""
    sets = [_synthetic_set(k, row, noise_c=1.0) for k, row in enumerate(TABLE1)]
    own = evaluate_model(sets, TABLE2_PEHD_6082)  # the sets' own model: only the noise is left
    assert own.params is TABLE2_PEHD_6082 and own.set_names == tuple(s.name for s in sets)
    for s, kappa in zip(sets, own.kappa_fit_percent, strict=True):
        model = simulate_euler(
            TABLE2_PEHD_6082, s.time_s, s.power_w, s.feed_rate_mm_min, s.temperature_c[0]
        )
        assert kappa == pytest.approx(kappa_fit_percent(s.temperature_c, model))
    assert 90.0 < min(own.kappa_fit_percent) < 100.0
    hotter = replace(TABLE2_PEHD_6082, c1_c_per_w=0.275)  # 10 % more gain: a worse fit
    assert max(evaluate_model(sets, hotter).kappa_fit_percent) < min(own.kappa_fit_percent)
    assert len(TABLE3_KAPPA_FIT_PERCENT) == len(TABLE1)
    assert (min(TABLE3_KAPPA_FIT_PERCENT), max(TABLE3_KAPPA_FIT_PERCENT)) == (85.54, 96.06)
    with pytest.raises(IdentificationError, match="no identification sets"):
        evaluate_model([], TABLE2_PEHD_6082)


@pytest.mark.slow  # whole protocol / plot runs, seconds
def test_fit_recovers_table2_without_noise() -> None:
    sets = [_synthetic_set(k, row, noise_c=0.0) for k, row in enumerate(TABLE1)]
    fit = fit_temperature_model(sets)
    truth = TABLE2_PEHD_6082
    for name in ("c1_c_per_w", "c2_c_min_per_mm", "c3_c_min2_per_mm2", "c4", "tau_s"):
        assert getattr(fit.params, name) == pytest.approx(getattr(truth, name), rel=1e-4), name
    assert min(fit.kappa_fit_percent) > 99.9


def test_fit_with_noise_keeps_kappa_above_90_percent() -> None:
    sets = [_synthetic_set(k, row, noise_c=1.0) for k, row in enumerate(TABLE1)]
    fit = fit_temperature_model(sets)
    assert min(fit.kappa_fit_percent) >= 90.0
    assert fit.params.c1_c_per_w == pytest.approx(0.250, rel=0.05)
    assert fit.params.tau_s == pytest.approx(10.096, rel=0.05)


def test_fit_through_a_thermocouple_lag_stays_within_5_percent() -> None:
    """The lag the first-order model lacks biases the fit a little, but not beyond 5 %."""
    sets = [_synthetic_set(k, row, 0.0, sensor_lag_s=0.05) for k, row in enumerate(TABLE1)]
    fit = fit_temperature_model(sets)
    truth = TABLE2_PEHD_6082
    errors = {
        name: getattr(fit.params, name) / getattr(truth, name) - 1.0
        for name in ("c1_c_per_w", "c2_c_min_per_mm", "c3_c_min2_per_mm2", "c4", "tau_s")
    }
    assert all(abs(e) < 0.05 for e in errors.values()), errors
    assert errors["tau_s"] > 0.0  # the lag looks like a slower plant
    assert 98.0 < min(fit.kappa_fit_percent) < 99.99


def test_two_feed_rates_are_not_identifiable() -> None:
    sets = [_synthetic_set(k, TABLE1[k], 0.0) for k in (0, 1)]
    with pytest.raises(IdentificationError, match="three different feed rates"):
        fit_temperature_model(sets)


def test_set_without_excitation_is_rejected() -> None:
    t = np.arange(100) / 220.0
    flat = IdentificationSet("flat", t, np.full(100, 500.0), np.full(100, 240.0), 450.0)
    sets = [_synthetic_set(k, TABLE1[k], 0.0) for k in (0, 1, 2)] + [flat]
    with pytest.raises(IdentificationError, match="no excitation"):
        fit_temperature_model(sets)


def test_short_or_bad_sets_are_rejected() -> None:
    t = np.arange(10) / 220.0
    with pytest.raises(IdentificationError, match="at least 20"):
        IdentificationSet("short", t, t, t, 450.0)
    t = np.arange(50) / 220.0
    bad = t.copy()
    bad[3] = np.nan
    with pytest.raises(IdentificationError, match="non-finite"):
        IdentificationSet("nan", t, bad, t, 450.0)
    with pytest.raises(IdentificationError, match="feed rate"):
        IdentificationSet("v0", t, t, t, 0.0)


# --- eq. (7) with the slow mode (fpj's extension) ---

TWO_MODE = TemperatureModelParams(
    c1_c_per_w=0.35,
    c2_c_min_per_mm=-0.38,
    c3_c_min2_per_mm2=1.2e-4,
    c4=5.1,
    tau_s=0.8,
    slow_fraction=0.89,
    slow_time_constant_s=17.0,
)


def _two_mode_sets(noise_c: float) -> list[IdentificationSet]:
    """Table 1's power sequences with T_F from the slow-mode model (its Euler recursion)."""
    out = []
    for k, row in enumerate(TABLE1):
        s = _synthetic_set(k, row, noise_c=0.0)
        model = simulate_euler(TWO_MODE, s.time_s, s.power_w, float(row[0]), 180.0)
        noise = np.random.default_rng(100 + k).normal(0.0, noise_c, model.size)
        out.append(IdentificationSet(s.name, s.time_s, s.power_w, model + noise, float(row[0])))
    return out


def test_two_mode_euler_is_the_two_stores_stepped_one_by_one() -> None:
    s = _synthetic_set(2, TABLE1[2], noise_c=0.0)
    got = simulate_euler(TWO_MODE, s.time_s, s.power_w, 350.0, 180.0)
    p = TWO_MODE
    feed = p.c2_c_min_per_mm * 350.0 + p.c3_c_min2_per_mm2 * 350.0**2 + p.c4 * 22.0
    temp = slow = 180.0
    for i in range(s.time_s.size - 1):
        dt = s.time_s[i + 1] - s.time_s[i]
        t_eq = p.c1_c_per_w * s.power_w[i] + feed
        temp, slow = (
            temp + ((1 - p.slow_fraction) * t_eq + p.slow_fraction * slow - temp) / p.tau_s * dt,
            slow + (t_eq - slow) / p.slow_time_constant_s * dt,
        )
        assert got[i + 1] == pytest.approx(temp, rel=1e-9)


@pytest.mark.slow  # a 7-parameter search, seconds
def test_two_mode_fit_recovers_the_slow_mode() -> None:
    sets = _two_mode_sets(noise_c=0.3)
    eq7 = fit_temperature_model(sets)
    fit = fit_two_mode_model(sets, eq7=eq7)
    for name in (
        "c1_c_per_w",
        "c4",
        "tau_s",
        "slow_fraction",
        "slow_time_constant_s",
    ):
        assert getattr(fit.params, name) == pytest.approx(getattr(TWO_MODE, name), rel=0.03), name
    assert fit.summed_nrmse < 0.5 * eq7.summed_nrmse
    assert min(fit.kappa_fit_percent) > min(eq7.kappa_fit_percent) + 3.0


@pytest.mark.slow
def test_two_mode_fit_of_eq7_data_invents_no_slow_mode() -> None:
    """On data of eq. (7) itself (1 K noise) the slow-mode fit is eq. (7) in disguise."""
    sets = [_synthetic_set(k, row, noise_c=1.0) for k, row in enumerate(TABLE1)]
    eq7 = fit_temperature_model(sets)
    fit = fit_two_mode_model(sets, eq7=eq7)
    p = fit.params
    # no spurious gain from fitting the noise: under 1 % of eq. (7)'s summed NRMSE
    assert eq7.summed_nrmse - fit.summed_nrmse < 0.01 * eq7.summed_nrmse
    # the mean delay from power to T_F (tau + beta tau_s for the two stores) is eq. (7)'s tau
    assert p.tau_s + p.slow_fraction * p.slow_time_constant_s == pytest.approx(
        TABLE2_PEHD_6082.tau_s, rel=0.03
    )
    for s in sets:  # and it predicts what eq. (7) predicts
        ours = simulate_euler(p, s.time_s, s.power_w, s.feed_rate_mm_min, s.temperature_c[0])
        ref = simulate_euler(eq7.params, s.time_s, s.power_w, s.feed_rate_mm_min, ours[0])
        assert np.max(np.abs(ours - ref)) < 0.5
