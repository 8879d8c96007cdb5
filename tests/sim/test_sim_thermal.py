"""Thermal plant: eq. (7) with Table 2, exact exponential step, steady state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpj_sim.core.materials import TABLE2, ThermalPlantParams, get_preset
from fpj_sim.core.thermal import (
    ThermalPlant,
    equilibrium_temperature_c,
    spindle_power_w,
    temperature_rate_c_s,
)
from fpj_sim.errors import ConfigError

DT = 1e-3


def test_pehd_plant_is_table2_exactly() -> None:
    assert get_preset("pehd_6082").thermal == ThermalPlantParams(
        0.250, -0.534, 3.502e-4, 10.813, 10.096
    )


def test_power_is_eq15() -> None:
    assert spindle_power_w(25.0, 300.0) == pytest.approx(25.0 * 300.0 * 2 * math.pi / 60)


def test_steady_state_equals_eq7_closed_form() -> None:
    torque, speed, v = 25.0, 262.0, 450.0
    power = float(spindle_power_w(torque, speed))
    plant = ThermalPlant(TABLE2, sample_period_s=DT, free_cooling_tau_s=30.0)
    contact = np.ones(1000, dtype=bool)
    for _ in range(150):  # 150 s = 15 tau
        plant.step_block(np.full(1000, power), v, contact)
    closed_form = 0.250 * power - 0.534 * v + 3.502e-4 * v**2 + 10.813 * 22.0
    assert plant.temperature_c == pytest.approx(closed_form, abs=1e-3)
    assert temperature_rate_c_s(TABLE2, plant.temperature_c, power, v) == pytest.approx(
        0, abs=1e-4
    )


def test_step_is_exact_exponential_not_euler() -> None:
    plant = ThermalPlant(TABLE2, sample_period_s=DT, free_cooling_tau_s=30.0)
    power = np.full(5000, 800.0)
    temps = plant.step_block(power, 300.0, np.ones(5000, dtype=bool))
    target = float(equilibrium_temperature_c(TABLE2, 800.0, 300.0))
    t = np.arange(5001) * DT
    analytic = target + (22.0 - target) * np.exp(-t / TABLE2.tau_s)
    np.testing.assert_allclose(temps, analytic, rtol=0, atol=1e-9)


def test_out_of_contact_the_tool_cools_to_ambient() -> None:
    plant = ThermalPlant(TABLE2, sample_period_s=DT, free_cooling_tau_s=30.0)
    plant.reset(200.0)
    temps = plant.step_block(np.full(30_000, 1000.0), 0.0, np.zeros(30_000, dtype=bool))
    assert temps[-1] == pytest.approx(22.0 + 178.0 * math.exp(-1.0), abs=1e-6)


def test_invalid_parameters_are_rejected() -> None:
    with pytest.raises(ConfigError, match="positive"):
        ThermalPlantParams(0.25, -0.5, 3e-4, 10.0, 0.0)
    with pytest.raises(ConfigError, match="finite"):
        ThermalPlantParams(math.nan, -0.5, 3e-4, 10.0, 10.0)
